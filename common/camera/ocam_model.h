// The OCamCalib (Scaramuzza) omnidirectional camera model (DESIGN.md section 5.1).
//
// Conventions. Public methods use pixels (u = column, v = row, origin at the top-left pixel
// centre) and the usual camera frame (x right, y down, z forward along the optical axis).
// Internally the OCamCalib conventions hold: the centre is (row, column), the sensor-plane
// axes are (row, column) and forward rays have negative z; the conversion lives only in
// ocam_model.cc.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace lessmap {

class OCamModel {
 public:
  OCamModel() = default;
  // `poly`: direct polynomial a0, a1 (= 0), a2, ... mapping sensor radius rho [px] to z.
  // `inv_poly`: inverse polynomial mapping the angle theta = atan(z / rho) to rho.
  // `center_row`, `center_col`: distortion centre (OCamCalib xc, yc). c, d, e: affine stretch.
  OCamModel(std::vector<double> poly, std::vector<double> inv_poly, double center_row,
            double center_col, double c, double d, double e, int width, int height);

  // cam2world: unit ray in the camera frame for pixel `uv`.
  Eigen::Vector3d PixelToRay(const Eigen::Vector2d& uv) const;
  // world2cam: pixel of a camera-frame direction. Returns false when the direction lies
  // outside the field of view the model covers (the image circle up to the image corners).
  bool RayToPixel(const Eigen::Vector3d& ray, Eigen::Vector2d* uv) const;
  bool InImage(const Eigen::Vector2d& uv) const {
    return uv.x() >= 0.0 && uv.y() >= 0.0 && uv.x() <= width_ - 1.0 && uv.y() <= height_ - 1.0;
  }

  // Refits the inverse polynomial to the direct one over the image (as OCamCalib's
  // findinvpoly does), raising the degree until the round trip is within `max_error_px`.
  absl::Status FitInversePolynomial(double max_error_px = 1e-3, int max_degree = 20);

  // Checks the model is usable: finite, a1 = 0, positive size, monotonic over the image.
  absl::Status Validate() const;

  // Angle between the optical axis and the most oblique ray the model covers [rad].
  double MaxAngleFromAxis() const { return max_angle_from_axis_; }

  const std::vector<double>& poly() const { return poly_; }
  const std::vector<double>& inv_poly() const { return inv_poly_; }
  double center_row() const { return xc_; }
  double center_col() const { return yc_; }
  double c() const { return c_; }
  double d() const { return d_; }
  double e() const { return e_; }
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  void UpdateLimits();
  double EvalPoly(double rho) const;

  std::vector<double> poly_;
  std::vector<double> inv_poly_;
  double xc_ = 0.0, yc_ = 0.0;
  double c_ = 1.0, d_ = 0.0, e_ = 0.0;
  int width_ = 0, height_ = 0;
  double max_rho_ = 0.0;                // sensor radius of the farthest image corner [px]
  double min_theta_ = 0.0;              // OCam theta at max_rho_ (most oblique covered ray)
  double max_angle_from_axis_ = 0.0;
};

// An equidistant-like fisheye (r = f * angle) with a small radial distortion `k2`
// (r = f * (angle + k2 * angle^3)), whose image circle of `fov_rad` fits the image width.
// Fits the OCam direct polynomial (degree 4, a1 = 0) and the inverse one. Used by the
// simulator and by tests.
absl::StatusOr<OCamModel> MakeFisheyeModel(int width, int height, double fov_rad,
                                           double k2 = 0.0,
                                           Eigen::Vector2d center_offset_px = {0.0, 0.0});

// Reads / writes OCamCalib's calib_results.txt layout.
absl::StatusOr<OCamModel> ReadOCamCalib(const std::string& path);
absl::Status WriteOCamCalib(const OCamModel& model, const std::string& path);

}  // namespace lessmap
