// The vehicle's sensor rig: four fisheye cameras with their extrinsics, and sensor rates.
// Stored as calib/rig.yaml plus one OCamCalib file per camera (DESIGN.md section 15).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "common/camera/ocam_model.h"

namespace lessmap {

struct CameraInfo {
  std::string name;        // e.g. "front", "rear", "left", "right"
  std::string calib_file;  // OCamCalib file name, relative to the calib/ directory
  OCamModel model;
  // Camera frame (x right, y down, z forward) to body frame B (x forward, y left, z up).
  Eigen::Isometry3d body_from_camera = Eigen::Isometry3d::Identity();
};

struct Rig {
  std::vector<CameraInfo> cameras;
  double camera_rate_hz = 10.0;
  double imu_rate_hz = 100.0;
  double wheel_rate_hz = 50.0;
  double wheelbase_m = 2.7;  // front to rear axle
  double track_m = 1.6;      // left to right wheel centres
  Eigen::Isometry3d body_from_imu = Eigen::Isometry3d::Identity();
};

// Reads `calib_dir`/rig.yaml and the OCamCalib files it names; validates all of it.
absl::StatusOr<Rig> ReadRig(const std::string& calib_dir);
// Writes rig.yaml and one OCamCalib file per camera into `calib_dir` (created if missing).
absl::Status WriteRig(const Rig& rig, const std::string& calib_dir);

}  // namespace lessmap
