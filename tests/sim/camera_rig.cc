#include "tests/sim/camera_rig.h"

#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"

namespace lessmap::sim {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

// Positions follow a mid-size car (wheelbase 2.7 m, front overhang 1.0 m, rear 1.0 m);
// the small roll and yaw offsets stand for real mounting tolerances.
const CameraMount kMounts[kNumSurroundCameras] = {
    {"front", {3.70, 0.00, 0.60}, 0.0, 28.0, 0.4, 0.020, {3.0, -2.0}},
    {"rear", {-1.00, 0.02, 0.80}, 180.0, 32.0, -0.3, 0.015, {-2.5, 1.5}},
    {"left", {2.00, 1.00, 1.00}, 90.5, 56.0, 0.6, 0.025, {1.5, 2.5}},
    {"right", {2.00, -1.00, 1.00}, -89.6, 54.0, -0.5, 0.018, {-1.0, -3.0}},
};

}  // namespace

const CameraMount* SurroundMounts() { return kMounts; }

Eigen::Matrix3d BodyFromCameraRotation(double yaw, double pitch_down, double roll) {
  // Columns are the camera axes expressed in B: x right, y down, z forward.
  const Eigen::Vector3d forward(std::cos(pitch_down) * std::cos(yaw),
                                std::cos(pitch_down) * std::sin(yaw), -std::sin(pitch_down));
  const Eigen::Vector3d right(std::sin(yaw), -std::cos(yaw), 0.0);
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d r;
  r.col(0) = right;
  r.col(1) = down;
  r.col(2) = forward;
  return r * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

absl::StatusOr<Rig> MakeSurroundRig(int width, int height) {
  if (width < 32 || height < 32 || width > 8192 || height > 8192)
    return absl::InvalidArgumentError(absl::StrCat(
        "camera image size must be 32..8192 px per side, got ", width, "x", height));
  Rig rig;
  rig.camera_rate_hz = 10.0;
  rig.imu_rate_hz = 100.0;
  rig.wheel_rate_hz = 50.0;
  rig.wheelbase_m = 2.7;
  rig.track_m = 1.6;
  // IMU under the centre console, 1.2 m ahead of the rear axle, axes aligned with B.
  rig.body_from_imu = Eigen::Isometry3d::Identity();
  rig.body_from_imu.translation() << 1.2, 0.0, 0.4;
  const double scale = width / 640.0;  // centre offsets scale with resolution
  for (int i = 0; i < kNumSurroundCameras; ++i) {
    const CameraMount& m = kMounts[i];
    auto model = MakeFisheyeModel(width, height, kSurroundFovDeg * kDegToRad, m.k2,
                                  m.center_offset_px * scale);
    if (!model.ok())
      return absl::InternalError(
          absl::StrCat("fisheye model for camera ", m.name, ": ", model.status().message()));
    CameraInfo cam;
    cam.name = m.name;
    cam.calib_file = absl::StrCat(m.name, "_calib_results.txt");
    cam.model = *std::move(model);
    cam.body_from_camera = Eigen::Isometry3d::Identity();
    cam.body_from_camera.linear() = BodyFromCameraRotation(
        m.yaw_deg * kDegToRad, m.pitch_down_deg * kDegToRad, m.roll_deg * kDegToRad);
    cam.body_from_camera.translation() = m.position_m;
    rig.cameras.push_back(std::move(cam));
  }
  return rig;
}

Rig PerturbRig(const Rig& truth, double rotation_error_deg, double translation_error_m,
               uint64_t seed) {
  Rig out = truth;
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + 0x51ED);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto random_unit = [&]() {
    Eigen::Vector3d v;
    do {
      v = Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    } while (v.norm() < 1e-6);
    return v.normalized();
  };
  for (CameraInfo& cam : out.cameras) {
    const Eigen::Vector3d axis = random_unit();
    const Eigen::Vector3d dir = random_unit();
    // The error is applied about the camera centre (right-multiplied, in the camera frame):
    // the orientation error is exactly the angle, the position error exactly the norm.
    Eigen::Isometry3d delta = Eigen::Isometry3d::Identity();
    delta.linear() =
        Eigen::AngleAxisd(rotation_error_deg * kDegToRad, axis).toRotationMatrix();
    cam.body_from_camera = cam.body_from_camera * delta;
    cam.body_from_camera.translation() += translation_error_m * dir;
  }
  return out;
}

}  // namespace lessmap::sim
