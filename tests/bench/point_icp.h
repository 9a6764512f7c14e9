// Baseline for the registration bench (DESIGN.md section 17): plain point-to-point ICP the
// AVP-SLAM way: nearest neighbour (nanoflann kd-tree) and the closed-form 2D rigid fit
// (Umeyama / SVD, without scale) per iteration. Same iteration limit, shrinking distance gate
// and convergence thresholds as RegistrationOptions so the comparison is like for like.
//
// Frames: source points in S, target points in T, result target_from_source. Units: metres,
// radians. Thread safety: a PointIcpTarget is immutable after construction.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/features.h"
#include "common/geometry/se2.h"
#include "common/registration/point_to_line.h"

namespace lessmap::bench {

class PointIcpTarget {
 public:
  explicit PointIcpTarget(const std::vector<ContourPoint>& points);
  ~PointIcpTarget();
  PointIcpTarget(PointIcpTarget&&) noexcept;
  // Index of the nearest target point within `max_distance_m`, or -1.
  int Nearest(const Eigen::Vector2d& p, double max_distance_m) const;
  const Eigen::Vector2d& point(int i) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct PointIcpResult {
  SE2 target_from_source;
  int iterations = 0;
  int num_inliers = 0;
  bool converged = false;
  double rms_m = 0.0;
};

PointIcpResult PointToPointIcp(const std::vector<ContourPoint>& source_points,
                               const PointIcpTarget& target, const SE2& initial_target_from_source,
                               const RegistrationOptions& options = {});

}  // namespace lessmap::bench
