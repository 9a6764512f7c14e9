// Map quality against the world's marking edges (DESIGN.md section 17, issue: precision and
// recall within 5 cm). Evaluation only: reads ground truth.
//
// precision: fraction of map line length (sampled every 2 cm) within `tolerance_m` of a true
//            marking edge whose outward normal agrees with the line's;
// recall:    fraction of reachable true edge length (sampled every 2 cm) within
//            `tolerance_m` of a map line with an agreeing normal. Reachable: within
//            `reach_m` of the ground-truth route; also reported per band of distance from
//            the route (0-2, 2-4, 4-6 m by default).
// seen recall: the same over the edges a camera saw from the route, when a visibility test is
//            given (the front end's: some camera's eq. (4) confidence at least the stitcher's
//            threshold and no occluder on the ray, FrontEndEvaluator::Visible), tested from
//            the ground-truth poses every `seen_step_m`. The ground the cameras never saw
//            reliably (the far half of a slot row, behind parked cars) no map can hold.
// rms:       RMS distance of the matched map samples.
#pragma once

#include <functional>
#include <vector>

#include "common/eval/ground_truth.h"
#include "common/geometry/se2.h"
#include "common/io/tum.h"
#include "common/map/map_line.h"

namespace lessmap {

struct MapEvalOptions {
  double tolerance_m = 0.05;
  double reach_m = 6.0;
  double sample_step_m = 0.02;
  double max_normal_angle_rad = 0.5;
  double seen_step_m = 0.25;  // route poses tested for the seen recall
};

// True when a camera of the vehicle at world_from_body sees the world point.
using VisibilityTest = std::function<bool(const Eigen::Vector2d& world_point, const SE2& world_from_body)>;

struct MapEvalResult {
  double precision = 0.0;
  double recall = 0.0;
  double rms_m = 0.0;
  double map_length_m = 0.0;
  double reachable_edge_length_m = 0.0;
  size_t map_lines = 0;
  // Diagnostics: length of map samples (precision) and of reachable edge samples (recall)
  // by distance to the nearest agreeing counterpart, bins of 1 cm from 0; the last bin
  // holds everything from kHistogramBins - 1 cm on (including "none within reach").
  static constexpr int kHistogramBins = 21;
  double precision_histogram_m[kHistogramBins] = {0};
  double recall_histogram_m[kHistogramBins] = {0};
  // Map length whose nearest agreeing edge is beyond tolerance but which lies within
  // tolerance of some edge with the opposite normal (a line on the wrong side of a stripe).
  double wrong_side_m = 0.0;
  // Recall per band of distance from the route (reach_m split in equal bands).
  static constexpr int kRouteBands = 3;
  double reachable_band_m[kRouteBands] = {0};
  double covered_band_m[kRouteBands] = {0};
  double band_recall(int b) const {
    return reachable_band_m[b] > 0 ? covered_band_m[b] / reachable_band_m[b] : 0.0;
  }
  // Edges seen from the route (only with a visibility test and a route).
  double seen_edge_length_m = 0.0;
  double seen_covered_m = 0.0;
  double seen_recall() const { return seen_edge_length_m > 0 ? seen_covered_m / seen_edge_length_m : 0.0; }
};

// `world_from_map` moves the map into the ground-truth world frame (identity when the map
// was built in W; else the alignment of the estimated trajectory onto ground truth).
// `route` are ground-truth poses; empty = every edge is reachable. `visible` (optional)
// gives the seen recall.
MapEvalResult EvaluateMap(const std::vector<MapLine>& map, const GroundTruth& truth,
                          const SE2& world_from_map, const std::vector<StampedPose>& route,
                          const MapEvalOptions& options = {}, const VisibilityTest& visible = {});

}  // namespace lessmap
