// Top-view PNG of a line map with trajectories and loop closures (for `lessmap map`,
// `lessmap render` and the demo). Lines are coloured by confidence (red low -> green high).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "common/geometry/se2.h"
#include "common/map/map_line.h"

namespace lessmap::tools {

struct MapRenderInput {
  std::vector<MapLine> lines;
  std::vector<std::vector<Eigen::Vector2d>> routes;  // drawn in order: estimated, true, ...
  std::vector<cv::Scalar> route_colours;
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> loop_links;
  double pixels_per_metre = 10.0;
  std::string title;
};

cv::Mat RenderMap(const MapRenderInput& input);

}  // namespace lessmap::tools
