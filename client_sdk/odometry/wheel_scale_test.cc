#include "client_sdk/odometry/wheel_scale.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

constexpr double kTrack = 1.6, kBase = 2.7;

struct Drive {
  std::vector<WheelSample> wheel;
  std::vector<double> yaw_rate;  // gyro at each wheel sample, with its bias
};

// 50 Hz wheel samples of a drive at `v` m/s: straight stretches and 90 deg turns of radius
// `radius` (left and right alternating), each wheel reading its contact point's speed times its
// scale, plus noise; slip bursts (as the simulator's: 0.02 per second, 0.2-0.8 s) over-read one
// wheel by up to 10 %. The gyro reads the yaw rate plus `bias` plus noise.
Drive MakeDrive(const std::array<double, 4>& scale, int turns, double radius, double bias,
                uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Drive d;
  const double v = 2.0, dt = 0.02, h = 0.5 * kTrack;
  int slip_wheel = -1;
  double slip_left = 0.0, slip_total = 1.0;
  auto add = [&](double yaw_rate, double seconds) {
    for (double t = 0; t < seconds; t += dt) {
      WheelSample w;
      w.timestamp_ns = static_cast<int64_t>(d.wheel.size()) * 20'000'000LL + 1'000'000'000LL;
      const double contact[4] = {std::hypot(v - yaw_rate * h, yaw_rate * kBase),
                                 std::hypot(v + yaw_rate * h, yaw_rate * kBase), v - yaw_rate * h,
                                 v + yaw_rate * h};
      if (slip_left <= 0.0 && u(rng) < 0.02 * dt) {
        slip_wheel = static_cast<int>(u(rng) * 4) % 4;
        slip_total = slip_left = 0.2 + 0.6 * u(rng);
      }
      for (int i = 0; i < 4; ++i) {
        const double slip =
            i == slip_wheel && slip_left > 0.0 ? 0.1 * std::sin(M_PI * (1.0 - slip_left / slip_total)) : 0.0;
        w.speed_mps[i] = contact[i] * scale[i] * (1.0 + slip) + 0.02 * n(rng);
      }
      slip_left -= dt;
      d.wheel.push_back(w);
      d.yaw_rate.push_back(yaw_rate + bias + 0.005 * n(rng));
    }
  };
  for (int k = 0; k < turns || k == 0; ++k) {
    add(0.0, 8.0);
    if (k < turns) add((k % 2 ? -1.0 : 1.0) * v / radius, 0.5 * M_PI * radius / v);
  }
  return d;
}

double Estimate(const Drive& d, WheelScaleEstimator* e) {
  for (size_t i = 0; i < d.wheel.size(); ++i) e->Add(d.wheel[i], d.yaw_rate[i]);
  return e->rear_scale();
}

TEST(WheelScale, TurnsGiveTheRearAxlesScaleThroughSlipAndAResidualGyroBias) {
  // Rear mean 0.9935: 0.65 % short, beyond the prior's 1 sigma (0.35 %).
  const std::array<double, 4> scale = {1.004, 0.998, 0.991, 0.996};
  WheelScaleEstimator e;
  const double s = Estimate(MakeDrive(scale, 12, 6.0, 0.001, 7), &e);
  EXPECT_NEAR(s, 0.9935, 0.001);
  EXPECT_LT(std::sqrt(e.rear_scale_variance()), 0.0015);
  EXPECT_GT(e.blocks_gated(), 0);  // the slip bursts
  EXPECT_GT(e.blocks_used(), 10 * e.blocks_gated());
}

TEST(WheelScale, StraightDrivingLeavesTheScaleAtItsPrior) {
  // Without turns the common scale is not observable: the estimate must not move, and it may
  // only be as certain as the prior on the mean of four tyres (straight driving ties the front
  // axle's scale to the rear's).
  WheelScaleEstimator e;
  const double s = Estimate(MakeDrive({0.99, 0.99, 0.99, 0.99}, 0, 6.0, 0.0, 3), &e);
  EXPECT_NEAR(s, 1.0, 2e-4);
  EXPECT_GT(e.rear_scale_variance(), 0.9 * 0.25 * 0.005 * 0.005);
}

TEST(WheelScale, DisabledEstimatorStaysAtOne) {
  WheelScaleOptions o;
  o.enabled = false;
  WheelScaleEstimator e(o);
  EXPECT_EQ(Estimate(MakeDrive({0.99, 0.99, 0.99, 0.99}, 6, 6.0, 0.0, 5), &e), 1.0);
  // A geometry it cannot use (a track of 0, from a bad configuration) disables it too.
  WheelScaleOptions bad;
  bad.track_m = 0.0;
  WheelScaleEstimator b(bad);
  EXPECT_EQ(Estimate(MakeDrive({0.99, 0.99, 0.99, 0.99}, 6, 6.0, 0.0, 5), &b), 1.0);
  EXPECT_EQ(b.blocks_used(), 0);
}

}  // namespace
}  // namespace lessmap
