// Trajectory accuracy: absolute trajectory error (ATE) and relative pose error (RPE) of an
// estimated trajectory against ground truth, matched by timestamp. Planar (x, y, yaw).
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "common/io/tum.h"

namespace lessmap {

struct TrajectoryErrors {
  size_t matched = 0;           // pose pairs matched by timestamp
  double length_m = 0.0;        // ground-truth path length over the matched poses
  double ate_rmse_m = 0.0;      // translation RMSE
  double ate_max_m = 0.0;
  double ate_mean_m = 0.0;
  double yaw_rmse_rad = 0.0;
  double rpe_trans_rmse_m = 0.0;  // over segments of `rpe_delta_m` of travel
  double rpe_yaw_rmse_rad = 0.0;
  SE2 alignment;                // gt_from_est applied before measuring (identity if not aligned)
};

struct TrajectoryEvalOptions {
  bool align = true;                 // best SE(2) alignment (2D Umeyama) of est onto gt
  int64_t max_time_diff_ns = 5'000'000;  // nearest gt pose within 5 ms
  double rpe_delta_m = 10.0;
};

// Errors of `estimate` against `ground_truth` (both world_from_body). Fails when fewer than
// two poses match by timestamp.
absl::StatusOr<TrajectoryErrors> EvaluateTrajectory(const std::vector<StampedPose>& estimate,
                                                    const std::vector<StampedPose>& ground_truth,
                                                    const TrajectoryEvalOptions& options = {});

// Best rigid 2D transform `b_from_a` minimizing sum |b_i - T a_i|^2 (Umeyama, no scale).
SE2 AlignPoints2D(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b);

// b = scale * R(yaw) a + t: the best such fit (Umeyama with scale). A map whose poses need
// scale > 1 to match the truth is too small by (scale - 1).
struct Similarity2D {
  double scale = 1.0;
  SE2 rigid;  // R and t
  Eigen::Vector2d operator()(const Eigen::Vector2d& a) const {
    return rigid.rotation() * (scale * a) + rigid.translation();
  }
};
Similarity2D AlignPoints2DSimilarity(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b);

}  // namespace lessmap
