// The simulated vehicle's surround-view rig (DESIGN.md section 4): four fisheye cameras at
// the front bumper, the rear and both mirrors, plus the sensor rates, and the calibration
// error a real vehicle's written calibration carries.
//
// Frames: body B (x forward, y left, z up, origin at the rear-axle centre on the ground);
// camera (x right, y down, z forward). Units: metres, radians (degrees only where named).
#pragma once

#include <cstdint>

#include "absl/status/statusor.h"
#include "common/camera/rig.h"

namespace lessmap::sim {

// Mounting of one camera on the body: position in B and viewing direction.
struct CameraMount {
  const char* name;
  Eigen::Vector3d position_m;  // camera centre in B
  double yaw_deg;              // viewing direction about B's z axis (0 = forward, 90 = left)
  double pitch_down_deg;       // below the horizontal
  double roll_deg;             // about the optical axis (small mounting imperfection)
  double k2;                   // fisheye radial distortion, r = f (a + k2 a^3)
  Eigen::Vector2d center_offset_px;  // optical centre offset from the image centre
};

// The four mounts of MakeSurroundRig, in camera order front, rear, left, right.
const CameraMount* SurroundMounts();  // kNumSurroundCameras entries
inline constexpr int kNumSurroundCameras = 4;
inline constexpr double kSurroundFovDeg = 190.0;

// Builds the rig that renders the images (the "true" rig): OCam intrinsics from
// MakeFisheyeModel(width, height, 190 deg, ...) with small per-camera distortion and centre
// offsets, extrinsics from SurroundMounts(), calib files "<name>_calib_results.txt", camera
// 10 Hz, IMU 100 Hz, wheels 50 Hz. Errors: InvalidArgument for sizes below 32 px or above
// 8192 px.
absl::StatusOr<Rig> MakeSurroundRig(int width = 640, int height = 480);

// The calibration a vehicle would have written for `truth`: every camera's body_from_camera
// is composed with a random rigid error whose rotation angle is exactly
// `rotation_error_deg` (uniformly random axis) and whose translation has norm exactly
// `translation_error_m` (uniformly random direction). Intrinsics and rates are unchanged.
// Deterministic for a given seed. Errors of 0 return `truth` unchanged.
Rig PerturbRig(const Rig& truth, double rotation_error_deg = 0.5,
               double translation_error_m = 0.01, uint64_t seed = 1);

// Rotation of a camera looking along `yaw` (about B's z), pitched down by `pitch_down`,
// rolled by `roll` about its optical axis: the linear part of body_from_camera.
Eigen::Matrix3d BodyFromCameraRotation(double yaw_rad, double pitch_down_rad, double roll_rad);

}  // namespace lessmap::sim
