// The one registration engine (DESIGN.md section 6, paper section III-D): normal-assisted
// point-to-line ICP in SE(2). Odometry (frame to frame), loop closure (keyframe to keyframe),
// localization (frame to map tiles) and the server (upload to map) all call Register().
//
// Frames: source points are in the source frame S, the target is in the target frame T, the
// result is `target_from_source` (T <- S). Units: metres, radians. The pose vector order is
// (x, y, yaw) everywhere (covariance, information, prior, degenerate direction).
//
// Thread safety: a RegistrationTarget is immutable after construction; any number of threads
// may call Register() against the same target concurrently. Copies share the index.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/features.h"
#include "common/geometry/se2.h"

namespace lessmap {

struct RegistrationOptions {
  // Iterations.
  int max_iterations = 20;
  double convergence_translation_m = 1e-4;  // stop when a step is below both
  double convergence_yaw_rad = 1e-5;
  // Association gates. The distance gate shrinks geometrically from the initial to the final
  // value over the first `gate_shrink_iterations`; convergence requires the final gate.
  double initial_gate_m = 0.5;
  double final_gate_m = 0.1;
  int gate_shrink_iterations = 4;
  // Angle between the (rotated) source point normal and the line normal. Normals keep the
  // two edges of one paint stripe apart.
  double max_normal_angle_rad = 0.5;
  bool use_normals = true;  // false only for experiments (ablation of the normal gate)
  // Re-associate (nearest-neighbour queries) only after the estimate moved a source point by
  // more than this since the last association; otherwise residuals are re-evaluated on the
  // cached lines. Keeps late iterations cheap.
  double reassociate_motion_m = 0.02;
  // Robust kernel (Huber) on the signed point-to-line distance.
  double huber_delta_m = 0.03;
  // Nominal standard deviation of one residual; scales the data term against the prior.
  double residual_sigma_m = 0.02;
  // Degeneracy: smallest / largest eigenvalue of the data Hessian (yaw scaled by the source
  // points' spread so that the units compare) below this flags a degenerate problem.
  double degeneracy_eigen_ratio = 0.02;
  // Fewer inliers than this is a failure (converged = false).
  int min_inliers = 10;
};

// A pose prior, e.g. from wheel odometry and gyro, in the same (x, y, yaw) parametrization.
// Added as a quadratic term, so directions the data cannot observe follow the prior.
struct RegistrationPrior {
  SE2 target_from_source;
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
};
using Prior = RegistrationPrior;

struct RegistrationResult {
  SE2 target_from_source;
  // Posterior covariance of (x, y, yaw): inverse of the data information plus the prior's
  // information (when a prior was given). Eigenvalues are floored, so a degenerate direction
  // without prior shows as a very large variance rather than infinity.
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  // Information from the registration residuals alone, (J^T W J) / sigma^2 with sigma^2 the
  // residual variance: what a caller fuses with its own odometry (excludes the prior).
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
  double inlier_ratio = 0.0;  // inliers / source points
  int num_inliers = 0;
  int iterations = 0;
  int association_rounds = 0;  // iterations that ran the nearest-neighbour association
  bool converged = false;
  bool degenerate = false;
  Eigen::Vector3d degenerate_direction = Eigen::Vector3d::Zero();  // unit, (x, y, yaw)
  double rms_m = 0.0;  // of inlier residuals
};

struct RegistrationTargetOptions {
  // Frame targets: the nearest-contour-point search. Both are exact; the grid is several
  // times faster for dense 2D contours (the kd-tree is kept for comparison and for sparse
  // point sets).
  enum class NearestIndex { kGrid, kKdTree };
  NearestIndex nearest_index = NearestIndex::kGrid;
  double point_grid_cell_m = 0.1;
  // Lines-only targets: spatial hash cell size and the largest query distance the hash must
  // answer (each line is entered into every cell within this distance of the segment).
  double line_hash_cell_m = 0.5;
  double max_query_distance_m = 0.5;
};

// A registration target, built once (per keyframe, per tile set) and queried often.
class RegistrationTarget {
 public:
  RegistrationTarget() = default;  // empty: registration against it fails

  // (a) From a frame: a nearest-neighbour index over the contour points (uniform grid or
  // nanoflann kd-tree, see options); association goes nearest point ->
  // its contour -> the contour's line with the least distance and an agreeing normal.
  static RegistrationTarget FromFrame(const FrameFeatures& frame,
                                      const RegistrationTargetOptions& options = {});
  // (b) From lines only (map tiles, fused keyframe lines): a spatial hash of the segments.
  static RegistrationTarget FromLines(std::vector<LineFeature> lines,
                                      const RegistrationTargetOptions& options = {});

  bool empty() const { return impl_ == nullptr || lines().empty(); }
  const std::vector<LineFeature>& lines() const;

  // The associated line for a point `p` with unit normal `n`, both in the target frame, or -1.
  // Candidate structure must lie within `max_distance_m` (nearest contour point for a frame
  // target, the segment for a lines target). `min_normal_cos` <= -1 disables the normal gate.
  int Associate(const Eigen::Vector2d& p, const Eigen::Vector2d& n, double max_distance_m,
                double min_normal_cos) const;

  struct Impl;  // defined in the .cc

 private:
  std::shared_ptr<const Impl> impl_;
};

// Contour-like points every `spacing_m` along each line (both endpoints included), with the
// line's normal and confidence and contour_id = line_id = the line's index: turns fused lines
// (keyframes, uploads) into a registration source.
std::vector<ContourPoint> PointsAlongLines(const std::vector<LineFeature>& lines, double spacing_m);

// Registers `source_points` (source frame) onto `target` starting at `initial`.
// `prior` may be null. Never throws; failure shows as converged == false.
RegistrationResult Register(const std::vector<ContourPoint>& source_points,
                            const RegistrationTarget& target, const SE2& initial_target_from_source,
                            const RegistrationOptions& options = {},
                            const RegistrationPrior* prior = nullptr);

}  // namespace lessmap
