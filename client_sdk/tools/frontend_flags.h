// Flags and helpers shared by the subcommands that run the perception front end.
#pragma once

#include <cmath>
#include <string>

#include <CLI/CLI.hpp>

#include "absl/status/statusor.h"
#include "client_sdk/calibration/self_calibration.h"
#include "common/frontend/front_end.h"
#include "common/io/dataset.h"
#include "common/io/sensor_cursor.h"

namespace lessmap::tools {

struct FrontEndFlags {
  std::string segmenter = "classical";
  std::string model_path;  // ONNX model for --segmenter dnn
  double cell_m = 0.025;
  double min_confidence = -1.0;  // < 0: the front end's default
  // Extrinsic self-calibration (client_sdk/calibration) from the data set's first driving
  // frames before the front end is built; the written rig is kept when it does not clearly
  // improve consistency.
  bool self_calibrate = true;
  int calib_frames = ExtrinsicRefinementOptions{}.max_frames;
  double calib_spacing_m = ExtrinsicRefinementOptions{}.min_frame_motion_m;
  // Largest lateral and longitudinal acceleration around a selected frame [m/s^2].
  double calib_max_accel_mps2 = ExtrinsicRefinementOptions{}.max_lateral_accel_mps2;
  // The written rig's tolerance: the calibration's zero-mean priors on each camera's rotation
  // correction and height change (0 m: heights held).
  double calib_rotation_sigma_deg = ExtrinsicRefinementOptions{}.rotation_prior_sigma_rad * 180.0 / M_PI;
  double calib_height_sigma_m = ExtrinsicRefinementOptions{}.height_prior_sigma_m;
  // Body pitch/roll from the data set's IMU and wheels in the projection to the ground
  // (FrontEnd::AddImu / AddWheel); off: the nominal level body.
  bool imu_attitude = true;
  // The same inside the self-calibration's front end. On since the simulated gyro is
  // consumer grade (session 8): the estimate's settling offset that once entered the refined
  // rig is now smaller than the wobble it removes (tests/bench/RESULTS.md, extrinsic
  // self-calibration, session 9).
  bool calib_imu_attitude = true;
};

// Adds --segmenter, --model, --cell, --min-confidence, --[no-]self-calibrate,
// --calib-frames, --calib-spacing, --calib-max-accel, --calib-rotation-sigma, --calib-height-sigma,
// --[no-]imu-attitude and --[no-]calib-imu-attitude to `cmd`.
void AddFrontEndFlags(CLI::App* cmd, FrontEndFlags* flags);

// Builds the front end for the data set's calibration, refined first by SelfCalibrate()
// unless flags.self_calibrate is off (one summary line goes to stderr). Callers feed it the
// data set's IMU and wheel samples up to each frame (SensorCursor::FeedUntil(t, front_end));
// with flags.imu_attitude off it ignores them.
absl::StatusOr<FrontEnd> MakeFrontEnd(const Dataset& dataset, const FrontEndFlags& flags);

// Runs the front end with the written rig on up to flags.calib_frames driving frames from the
// start of the data set (standstills skipped, at least flags.calib_spacing_m apart) and refines
// the camera rotations and heights from them. Uses the images, IMU and wheels only, never the
// ground truth.
absl::StatusOr<ExtrinsicRefinementResult> SelfCalibrate(const Dataset& dataset,
                                                        const FrontEndFlags& flags);
// One line: quality, consistency before/after, per-camera correction.
std::string CalibrationSummary(const ExtrinsicRefinementResult& r);

// Ground-truth world_from_body at `timestamp_ns` (nearest recorded pose within 5 ms).
absl::StatusOr<StampedPose> GroundTruthPose(const Dataset& dataset, int64_t timestamp_ns);

// The data set's IMU and wheel replay (common/io/sensor_cursor.h).
using ::lessmap::SensorCursor;

}  // namespace lessmap::tools
