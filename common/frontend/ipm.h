// Inverse perspective mapping with the confidence measure of eq. (4) (DESIGN.md section 5.2).
//
// For every pixel of one camera, computed once at start: the ground point in the body frame B
// (the pixel's ray, moved by body_from_camera, meets the plane z = 0) and its confidence
//   bel(u, v) = 1 / (1 + exp(b (a - 1 / ||grad f||)))                          eq. (4)
// where f(u, v) = sqrt(x_b^2 + y_b^2) is the ground point's distance from the body origin and
// ||grad f|| its change per pixel [m/px] (central finite differences), so 1 / ||grad f|| is
// the ground resolution in pixels per metre.
//
// Frames: pixels (u = column, v = row), ground points in B [m]. Thread safety: immutable after
// Create(); const methods may be called concurrently.
#pragma once

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/camera/rig.h"

namespace lessmap {

struct IpmOptions {
  // eq. (4) parameters. `a` is the resolution [px/m] at which confidence is 0.5: 20 px/m is
  // a 5 cm pixel footprint, about where a 10-20 cm paint stripe stops being resolved by two
  // or more pixels. `b` [m/px] sets the slope: with 0.25 a resolution of 30 px/m
  // (3.3 cm/px) gives 0.92 and 10 px/m (10 cm/px) gives 0.08.
  double a_px_per_m = 20.0;
  double b_m_per_px = 0.25;
  // Ground points farther than this from the camera (horizontally) are invalid [m].
  double max_range_m = 12.0;
  // Rays that point less than this below the horizon are invalid (numerically far) [rad].
  double min_depression_rad = 0.03;
};

// The eq. (4) normalisation as a function of the ground resolution [px/m].
double IpmConfidence(double pixels_per_metre, const IpmOptions& options);

class CameraIpm {
 public:
  // Precomputes the per-pixel ground points and confidences of `camera`.
  static absl::StatusOr<CameraIpm> Create(const CameraInfo& camera, const IpmOptions& options);

  // CV_32FC2 (x_b, y_b) per pixel; NaN where invalid.
  const cv::Mat& ground_points() const { return ground_; }
  // CV_32F confidence in [0, 1] per pixel; 0 where invalid.
  const cv::Mat& confidence() const { return confidence_; }
  // Camera-centre position in B [m].
  const Eigen::Vector3d& camera_position() const { return camera_position_; }
  // Confidence at a (sub-)pixel, bilinear; 0 outside the image.
  float ConfidenceAt(const Eigen::Vector2d& uv) const;

 private:
  cv::Mat ground_;
  cv::Mat confidence_;
  Eigen::Vector3d camera_position_ = Eigen::Vector3d::Zero();
};

}  // namespace lessmap
