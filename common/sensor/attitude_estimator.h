// Body attitude (pitch, roll relative to the ground plane) from the vehicle's own IMU and
// wheels, for the front end's projection to the ground (DESIGN.md section 5.2: the IPM tables
// assume the nominal, level body; braking, turns and bumps tilt it by a few tenths of a
// degree, which moves ground points 6 m away by several centimetres).
//
// Convention (the simulator's and the calibration's): level_from_body = Ry(pitch) * Rx(roll),
// B is x forward, y left, z up; + pitch = nose down, + roll = left side up. The level frame is
// the planar frame (x, y, yaw) of the body origin, the rear-axle centre on the ground.
//
// Method: per axis a linear Kalman filter on the suspension's body mode. Pitch and roll are
// damped oscillators (natural frequency and damping of a passenger car's body modes, in the
// options) about an equilibrium that follows the known acceleration: pitch_eq = k_p * a_long
// (braking pitches the nose down), roll_eq = k_r * v * yaw_rate (a turn leans the body out),
// with the gains k estimated online. The gyro measures the tilt rates plus a bias (estimated).
// The accelerometer measures the tilt against gravity plus its own bias (estimated: the
// oscillator returns to the nominal attitude, so a lasting offset is the sensor's): pitch as
// the gap between its forward force and the wheels' acceleration (the filter carries the
// forward speed, which the wheels measure; median of four per-wheel estimates of the
// rear-axle speed, so one slipping wheel does not move it), roll as its lateral force minus
// the known centripetal acceleration v * yaw rate. The oscillator prior was what made a noisy
// gyro usable (angle random walk 0.3 deg/sqrt(s) at 0.005 rad/s/sqrt(Hz), as large as the
// wobble); with a consumer part (5e-4, 0.03 deg/sqrt(s)) the gyro tracks the wobble and the
// prior holds the slow equilibrium against the accelerometer's noise.
//
// Causal (every estimate uses samples up to its time only), so the online SDK and offline
// tools share one engine. Thread-compatible: one estimator per vehicle stream.
#pragma once

#include <cstdint>
#include <deque>

#include <Eigen/Core>

#include "common/sensor/samples.h"

namespace lessmap {

// Pitch and roll of B relative to the nominal (calibrated, level) body [rad].
struct BodyAttitude {
  double pitch_rad = 0.0;
  double roll_rad = 0.0;
  bool IsLevel() const { return pitch_rad == 0.0 && roll_rad == 0.0; }
};

struct AttitudeEstimatorOptions {
  // Sensor noise (white, per sqrt(Hz)) the filter assumes; defaults are consumer MEMS grade.
  double gyro_noise_density = 5e-4;        // rad/s/sqrt(Hz)
  double gyro_bias_random_walk = 2e-5;     // rad/s^2/sqrt(Hz)
  double gyro_bias_init_sigma = 0.005;     // rad/s
  double accel_noise_density = 0.05;       // m/s^2/sqrt(Hz)
  double accel_bias_random_walk = 2e-3;    // m/s^3/sqrt(Hz)
  double accel_bias_init_sigma = 0.06;     // m/s^2
  // Lateral force not explained by v * yaw rate and roll (heave, yaw-rate noise) [m/s^2/sqrt(Hz)].
  double lateral_model_noise_density = 0.03;
  // Per-sample noise of the rear-axle speed from the wheels [m/s].
  double wheel_speed_sigma = 0.02;
  double wheel_track_m = 1.6;
  double wheelbase_m = 2.7;
  // Body modes: natural frequency [Hz], damping ratio, and the RMS tilt the road excites
  // around the equilibrium [deg] (sets the process noise).
  double pitch_frequency_hz = 1.5, roll_frequency_hz = 1.4;
  double damping_ratio = 0.3;
  double excited_tilt_rms_deg = 0.10;
  // Priors of the equilibrium gains [deg per m/s^2]: a passenger car squats under
  // acceleration (nose up, k_p < 0) and dives under braking, and leans out of a turn (k_r > 0);
  // typical pitch and roll gradients are 1.5-3 and 3-6 deg per g.
  double pitch_gain_prior_deg = -0.25, roll_gain_prior_deg = 0.35;
  double gain_prior_sigma_deg = 0.15;
  // Estimates are not reported (level is) until this long after the first IMU sample [s].
  double warmup_s = 0.5;
};

class AttitudeEstimator {
 public:
  explicit AttitudeEstimator(const AttitudeEstimatorOptions& options = {});

  // Each stream in time order. The two streams need not be interleaved: samples wait in a
  // short queue and are filtered in merged time order (a caller may hand over all IMU samples
  // of a frame interval, then its wheel samples).
  void AddImu(const ImuSample& s);
  void AddWheel(const WheelSample& s);
  // Filters every queued sample up to `timestamp_ns`.
  void AdvanceTo(int64_t timestamp_ns);

  // True once the filter has run for warmup_s on IMU samples.
  bool ready() const;
  // The attitude relative to the nominal at `timestamp_ns` (extrapolated from the last
  // filtered IMU sample with the estimated rates, at most 50 ms); level when not ready().
  // Call AdvanceTo(timestamp_ns) first.
  BodyAttitude AttitudeAt(int64_t timestamp_ns) const;
  // 1-sigma of pitch and roll [rad].
  Eigen::Vector2d sigma_pitch_roll() const;
  // Estimated gyro bias (x, y, z) [rad/s], accelerometer bias (x, y) [m/s^2] and the
  // equilibrium gains (k_p, k_r) [rad per m/s^2].
  Eigen::Vector3d gyro_bias() const { return {roll_(2), pitch_(2), bias_z_}; }
  Eigen::Vector2d accel_bias() const;
  Eigen::Vector2d equilibrium_gains() const { return {pitch_(5), roll_(4)}; }
  int64_t last_imu_ns() const { return last_imu_ns_; }

 private:
  // Pitch: [pitch, pitch rate, gyro y bias, forward speed, accel x bias / g, k_p].
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  // Roll: [roll, roll rate, gyro x bias, accel y bias / g, k_r].
  using Vec5 = Eigen::Matrix<double, 5, 1>;
  using Mat5 = Eigen::Matrix<double, 5, 5>;
  void Initialize(const ImuSample& s);
  void Step(const ImuSample& s, double dt);
  void FilterImu(const ImuSample& s);
  void FilterWheel(const WheelSample& s);
  // Filters queued samples in time order: those up to `horizon_ns`, and any sample older
  // than the other stream's newest.
  void Drain(int64_t horizon_ns);

  AttitudeEstimatorOptions o_;
  bool initialized_ = false;
  int64_t first_imu_ns_ = 0, last_imu_ns_ = 0;
  Vec6 pitch_ = Vec6::Zero();
  Mat6 pitch_p_ = Mat6::Zero();
  Vec5 roll_ = Vec5::Zero();
  Mat5 roll_p_ = Mat5::Zero();
  // Gyro z bias (learned at standstill) and the last bias-corrected yaw rate.
  double bias_z_ = 0.0, bias_z_weight_ = 0.0;
  double yaw_rate_ = 0.0, last_gyro_z_ = 0.0;
  // Smoothed known accelerations (forward from the accelerometer and pitch, lateral v * yaw
  // rate) that drive the equilibria.
  double accel_long_lp_ = 0.0, accel_lat_lp_ = 0.0;
  // Wheels.
  bool have_wheel_ = false, standstill_ = false;
  int64_t standstill_since_ns_ = 0;
  double wheel_speed_ = 0.0;
  std::deque<ImuSample> imu_queue_;
  std::deque<WheelSample> wheel_queue_;
};

}  // namespace lessmap
