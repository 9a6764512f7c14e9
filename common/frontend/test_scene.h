// Test-only helpers (header-only, not part of the library API): a four-camera fisheye rig
// like the simulator's, and a renderer that draws a procedural ground through the camera
// model, so front-end tests run from real pixels without the simulator.
#pragma once

#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "common/camera/ocam_model.h"
#include "common/camera/rig.h"

namespace lessmap::testing {

// Camera facing `yaw` (body frame) pitched down by `pitch`, at `position` in B.
inline Eigen::Isometry3d CameraPose(const Eigen::Vector3d& position, double yaw, double pitch) {
  const Eigen::Vector3d z(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                          -std::sin(pitch));
  const Eigen::Vector3d x(std::sin(yaw), -std::cos(yaw), 0.0);
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
  iso.linear().col(0) = x;
  iso.linear().col(1) = y;
  iso.linear().col(2) = z;
  iso.translation() = position;
  return iso;
}

inline Rig MakeTestRig(int width = 640, int height = 480) {
  Rig rig;
  const double fov = 190.0 * M_PI / 180.0;
  struct Spec { const char* name; Eigen::Vector3d pos; double yaw, pitch; };
  const Spec specs[] = {{"front", {3.7, 0.0, 0.6}, 0.0, 30.0 * M_PI / 180.0},
                        {"rear", {-1.0, 0.0, 0.8}, M_PI, 30.0 * M_PI / 180.0},
                        {"left", {2.0, 1.0, 1.0}, M_PI / 2, 45.0 * M_PI / 180.0},
                        {"right", {2.0, -1.0, 1.0}, -M_PI / 2, 45.0 * M_PI / 180.0}};
  for (const Spec& s : specs) {
    CameraInfo cam;
    cam.name = s.name;
    cam.calib_file = std::string(s.name) + "_calib_results.txt";
    cam.model = *MakeFisheyeModel(width, height, fov);
    cam.body_from_camera = CameraPose(s.pos, s.yaw, s.pitch);
    rig.cameras.push_back(cam);
  }
  return rig;
}

// Ground colour (BGR) at a body point.
using GroundTexture = std::function<cv::Vec3b(const Eigen::Vector2d&)>;

// Renders camera `cam` of `rig`: every pixel's ray meets the ground (nearest sample of
// `texture`, averaged over a 2x2 sub-pixel pattern); sky is black. Adds Gaussian noise.
inline cv::Mat RenderCamera(const CameraInfo& cam, const GroundTexture& texture,
                            double noise_sigma = 2.0, uint32_t seed = 1) {
  const OCamModel& m = cam.model;
  cv::Mat img(m.height(), m.width(), CV_8UC3, cv::Scalar(0, 0, 0));
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_sigma);
  const Eigen::Matrix3d r = cam.body_from_camera.linear();
  const Eigen::Vector3d t = cam.body_from_camera.translation();
  for (int v = 0; v < m.height(); ++v) {
    for (int u = 0; u < m.width(); ++u) {
      cv::Vec3d acc(0, 0, 0);
      int hits = 0;
      for (int s = 0; s < 4; ++s) {
        const Eigen::Vector3d ray =
            r * m.PixelToRay(Eigen::Vector2d(u - 0.25 + 0.5 * (s % 2), v - 0.25 + 0.5 * (s / 2)));
        if (!(ray.z() < -1e-3)) continue;
        const Eigen::Vector3d p = t - t.z() / ray.z() * ray;
        if (std::hypot(p.x() - t.x(), p.y() - t.y()) > 30.0) continue;
        acc += cv::Vec3d(texture(p.head<2>()));
        ++hits;
      }
      if (hits == 0) continue;
      for (int c = 0; c < 3; ++c)
        img.at<cv::Vec3b>(v, u)[c] = cv::saturate_cast<uint8_t>(acc[c] / hits + noise(rng));
    }
  }
  return img;
}

// A parking aisle in body coordinates: slot lines (15 cm, white) every 2.5 m on both sides
// from |y| = 2.5 m to 7.5 m, and a yellow lane line (12 cm) along y = 0.9 .. 1.02 m ahead
// of x = 5 m. Rectangles as (centre, half length along x, half width along y).
struct TestStripe {
  Eigen::Vector2d centre;
  Eigen::Vector2d half;  // half extent along x and y
  bool yellow = false;
};
inline std::vector<TestStripe> ParkingStripes() {
  std::vector<TestStripe> s;
  for (double x = -7.5; x <= 10.0; x += 2.5) {
    s.push_back({{x, 5.0}, {0.075, 2.5}, false});
    s.push_back({{x + 1.2, -5.0}, {0.075, 2.5}, false});
  }
  s.push_back({{8.0, 0.96}, {3.0, 0.06}, true});
  return s;
}

// Asphalt (grey, with a deterministic texture) and the stripes' paint.
inline GroundTexture ParkingTexture(const std::vector<TestStripe>& stripes) {
  return [stripes](const Eigen::Vector2d& p) {
    for (const TestStripe& s : stripes) {
      const Eigen::Vector2d d = (p - s.centre).cwiseAbs();
      if (d.x() <= s.half.x() && d.y() <= s.half.y())
        return s.yellow ? cv::Vec3b(40, 190, 215) : cv::Vec3b(215, 215, 215);
    }
    const double n = 8.0 * std::sin(7.3 * p.x() + 2.1 * std::sin(3.1 * p.y())) *
                     std::cos(5.7 * p.y() - 1.3 * p.x());
    const uint8_t g = cv::saturate_cast<uint8_t>(95.0 + n);
    return cv::Vec3b(g, g, static_cast<uint8_t>(g + 3));
  };
}

}  // namespace lessmap::testing
