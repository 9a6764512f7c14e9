#include "client_sdk/odometry/odometry.h"

#include <functional>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

constexpr int64_t kT0 = 1'000'000'000'000LL;
constexpr int64_t kImuNs = 10'000'000, kWheelNs = 20'000'000, kFrameNs = 100'000'000;

// Feeds `seconds` of a gyro reading `gyro_z(t)` at 100 Hz, wheels at 50 Hz (zero speed) while
// `wheels_on(t)`, and frames without features at 10 Hz; returns the odometry's gyro bias.
double Drive(Odometry* odom, double seconds, const std::function<double(double)>& gyro_z,
             const std::function<bool(double)>& wheels_on) {
  double bias = 0.0;
  for (int64_t t = kT0; t <= kT0 + static_cast<int64_t>(seconds * 1e9); t += kImuNs) {
    const double s = static_cast<double>(t - kT0) * 1e-9;
    ImuSample imu;
    imu.timestamp_ns = t;
    imu.gyro_radps = Eigen::Vector3d(0, 0, gyro_z(s));
    imu.accel_mps2 = Eigen::Vector3d(0, 0, 9.81);
    odom->AddImu(imu);
    if ((t - kT0) % kWheelNs == 0 && wheels_on(s)) {
      WheelSample w;
      w.timestamp_ns = t;
      odom->AddWheel(w);
    }
    if ((t - kT0) % kFrameNs == 0) {
      FrameFeatures f;
      f.timestamp_ns = t;
      bias = odom->ProcessFrame(f).gyro_bias_radps;
    }
  }
  return bias;
}

// The test's gyro has no white noise, and the odometry is told so.
OdometryOptions NoiselessGyro() {
  OdometryOptions o;
  o.noise.gyro_noise_density = 1e-4;
  return o;
}

TEST(Odometry, StandstillMeasuresTheGyroBias) {
  Odometry odom(NoiselessGyro());
  const double bias = Drive(&odom, 4.0, [](double) { return 0.003; }, [](double) { return true; });
  EXPECT_NEAR(bias, 0.003, 2e-4);
}

// Wheel samples that stop arriving (a late or dropped wheel stream) say nothing about
// standing still: the gyro's turn rate over those intervals (the vehicle drives off half a
// second after the wheel stream stops) is not taken for its bias.
TEST(Odometry, AnIntervalWithoutWheelSamplesIsNoStandstill) {
  Odometry odom(NoiselessGyro());
  const double bias = Drive(
      &odom, 4.0, [](double s) { return s < 2.5 ? 0.0 : 0.3; }, [](double s) { return s < 2.0; });
  EXPECT_LT(std::abs(bias), 1e-3);
}

}  // namespace
}  // namespace lessmap
