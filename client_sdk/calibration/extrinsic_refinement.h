// Online extrinsic self-calibration: per-camera rotation and height corrections of the written
// rig from a short stretch of the vehicle's own driving (no ground truth, no calibration target).
//
// Why: the front end projects pixels to the ground with the written calibration, and 0.5 deg
// of rotation error moves ground points by 5-15 cm at 2-4 m range, the largest error of the
// whole system. The same marking is seen over a few seconds at different ranges and by
// different cameras (front first, mirrors later, rear last); only the right extrinsics make
// all those sightings agree.
//
// Method (one joint least-squares problem, refreshed correspondences, ICP style):
//   unknowns   delta_c (rotation vector, camera frame, body_from_camera' = body_from_camera *
//              Exp(delta_c)) and, when height_prior_sigma_m > 0 (the default), h_c (the
//              camera centre's height change; else h_c = 0) for every camera, the SE(2) pose of every selected frame (first one fixed: gauge) and the gyro
//              z bias;
//   model      a contour point p (B, z = 0) owned by camera c is the camera ray
//              r = R_c^T (p - t_c); corrected, it meets the ground at
//              p'(delta_c, h_c) = t_c + s R_c Exp(delta_c) r with
//              s = -(t_c,z + h_c) / (R_c Exp(delta_c) r)_z;
//   residuals  point-to-line distance (the target point's contour normal) between the points
//              of frame k and the nearest same-class point with an agreeing normal in frame
//              k + g, for gaps g (frames 2, 5, 10, 20 by default), Huber loss; planar wheel +
//              gyro preintegration between consecutive frames with its covariance (fixes
//              scale and the common yaw of all cameras vs the direction of travel); weak
//              zero-mean priors on every delta_c and h_c.
//   stages     A: poses and bias only (delta = 0): the written rig's best consistency;
//              B: everything free, started from A. The correction is accepted only when B's
//              residual RMS beats A's clearly; otherwise the written rig is kept.
//
// Frames: points and normals in the body frame B of their frame (metres, ground plane), as
// projected by the front end with the written rig. Poses are odometry-like (first frame = O).
// Thread safety: free functions without shared state; safe to call concurrently.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "client_sdk/odometry/wheel_gyro_preintegration.h"
#include "client_sdk/odometry/wheel_scale.h"
#include "common/camera/rig.h"
#include "common/frontend/bev.h"
#include "common/geometry/features.h"
#include "common/sensor/samples.h"

