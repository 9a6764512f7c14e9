// An uploaded keyframe as the server's merge sees it (DESIGN.md sections 8, 12, 13): the
// global pose, its fused line batches in the keyframe frame K, and the ground it saw.
// Plain value types; no synchronization.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/features.h"
#include "common/geometry/se2.h"

namespace lessmap {

// Coarse occupancy grid of ground seen without occlusion, world frame W. Cell (col, row)
// covers [origin.x + col * cell_size_m, +cell_size_m) x [origin.y + row * cell_size_m, ...).
struct ObservedMask {
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  // metres, W
  double cell_size_m = 0.5;
  int32_t width = 0;   // columns
  int32_t height = 0;  // rows
  std::vector<uint8_t> bits;  // row-major, LSB first; ceil(width * height / 8) bytes

  bool empty() const { return width <= 0 || height <= 0; }
  bool Observed(const Eigen::Vector2d& p_world) const;
  void Set(int32_t col, int32_t row, bool seen);
  // Fraction of points sampled every `step_m` along the segment that lie in seen cells.
  double FractionObserved(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1,
                          double step_m = 0.25) const;
  // World-frame bounding box (min, max) of the grid.
  Eigen::Vector2d Min() const { return origin; }
  Eigen::Vector2d Max() const { return origin + cell_size_m * Eigen::Vector2d(width, height); }
  // Allocates an all-unseen grid covering [min, max].
  static ObservedMask Covering(const Eigen::Vector2d& min, const Eigen::Vector2d& max,
                               double cell_size_m);
};

// One fused line batch of a keyframe (paper section III-E).
struct KeyframeLine {
  LineFeature line;          // keyframe frame K, metres
  double log_odds = 0.0;     // eq. (6) over the batch's observations
  int32_t observations = 1;  // frames in the batch
};

struct MapKeyframe {
  uint64_t id = 0;
  int64_t timestamp_ns = 0;
  SE2 world_from_keyframe;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity() * 1e-4;  // (x, y, yaw)
  bool valid = true;  // the vehicle's localization was valid
  std::vector<KeyframeLine> lines;
  ObservedMask observed;  // world frame W
};

}  // namespace lessmap
