// Proprioceptive sensors: IMU (gyro + accelerometer) and per-wheel speeds, simulated from a
// Trajectory. Noise models are the usual continuous-time ones discretized at the sensor
// rate: white noise sigma_d = density * sqrt(rate); bias random walk per step
// sigma_b = random_walk * sqrt(1 / rate). Defaults are consumer MEMS / ABS-encoder grade.
//
// Both functions are pure (seeded, no globals) and thread-compatible.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "common/sensor/samples.h"
#include "tests/sim/route.h"

namespace lessmap::sim {

inline constexpr double kGravityMps2 = 9.80665;

struct ImuConfig {
  double rate_hz = 100;
  // Gyro, rad/s. Consumer MEMS grade with margin: data sheets give 1.7-2.4e-4 rad/s/sqrt(Hz)
  // (MPU-9250 0.01, BMI088 0.014 deg/s/sqrt(Hz)); twice that for vibration on a car. The
  // bias random walk is a bias instability of a few deg/h. (Until session 8: 0.005 and 5e-5,
  // 10-70 times a data sheet; tests/bench/RESULTS.md, mapping.)
  double gyro_noise_density = 5e-4;       // rad/s/sqrt(Hz)
  double gyro_bias_random_walk = 1e-5;    // rad/s^2/sqrt(Hz)
  double gyro_bias_init_sigma = 0.002;    // rad/s
  // Accelerometer, m/s^2.
  double accel_noise_density = 0.05;      // m/s^2/sqrt(Hz)
  double accel_bias_random_walk = 1e-3;   // m/s^3/sqrt(Hz)
  double accel_bias_init_sigma = 0.05;    // m/s^2
};

struct WheelConfig {
  double rate_hz = 50;
  double scale_error_sigma = 0.005;       // per-wheel constant scale factor (tyre radius)
  double noise_sigma_mps = 0.02;          // white noise per sample while rolling
  double slip_probability_per_s = 0.02;   // onset rate of slip bursts
  double slip_magnitude = 0.1;            // relative over-read of a slipping wheel
  double track_m = 1.6;
  double wheelbase_m = 2.7;
};

// IMU samples at rate_hz over [start_ns, end_ns] of `trajectory`, in the body frame B:
//   gyro  = angular_velocity_body + b_g + n_g
//   accel = R_wb^T (a_world - g_world) + b_a + n_a,   g_world = (0, 0, -9.80665)
// so a level vehicle at rest reads +9.81 on z. If `true_gyro_bias` is not null it receives
// the gyro bias of each sample (same length as the result).
std::vector<ImuSample> SimulateImu(const Trajectory& trajectory, const ImuConfig& config,
                                   uint64_t seed,
                                   std::vector<Eigen::Vector3d>* true_gyro_bias = nullptr);

// Wheel rim speeds at rate_hz: each wheel's speed is that of its contact point under the
// body's planar motion (rear: v -/+ yaw_rate * track / 2; front: by its own turning radius
// through the steering), times a constant per-wheel scale factor, plus noise, plus short
// slip bursts that over-read one wheel. A wheel at standstill reads exactly 0 (encoders
// do not tick).
std::vector<WheelSample> SimulateWheels(const Trajectory& trajectory, const WheelConfig& config,
                                        uint64_t seed);

}  // namespace lessmap::sim
