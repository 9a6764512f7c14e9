// Scoring an estimated camera extrinsic against the true one by what it does to the ground
// the front end projects (evaluation only: `lessmap eval calib`).
#pragma once

#include <Eigen/Geometry>

namespace lessmap {

// Over ground points 1.5-4 m from the camera's foot within +-60 deg of its heading, seen
// through the true extrinsics `gt` (body_from_camera) and projected back to the ground z = 0
// with `est`:
//   rms_m      RMS displacement;
//   scale_x/y  the least-squares affine map from true to projected points, its diagonal minus 1
//              along body x and y (0 = right; a camera written too low or tilted down puts its
//              ground too close: negative).
struct GroundProjectionError {
  double rms_m = 0.0;
  double scale_x = 0.0, scale_y = 0.0;
  int points = 0;
};
GroundProjectionError GroundProjection(const Eigen::Isometry3d& gt, const Eigen::Isometry3d& est);

}  // namespace lessmap
