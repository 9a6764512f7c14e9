#include "common/frontend/ipm.h"

#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"

namespace lessmap {

double IpmConfidence(double pixels_per_metre, const IpmOptions& options) {
  return 1.0 / (1.0 + std::exp(options.b_m_per_px * (options.a_px_per_m - pixels_per_metre)));
}

absl::StatusOr<CameraIpm> CameraIpm::Create(const CameraInfo& camera, const IpmOptions& options) {
  const OCamModel& model = camera.model;
  if (model.width() <= 2 || model.height() <= 2)
    return absl::InvalidArgumentError(absl::StrCat("IPM: camera ", camera.name, " has no size"));
  const Eigen::Matrix3d r = camera.body_from_camera.linear();
  const Eigen::Vector3d t = camera.body_from_camera.translation();
  if (!(t.z() > 0.0))
    return absl::InvalidArgumentError(
        absl::StrCat("IPM: camera ", camera.name, " is not above the ground (z = ", t.z(), ")"));
  CameraIpm ipm;
  ipm.camera_position_ = t;
  const int w = model.width(), h = model.height();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  ipm.ground_.create(h, w, CV_32FC2);
  cv::Mat dist(h, w, CV_32F, cv::Scalar(nan));
  const double min_down = std::sin(options.min_depression_rad);
  for (int v = 0; v < h; ++v) {
    auto* g = ipm.ground_.ptr<cv::Vec2f>(v);
    auto* f = dist.ptr<float>(v);
    for (int u = 0; u < w; ++u) {
      g[u] = cv::Vec2f(nan, nan);
      const Eigen::Vector3d ray = r * model.PixelToRay(Eigen::Vector2d(u, v));
      if (!ray.allFinite() || ray.z() > -min_down) continue;
      const double s = -t.z() / ray.z();
      const Eigen::Vector3d p = t + s * ray;
      if (std::hypot(p.x() - t.x(), p.y() - t.y()) > options.max_range_m) continue;
      g[u] = cv::Vec2f(static_cast<float>(p.x()), static_cast<float>(p.y()));
      f[u] = static_cast<float>(std::hypot(p.x(), p.y()));
    }
  }
  // ||grad f|| by central differences (one-sided at the border of the valid region).
  ipm.confidence_ = cv::Mat::zeros(h, w, CV_32F);
  auto diff = [&](int u0, int v0, int u1, int v1) -> double {
    const float a = dist.at<float>(v0, u0), b = dist.at<float>(v1, u1);
    return (std::isfinite(a) && std::isfinite(b)) ? double(b) - double(a) : std::nan("");
  };
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      if (!std::isfinite(dist.at<float>(v, u))) continue;
      double du = (u > 0 && u < w - 1) ? 0.5 * diff(u - 1, v, u + 1, v) : std::nan("");
      if (!std::isfinite(du)) du = u < w - 1 ? diff(u, v, u + 1, v) : std::nan("");
      if (!std::isfinite(du)) du = u > 0 ? diff(u - 1, v, u, v) : std::nan("");
      double dv = (v > 0 && v < h - 1) ? 0.5 * diff(u, v - 1, u, v + 1) : std::nan("");
      if (!std::isfinite(dv)) dv = v < h - 1 ? diff(u, v, u, v + 1) : std::nan("");
      if (!std::isfinite(dv)) dv = v > 0 ? diff(u, v - 1, u, v) : std::nan("");
      if (!std::isfinite(du) || !std::isfinite(dv)) continue;
      const double grad = std::hypot(du, dv);  // m / px
      const double px_per_m = grad > 1e-9 ? 1.0 / grad : 1e9;
      ipm.confidence_.at<float>(v, u) = static_cast<float>(IpmConfidence(px_per_m, options));
    }
  }
  return ipm;
}

float CameraIpm::ConfidenceAt(const Eigen::Vector2d& uv) const {
  const double x = uv.x(), y = uv.y();
  if (!(x >= 0.0 && y >= 0.0 && x <= confidence_.cols - 1.0 && y <= confidence_.rows - 1.0))
    return 0.f;
  const int x0 = std::min(static_cast<int>(x), confidence_.cols - 2);
  const int y0 = std::min(static_cast<int>(y), confidence_.rows - 2);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const float* r0 = confidence_.ptr<float>(y0);
  const float* r1 = confidence_.ptr<float>(y0 + 1);
  // A confidence of 0 marks invalid pixels: never interpolate a valid value into them.
  const float c00 = r0[x0], c01 = r0[x0 + 1], c10 = r1[x0], c11 = r1[x0 + 1];
  if (c00 <= 0.f || c01 <= 0.f || c10 <= 0.f || c11 <= 0.f) return 0.f;
  return (1 - fy) * ((1 - fx) * c00 + fx * c01) + fy * ((1 - fx) * c10 + fx * c11);
}

}  // namespace lessmap
