// Odometry (DESIGN.md section 7, paper III-D): each frame's contour points are registered to
// the current reference keyframe's features with the normal-assisted point-to-line engine,
// initialised and constrained by planar preintegration of gyro yaw rate and wheel speed (the
// wheels' scale learned from the gyro in turns, WheelScaleEstimator). The
// prior enters the registration as information, so directions the markings leave
// unobservable (a corridor of parallel lines) follow the wheels and gyro. The gyro z bias is
// re-estimated from the registered yaw by a scalar Kalman filter.
//
// Frames: the odometry frame O is the body frame at the first processed frame.
// Thread safety: not thread safe; one owner feeds it in time order.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include "client_sdk/odometry/wheel_gyro_preintegration.h"
#include "client_sdk/odometry/wheel_scale.h"
#include "common/geometry/features.h"
#include "common/geometry/se2.h"
#include "common/registration/point_to_line.h"
#include "common/sensor/samples.h"

namespace lessmap {

struct OdometryOptions {
  RegistrationOptions registration;
  PreintegrationNoise noise;
  // A new reference keyframe when the frame moved this far from the current one.
  double keyframe_distance_m = 1.0;
  double keyframe_angle_rad = 0.15;
  // Registration results with fewer inliers than this fraction fall back to the prediction.
  double min_inlier_ratio = 0.3;
  // Gyro bias filter: initial sigma and random walk per second.
  double gyro_bias_sigma_radps = 0.005;
  double gyro_bias_walk_radps = 2e-4;
  // Heading source. A small camera calibration error (the simulator's default 0.5 deg) biases
  // registered yaw by ~0.07 deg per metre; the gyro with its bias learned at standstills drifts
  // less (320 m route: odometry ATE 0.84 % vs 1.29 % of length). Registration still gives the
  // translation.
  bool yaw_from_gyro = true;
  bool bias_from_registration = false;  // learn the gyro bias from registered yaw while moving
  // The rear axle's scale from the gyro in turns (WheelScaleEstimator); the wheel speeds are
  // divided by it.
  WheelScaleOptions wheel_scale;
};

struct OdometryResult {
  int64_t timestamp_ns = 0;
  SE2 odom_from_body;                         // pose in O
  // Covariance of the pose relative to the reference keyframe it was registered to.
  Eigen::Matrix3d reference_covariance = Eigen::Matrix3d::Zero();
  SE2 predicted_odom_from_body;               // wheels + gyro only
  bool registered = false;                    // registration result used
  bool degenerate = false;
  double inlier_ratio = 0.0;
  int iterations = 0;
  double gyro_bias_radps = 0.0;
  bool new_reference = false;                 // this frame became the reference keyframe
};

class Odometry {
 public:
  explicit Odometry(OdometryOptions options = {});

  void AddImu(const ImuSample& s);
  void AddWheel(const WheelSample& s);
  // Processes one frame (features in B). Call after the IMU/wheel samples up to its time.
  OdometryResult ProcessFrame(const FrameFeatures& frame);

  // Preintegrated motion between two times with the current bias (for graph factors). Covers
  // only the samples still held: the last 2 s, and everything since RetainSamplesFrom().
  PreintegratedMotion Preintegrated(int64_t start_ns, int64_t end_ns) const;
  // Holds the IMU and wheel samples from `t_ns` on (a graph's last node), however long ago,
  // so a factor spanning a standstill still integrates its whole interval.
  void RetainSamplesFrom(int64_t t_ns) { retain_from_ns_ = t_ns; }
  double gyro_bias() const { return bias_; }
  double gyro_bias_variance() const { return bias_var_; }
  const WheelScaleEstimator& wheel_scale() const { return wheel_scale_; }
  // A measurement of the gyro bias from outside the odometry (the localizer's map fixes): over
  // an interval the odometry's yaw turned `z_radps` per second more than the true one while it
  // applied the bias `bias_used_radps` on average, so the bias is off by z - (bias - used).
  // `var` is the measurement's variance (rad/s)^2. One Kalman update of the same filter the
  // standstills feed; a measurement beyond 3 sigma is refused (false).
  bool ObserveYawRateError(double z_radps, double bias_used_radps, double var);

 private:
  void DropOldSamples(int64_t before_ns);
  // Feeds the wheel samples not yet fed that the IMU samples bracket to the scale estimator.
  void FeedWheelScale();

  OdometryOptions options_;
  std::vector<ImuSample> imu_;
  std::vector<WheelSample> wheel_;
  bool initialized_ = false;
  int64_t last_ns_ = 0;
  SE2 last_pose_;
  // Reference keyframe: its pose in O and its registration target.
  SE2 ref_pose_;
  int64_t ref_ns_ = 0;
  RegistrationTarget ref_target_;
  double bias_ = 0.0;
  double bias_var_ = 0.0;
  int64_t retain_from_ns_ = INT64_MAX;
  WheelScaleEstimator wheel_scale_;
  int64_t wheel_scale_fed_ns_ = INT64_MIN;
};

}  // namespace lessmap
