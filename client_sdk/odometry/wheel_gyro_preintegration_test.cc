#include "client_sdk/odometry/wheel_gyro_preintegration.h"

#include "client_sdk/odometry/odometry.h"

#include <random>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

// Constant-speed circle: v = 2 m/s, yaw rate 0.2 rad/s for 5 s, gyro with a known bias.
void MakeCircle(double bias, double noise, std::vector<ImuSample>* imu, std::vector<WheelSample>* wheel,
                uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i <= 500; ++i) {
    ImuSample s;
    s.timestamp_ns = i * 10'000'000LL;
    s.gyro_radps.z() = 0.2 + bias + noise * n(rng);
    imu->push_back(s);
  }
  for (int i = 0; i <= 250; ++i) {
    WheelSample w;
    w.timestamp_ns = i * 20'000'000LL;
    w.speed_mps = {2.0, 2.0, 2.0 + 0.01 * n(rng), 2.0 + 0.01 * n(rng)};
    wheel->push_back(w);
  }
}

TEST(Preintegration, CircleMatchesClosedFormAndBiasJacobianCorrects) {
  std::vector<ImuSample> imu;
  std::vector<WheelSample> wheel;
  MakeCircle(0.01, 0.0, &imu, &wheel, 1);
  const int64_t end = 5'000'000'000LL;
  const PreintegratedMotion right = Preintegrate(imu, wheel, 0, end, 0.01);
  const double r = 2.0 / 0.2, th = 0.2 * 5.0;
  EXPECT_NEAR(right.delta.yaw(), th, 1e-6);
  EXPECT_NEAR(right.delta.x(), r * std::sin(th), 0.01);
  EXPECT_NEAR(right.delta.y(), r * (1 - std::cos(th)), 0.01);
  EXPECT_NEAR(right.distance_m, 10.0, 0.01);
  // Integrated with a wrong bias, then corrected to first order through the Jacobian.
  const PreintegratedMotion wrong = Preintegrate(imu, wheel, 0, end, 0.0);
  EXPECT_GT((wrong.delta.translation() - right.delta.translation()).norm(), 0.2);
  const SE2 fixed = wrong.DeltaWithBias(0.01);
  EXPECT_LT((fixed.translation() - right.delta.translation()).norm(), 0.02);
  EXPECT_NEAR(fixed.yaw(), right.delta.yaw(), 1e-6);
}

TEST(Preintegration, CovarianceMatchesMonteCarloSpread) {
  const int64_t end = 5'000'000'000LL;
  const double density = 0.005;
  std::vector<double> yaws;
  Eigen::Matrix3d cov;
  for (uint32_t seed = 0; seed < 200; ++seed) {
    std::vector<ImuSample> imu;
    std::vector<WheelSample> wheel;
    MakeCircle(0.0, density * std::sqrt(100.0), &imu, &wheel, seed + 10);
    PreintegrationNoise noise;
    noise.gyro_noise_density = density;
    noise.gyro_bias_random_walk = 0.0;
    const auto m = Preintegrate(imu, wheel, 0, end, 0.0, noise);
    yaws.push_back(m.delta.yaw());
    cov = m.covariance;
  }
  double mean = 0.0, var = 0.0;
  for (double y : yaws) mean += y / yaws.size();
  for (double y : yaws) var += (y - mean) * (y - mean) / (yaws.size() - 1);
  // 200 samples: the sample standard deviation is within ~15% of the truth at 95%.
  EXPECT_NEAR(std::sqrt(var), std::sqrt(cov(2, 2)), 0.15 * std::sqrt(cov(2, 2)));
  EXPECT_GT(cov(1, 1), 0.0);
}

}  // namespace
}  // namespace lessmap

namespace lessmap {
namespace {

// A graph factor spanning a long keyframe (a standstill, a slow turn) integrates its whole
// interval: the odometry holds the samples from RetainSamplesFrom() on, beyond its own 2 s.
TEST(Odometry, RetainedSamplesCoverAFactorLongerThanTheBuffer) {
  std::vector<ImuSample> imu;
  std::vector<WheelSample> wheel;
  MakeCircle(0.0, 0.0, &imu, &wheel, 7);  // 5 s at 2 m/s: a 0.6 rad turn for 3 s, then straight
  for (ImuSample& s : imu)
    if (s.timestamp_ns >= 3'000'000'000LL) s.gyro_radps.z() = 0.0;
  for (bool retain : {false, true}) {
    Odometry odo;
    if (retain) odo.RetainSamplesFrom(0);
    size_t i = 0, w = 0;
    for (int64_t t = 0; t <= 5'000'000'000LL; t += 100'000'000LL) {
      for (; i < imu.size() && imu[i].timestamp_ns <= t; ++i) odo.AddImu(imu[i]);
      for (; w < wheel.size() && wheel[w].timestamp_ns <= t; ++w) odo.AddWheel(wheel[w]);
      FrameFeatures f;
      f.timestamp_ns = t;
      odo.ProcessFrame(f);
    }
    const double yaw = odo.Preintegrated(0, 5'000'000'000LL).delta.yaw();
    if (retain)
      EXPECT_NEAR(yaw, 0.6, 1e-3);
    else
      EXPECT_LT(yaw, 0.5);  // the turn's first seconds are gone
  }
}

}  // namespace
}  // namespace lessmap
