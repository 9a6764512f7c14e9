// Planar preintegration of gyro yaw rate and rear-axle wheel speed (DESIGN.md section 7):
// the relative motion between two times, its covariance, and its first-order sensitivity to
// the gyro z bias, so a graph can re-estimate the bias without re-integrating.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/se2.h"
#include "common/sensor/samples.h"

namespace lessmap {

struct PreintegrationNoise {
  // The gyro's data-sheet figures with margin (consumer MEMS; the simulator's sim::ImuConfig).
  double gyro_noise_density = 5e-4;    // rad/s/sqrt(Hz), white noise of the yaw rate
  double gyro_bias_random_walk = 1e-5;  // rad/s^2/sqrt(Hz)
  double wheel_speed_sigma_mps = 0.02;  // per-sample noise of one wheel
  double wheel_scale_sigma = 0.005;     // unknown scale factor of the wheel speed
  double lateral_slip_sigma_mps = 0.02; // side slip the planar model cannot see
};

// Relative motion start_from_end over [start_ns, end_ns].
struct PreintegratedMotion {
  int64_t start_ns = 0;
  int64_t end_ns = 0;
  SE2 delta;                                             // start_from_end
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // of (x, y, yaw)
  Eigen::Vector3d d_delta_d_bias = Eigen::Vector3d::Zero();  // d(x, y, yaw) / d(gyro z bias)
  double distance_m = 0.0;
  double gyro_bias_used = 0.0;  // bias subtracted during integration [rad/s]

  // The delta re-linearized for another bias estimate (first order).
  SE2 DeltaWithBias(double gyro_bias) const {
    const Eigen::Vector3d v = delta.ToVector() + d_delta_d_bias * (gyro_bias - gyro_bias_used);
    return SE2::FromVector(v);
  }
  // The covariance with a bias estimate of variance `bias_var` [rad^2/s^2]: that error is
  // common to every increment integrated with one estimate, so `covariance` leaves it out.
  Eigen::Matrix3d CovarianceWithBias(double bias_var) const {
    return covariance + d_delta_d_bias * d_delta_d_bias.transpose() * bias_var;
  }
};

// Integrates samples (sorted by time, covering [start_ns, end_ns] as far as available; rates
// of 50-200 Hz) with the given gyro bias; the rear axle's speed is divided by `wheel_scale`
// (WheelScaleEstimator). Wheel speed is interpolated to IMU times.
PreintegratedMotion Preintegrate(const std::vector<ImuSample>& imu,
                                 const std::vector<WheelSample>& wheel, int64_t start_ns,
                                 int64_t end_ns, double gyro_bias_radps,
                                 const PreintegrationNoise& noise = {}, double wheel_scale = 1.0);

}  // namespace lessmap
