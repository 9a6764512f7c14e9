// The wheels' scale (tyre radius) learned from the gyro in turns. A wheel's rim speed is its
// scale factor times the speed of its contact point. In a turn at yaw rate w the right and left
// contact points of one axle move at speeds that differ by w times the track (plus the
// steering geometry at the front). The gyro measures w and the track is known, so an axle's
// right-left difference reads its absolute scale; straight driving ties the front axle's scale
// to the rear's. Three linear measurements (v: the rear axle centre's speed, from the rear
// wheels over the current estimate):
//   RR - RL                    = s_r * track * (w - b) + a_r * mean_rear
//   FR - FL                    = s_f * D(v, w - b)     + a_f * mean_front
//   mean_front - G * mean_rear = (s_f - s_r) * G * v
// with s an axle's mean scale, a its right-left scale difference over s, b the gyro's bias,
// D(v, w) the right and left front contact points' speed difference and G their mean over v.
// The samples are averaged over blocks of 0.2 s first: the gyro's noise in w would otherwise
// bias the slopes towards zero (by its variance over w's, about 0.1 %). One Kalman filter over
// (s_r, a_r, s_f, a_f, b), linearised at the estimate. A block whose innovation is beyond the
// gate (a slipping wheel) is skipped whole, and so are reversing and slow samples.
//
// Thread safety: not thread safe; one owner feeds it in time order.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "common/sensor/samples.h"

namespace lessmap {

struct WheelScaleOptions {
  bool enabled = true;
  double track_m = 1.6;             // left to right wheel centres (the rig's track_m)
  double wheelbase_m = 2.7;         // front to rear axle (the rig's wheelbase_m)
  double scale_prior_sigma = 0.005; // one tyre's radius error
  double wheel_noise_sigma_mps = 0.02;  // per-sample noise of one wheel
  double gyro_noise_sigma_radps = 0.005;  // per-sample noise of the yaw rate at the wheel time
  // The gyro's bias, a state of its own: the odometry's estimate moves in steps at
  // standstills, which a slowly walking state would read as scale.
  double bias_prior_sigma_radps = 0.005;
  double bias_walk_radps = 2e-5;          // its random walk per sqrt(second)
  double min_speed_mps = 0.3;       // slower samples are skipped (encoder quantisation, stops)
  double gate_sigma = 4.0;          // innovation gate
  double block_s = 0.2;             // samples averaged over this long before an update

  // These options with a vehicle's axle geometry (Rig::track_m, Rig::wheelbase_m).
  WheelScaleOptions WithAxles(double track, double wheelbase) const {
    WheelScaleOptions o = *this;
    o.track_m = track;
    o.wheelbase_m = wheelbase;
    return o;
  }
};

class WheelScaleEstimator {
 public:
  explicit WheelScaleEstimator(WheelScaleOptions options = {});

  // One wheel sample with the gyro's yaw rate at its time (as measured, bias included).
  void Add(const WheelSample& s, double yaw_rate_radps);

  // The rear axle's mean scale factor (rim speed / true speed) and its variance.
  double rear_scale() const { return x_(0); }
  double rear_scale_variance() const { return p_(0, 0); }
  // Blocks of samples that updated the estimate, and those the gate refused.
  int blocks_used() const { return used_; }
  int blocks_gated() const { return gated_; }

 private:
  using Vec5 = Eigen::Matrix<double, 5, 1>;
  using Mat5 = Eigen::Matrix<double, 5, 5>;
  // One update with the mean of `n` samples.
  void Update(const std::array<double, 4>& m, double yaw_rate_radps, int n);

  WheelScaleOptions o_;
  Vec5 x_;  // s_r, a_r, s_f, a_f, b
  Mat5 p_;
  int64_t last_ns_ = 0;
  // The block being averaged.
  std::array<double, 4> block_sum_{};
  double block_rate_sum_ = 0.0;
  int block_n_ = 0;
  int64_t block_start_ns_ = 0;
  int used_ = 0;
  int gated_ = 0;
};

// Feeds `estimator` the wheel samples after `after_ns`, up to `until_ns` and the last IMU
// sample's time, each with the gyro's yaw rate interpolated linearly between the IMU samples
// around it (samples before the first IMU sample are skipped). Both vectors sorted by time.
// Returns the time of the last sample fed, or `after_ns` when none was.
int64_t FeedWheelScale(WheelScaleEstimator& estimator, const std::vector<WheelSample>& wheel,
                       const std::vector<ImuSample>& imu, int64_t after_ns,
                       int64_t until_ns = INT64_MAX);

}  // namespace lessmap