namespace lessmap {

// One contour point with the camera that saw it.
struct CalibrationPoint {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // B, metres, written rig
  Eigen::Vector2d normal = Eigen::Vector2d::UnitX();   // unit, outward
  int camera = -1;                                     // index into Rig::cameras
  Label label = Label::kWhitePaint;
};

struct CalibrationFrame {
  int64_t timestamp_ns = 0;
  std::vector<CalibrationPoint> points;
};

// The front end's contour points of one frame with their owner camera (the bird's-eye cell's
// owner in `stitcher`, the stitcher the features came from). Points without a line (no class)
// or in unowned cells are dropped. With `bev_label` (the frame's stitched Label image,
// FrontEnd::last_bev_label()), points within `clearance_cells` of an occluder or invalid cell
// are dropped too: a contour cut by a parked car follows the car's silhouette, which is not on
// the ground and moves with the viewpoint.
CalibrationFrame MakeCalibrationFrame(const FrameFeatures& features, const BevStitcher& stitcher,
                                      const cv::Mat* bev_label = nullptr, int clearance_cells = 2);

struct ExtrinsicRefinementOptions {
  // Frame selection (SelectCalibrationFrames): skip standstills and hard manoeuvres. Frames
  // 0.5 m apart: 150 of them span 75 m or more of driving, so the correction rests on many
  // markings, not on the few of the first 40 m (0.1 m apart; session 9: mean ground error 3.5
  // -> 2.6 cm on seven worlds). Turns up to 1 m/s^2 are kept: a side camera sees the markings
  // sweep through its range there, which pins its depression against its height (below). The
  // body's lean in them (~0.3 deg per m/s^2) no longer bends the cameras, because the front end
  // levels every point with the attitude it estimates from the IMU and wheels. Until session 20
  // both limits were 0.3 m/s^2 (steady driving only).
  int max_frames = 150;
  double min_frame_motion_m = 0.5;  // rear-axle travel since the last selected frame
  double max_lateral_accel_mps2 = 1.0;       // |speed * yaw rate| within the window
  double max_longitudinal_accel_mps2 = 1.0;  // |d speed / dt| within the window
  double steady_window_s = 0.5;              // +- around the frame (the lean lags)
  // Data: source points per frame and camera (evenly subsampled; targets use all points).
  int max_points_per_camera = 50;
  std::vector<int> frame_gaps = {2, 5, 10, 20};
  // Association: distance gate per outer iteration (halves from initial down to final) and
  // normal agreement.
  double initial_gate_m = 0.3;
  double final_gate_m = 0.08;
  double max_normal_angle_rad = 0.5;
  int outer_iterations_poses = 4;       // stage A
  int outer_iterations_calibration = 5;  // stage B
  int solver_iterations = 10;           // Levenberg-Marquardt iterations per outer iteration
  // Residuals: point-to-line sigma and Huber threshold (metres).
  double residual_sigma_m = 0.02;
  double huber_m = 0.03;
  // Priors: zero-mean rotation correction, gyro bias, wheel + gyro noise.
  double rotation_prior_sigma_rad = 1.0 * M_PI / 180.0;
  // Camera heights: a fourth unknown per camera with this zero-mean prior (the written rig's
  // tolerance, 1 cm); 0 holds them at the written values. A 1 cm height error is a 1 % scale
  // error of that camera's ground; with heights held, the depressions absorb it and get the
  // range wrong. Freed with steady frames only, a side camera's depression went wrong on two
  // of nine worlds (session 12). With the turns above and the wheels' scale below as well,
  // the mean ground error of the nine worlds falls from 2.61 to 1.50 cm and every world
  // improves (tests/bench/RESULTS.md, session 20).
  double height_prior_sigma_m = 0.01;
  double gyro_bias_sigma_radps = 0.005;
  PreintegrationNoise noise;
  // The wheels' scale learned from the gyro in the turns of the calibration's stretch
  // (WheelScaleEstimator; its track and wheelbase are taken from the rig) divides the wheel
  // speeds. The wheels fix the scale all cameras share; with the heights free, a raw tyre
  // radius error (0.35 % RMS, up to 0.7 % in the simulator) would otherwise enter every
  // camera's height. wheel_scale.enabled = false keeps the raw wheels.
  WheelScaleOptions wheel_scale;
  // Acceptance: relative RMS improvement over the written rig, largest plausible correction,
  // least data.
  double min_rms_improvement = 0.05;
  double max_correction_rad = 2.0 * M_PI / 180.0;
  int min_frames = 30;
  int min_residuals_per_camera = 300;  // fewer: that camera keeps its written rotation
  int num_threads = 1;
};

enum class CalibrationQuality {
  kAccepted,       // refined rig is clearly more consistent
  kNoImprovement,  // solved, but not clearly better: written rig kept
  kImplausible,    // a correction beyond max_correction_rad: written rig kept
  kTooLittleData,  // too few frames or matches to decide: written rig kept
};
const char* CalibrationQualityName(CalibrationQuality q);

struct CameraCorrection {
  std::string name;
  Eigen::Vector3d rotation_rad = Eigen::Vector3d::Zero();  // delta_c, camera frame
  double height_m = 0.0;  // change of the camera centre's height (body z)
  double angle_deg = 0.0;
  int num_residuals = 0;  // point-to-line residuals involving this camera (last stage)
  bool estimated = false;  // false: too little data, held at zero
};

struct ExtrinsicRefinementResult {
  Rig rig;  // the refined rig when accepted, else the written rig unchanged
  CalibrationQuality quality = CalibrationQuality::kTooLittleData;
  bool accepted() const { return quality == CalibrationQuality::kAccepted; }
  std::string message;  // one line for logs
  std::vector<CameraCorrection> cameras;  // as estimated, even when not accepted
  // Point-to-line consistency of the matched points, within the final gate: written rig
  // (stage A) and refined rig (stage B).
  double rms_before_m = 0.0, rms_after_m = 0.0;
  int inliers_before = 0, inliers_after = 0;
  double cost_before = 0.0, cost_after = 0.0;  // Ceres final cost of stage A and B
  int frames_used = 0;
  double gyro_bias_radps = 0.0;
  double wheel_scale = 1.0;  // rear axle's, as used (1 when not learned)
  double solve_seconds = 0.0;
};

// Indices of frames (into `frame_timestamps_ns`, sorted) to calibrate from: the first frames
// at which the rear axle moved at least `min_frame_motion_m` since the previously selected
// one and whose surrounding window is steady (accelerations below the options' limits), at
// most `max_frames`.
std::vector<size_t> SelectCalibrationFrames(const std::vector<int64_t>& frame_timestamps_ns,
                                            const std::vector<ImuSample>& imu,
                                            const std::vector<WheelSample>& wheel,
                                            const ExtrinsicRefinementOptions& options = {});

// Estimates the rotation corrections from `frames` (time order, with the IMU and wheel
// samples covering them). Errors: InvalidArgument for unsorted frames or points naming a
// camera the rig lacks. Too little data is not an error: the result keeps the written rig and
// says why.
absl::StatusOr<ExtrinsicRefinementResult> RefineExtrinsics(
    const Rig& written_rig, const std::vector<CalibrationFrame>& frames,
    const std::vector<ImuSample>& imu, const std::vector<WheelSample>& wheel,
    const ExtrinsicRefinementOptions& options = {});

// `rig` with body_from_camera.linear() = R_c * Exp(rotations[c]) for every camera.
Rig ApplyRotationCorrections(const Rig& rig, const std::vector<Eigen::Vector3d>& rotations);

// Angle [rad] of the relative rotation between two body_from_camera rotations.
double RotationAngleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

}  // namespace lessmap
