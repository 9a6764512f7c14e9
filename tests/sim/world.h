// The simulated world: painted ground markings, occluders (parked cars, pillars) and a
// ground raster the camera renderer samples. World frame W: metric, z up, ground at z = 0.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "common/geometry/features.h"

namespace lessmap::sim {

enum class MarkingType : uint8_t {
  kSlotLine,     // parking slot boundary (open, T or U ends)
  kLaneSolid,    // solid lane / aisle line
  kLaneDashed,   // one dash of a dashed lane line
  kStopLine,
  kArrow,        // straight, left, right, U-turn, combined
  kCrosswalk,    // one crosswalk bar
  kSymbol,       // other symbols (text blocks, disabled-parking sign, ...)
};
const char* MarkingTypeName(MarkingType t);

// One painted region. Its polygon is simple, counter-clockwise, in W.
struct Marking {
  int32_t id = 0;
  MarkingType type = MarkingType::kSlotLine;
  Label colour = Label::kWhitePaint;  // kWhitePaint or kYellowPaint
  std::vector<Eigen::Vector2d> polygon;
  float wear = 0.f;  // 0 = fresh paint, 1 = gone; worn paint is partly erased in the raster
};

// An axis-aligned (in its own frame) box standing on the ground: a parked car or a pillar.
struct Occluder {
  enum class Kind : uint8_t { kCar, kPillar } kind = Kind::kCar;
  Eigen::Vector2d center = Eigen::Vector2d::Zero();  // W, metres
  double yaw = 0.0;                                  // radians
  Eigen::Vector2d half_extent = Eigen::Vector2d(2.3, 0.9);
  double height = 1.5;  // metres
  cv::Vec3b colour_bgr = {80, 80, 80};
};

struct World {
  std::string name;  // e.g. "outdoor-seed-7"
  bool indoor = false;
  Eigen::AlignedBox2d bounds;  // the ground area that exists
  std::vector<Marking> markings;
  std::vector<Occluder> occluders;
  // Drivable centre lines through the aisles (polylines in W); routes follow them.
  std::vector<std::vector<Eigen::Vector2d>> aisles;

  // Ground raster, built from markings and ground texture by RasterizeWorld():
  // pixel (col, row) covers W point origin + (col + 0.5, row + 0.5) * mpp, x east, y north
  // (row index grows with y).
  double raster_mpp = 0.02;
  Eigen::Vector2d raster_origin = Eigen::Vector2d::Zero();
  cv::Mat albedo;  // CV_8UC3 BGR: asphalt/concrete texture, paint, stains
  cv::Mat labels;  // CV_8U, lessmap::Label values (kGround, kWhitePaint, kYellowPaint)
};

}  // namespace lessmap::sim
