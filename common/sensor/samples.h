// Raw proprioceptive samples as recorded in a data set (imu.csv, wheel.csv).
#pragma once

#include <array>
#include <cstdint>

#include <Eigen/Core>

namespace lessmap {

// IMU sample in the body frame B (x forward, y left, z up).
struct ImuSample {
  int64_t timestamp_ns = 0;
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_mps2 = Eigen::Vector3d::Zero();  // specific force, includes gravity
};

// Per-wheel speeds (rim speed, m/s), order front-left, front-right, rear-left, rear-right.
struct WheelSample {
  int64_t timestamp_ns = 0;
  std::array<double, 4> speed_mps{0.0, 0.0, 0.0, 0.0};
  // Mean speed of the rear axle: the body origin is the rear-axle centre.
  double RearAxleSpeed() const { return 0.5 * (speed_mps[2] + speed_mps[3]); }
};

}  // namespace lessmap
