#include "tests/sim/motion_sensors.h"

#include <numeric>

#include <gtest/gtest.h>

#include "tests/sim/world_gen.h"

namespace lessmap::sim {
namespace {

using Eigen::Vector3d;

// A level vehicle standing still for `seconds`.
Trajectory Standing(double seconds) {
  VehicleState a;
  a.timestamp_ns = 1'000'000'000;
  VehicleState b = a;
  b.timestamp_ns = a.timestamp_ns + static_cast<int64_t>(seconds * 1e9);
  auto tr = Trajectory::FromStates({a, b});
  EXPECT_TRUE(tr.ok());
  return *tr;
}

Trajectory Drive(uint64_t world_seed, uint64_t route_seed, double length) {
  WorldOptions wo;
  wo.seed = world_seed;
  wo.rasterize = false;
  auto w = GenerateWorld(wo);
  EXPECT_TRUE(w.ok());
  RouteOptions ro;
  ro.seed = route_seed;
  ro.length_m = length;
  auto tr = PlanRoute(*w, ro);
  EXPECT_TRUE(tr.ok()) << tr.status();
  return *tr;
}

// White-noise sigma from first differences: var(x[k+1] - x[k]) = 2 sigma^2 (+ a random-walk
// term that is 1e-8 of it at these settings).
double DiffSigma(const std::vector<double>& x) {
  double s2 = 0;
  for (size_t k = 1; k < x.size(); ++k) s2 += (x[k] - x[k - 1]) * (x[k] - x[k - 1]);
  return std::sqrt(s2 / (x.size() - 1) / 2);
}

// Allan variance at window n samples (non-overlapping): 0.5 E[(A_{j+1} - A_j)^2].
double AllanVariance(const std::vector<double>& x, size_t n) {
  std::vector<double> means;
  for (size_t k = 0; k + n <= x.size(); k += n)
    means.push_back(std::accumulate(x.begin() + k, x.begin() + k + n, 0.0) / n);
  double s = 0;
  for (size_t j = 1; j < means.size(); ++j) s += (means[j] - means[j - 1]) * (means[j] - means[j - 1]);
  return 0.5 * s / (means.size() - 1);
}

TEST(SimulateImuTest, NoiseStatisticsMatchConfiguration) {
  // Four hours standing still, 1.44 M samples per axis.
  const ImuConfig c;
  const Trajectory tr = Standing(4 * 3600.0);
  std::vector<Vector3d> bias;
  const auto imu = SimulateImu(tr, c, 42, &bias);
  ASSERT_EQ(imu.size(), 1'440'001u);
  ASSERT_EQ(bias.size(), imu.size());
  const double tau = 600.0;
  const size_t n = static_cast<size_t>(tau * c.rate_hz);
  double gyro_white = 0, accel_white = 0, gyro_avar = 0, accel_avar = 0;
  for (int ax = 0; ax < 3; ++ax) {
    std::vector<double> g, a;
    for (const auto& s : imu) {
      g.push_back(s.gyro_radps[ax]);
      a.push_back(s.accel_mps2[ax] - (ax == 2 ? kGravityMps2 : 0.0));
    }
    gyro_white += DiffSigma(g) / 3;
    accel_white += DiffSigma(a) / 3;
    gyro_avar += AllanVariance(g, n) / 3;
    accel_avar += AllanVariance(a, n) / 3;
  }
  // White noise: discrete sigma = density * sqrt(rate). Relative standard error of this
  // estimate over 4.3 M differences is ~0.1 %; 3 % leaves room without hiding a mistake.
  const double gyro_sd = c.gyro_noise_density * std::sqrt(c.rate_hz);
  const double accel_sd = c.accel_noise_density * std::sqrt(c.rate_hz);
  EXPECT_NEAR(gyro_white, gyro_sd, 0.03 * gyro_sd);
  EXPECT_NEAR(accel_white, accel_sd, 0.03 * accel_sd);
  // Bias random walk from the Allan variance at tau = 600 s: AVAR = sigma_d^2 / n + q^2 tau / 3.
  // 23 window pairs x 3 axes give ~20 % standard error on AVAR, ~10 % on q: allow 35 %.
  auto q_hat = [&](double avar, double white) {
    return std::sqrt(std::max(0.0, 3.0 * (avar - white * white / n) / tau));
  };
  EXPECT_NEAR(q_hat(gyro_avar, gyro_white), c.gyro_bias_random_walk, 0.35 * c.gyro_bias_random_walk);
  EXPECT_NEAR(q_hat(accel_avar, accel_white), c.accel_bias_random_walk,
              0.35 * c.accel_bias_random_walk);
  // The reported bias is the one in the data: per-step increments have sigma rw * sqrt(dt).
  double inc2 = 0;
  for (size_t k = 1; k < bias.size(); ++k) inc2 += (bias[k] - bias[k - 1]).squaredNorm();
  const double bias_step_sd = c.gyro_bias_random_walk * std::sqrt(1.0 / c.rate_hz);
  EXPECT_NEAR(std::sqrt(inc2 / (3.0 * (bias.size() - 1))), bias_step_sd, 0.01 * bias_step_sd);
  Vector3d mean_resid = Vector3d::Zero();
  for (size_t k = 0; k < imu.size(); ++k) mean_resid += (imu[k].gyro_radps - bias[k]) / imu.size();
  EXPECT_LT(mean_resid.norm(), 5 * gyro_sd / std::sqrt(imu.size()));
}

TEST(SimulateImuTest, InitialBiasSpreadMatchesConfiguration) {
  const ImuConfig c;
  const Trajectory tr = Standing(1.0);
  double s2 = 0;
  int n = 0;
  for (uint64_t seed = 0; seed < 200; ++seed) {
    std::vector<Vector3d> bias;
    SimulateImu(tr, c, seed, &bias);
    s2 += bias.front().squaredNorm();
    n += 3;
  }
  // 600 draws: the sample sigma has a 3 % standard error; allow 12 %.
  EXPECT_NEAR(std::sqrt(s2 / n), c.gyro_bias_init_sigma, 0.12 * c.gyro_bias_init_sigma);
}

TEST(SimulateImuTest, NoiseFreeImuMeasuresTheTrajectory) {
  const Trajectory tr = Drive(2, 5, 150);
  ImuConfig c;
  c.gyro_noise_density = c.gyro_bias_random_walk = c.gyro_bias_init_sigma = 0;
  c.accel_noise_density = c.accel_bias_random_walk = c.accel_bias_init_sigma = 0;
  const auto imu = SimulateImu(tr, c, 1);
  ASSERT_GT(imu.size(), 1000u);
  // Integrating the gyro reproduces the rotation; the accelerometer sees gravity tilted by
  // pitch and roll plus the motion.
  Eigen::Quaterniond q(tr.StateAt(imu.front().timestamp_ns).world_from_body.linear());
  double max_acc_err = 0;
  for (size_t k = 1; k < imu.size(); ++k) {
    const double dt = (imu[k].timestamp_ns - imu[k - 1].timestamp_ns) * 1e-9;
    const Vector3d w = 0.5 * (imu[k].gyro_radps + imu[k - 1].gyro_radps) * dt;
    if (w.norm() > 0) q = q * Eigen::Quaterniond(Eigen::AngleAxisd(w.norm(), w.normalized()));
    const VehicleState s = tr.StateAt(imu[k].timestamp_ns);
    const Vector3d expect = s.world_from_body.linear().transpose() *
                            (s.accel_world_mps2 + Vector3d(0, 0, kGravityMps2));
    max_acc_err = std::max(max_acc_err, (expect - imu[k].accel_mps2).norm());
  }
  const Eigen::Quaterniond q_true(tr.StateAt(imu.back().timestamp_ns).world_from_body.linear());
  EXPECT_LT(q.angularDistance(q_true), 0.01);
  EXPECT_LT(max_acc_err, 1e-9);
  // Pitch and roll make gravity leak into x and y at the 0.1-1 degree level.
  double max_ax_rest = 0;
  for (const auto& s : imu)
    if (std::abs(tr.StateAt(s.timestamp_ns).speed_mps) < 1e-6)
      max_ax_rest = std::max(max_ax_rest, std::abs(s.accel_mps2.x()));
  EXPECT_GT(max_ax_rest, 1e-4);
}

TEST(SimulateWheelsTest, WheelSpeedsFollowBodyMotion) {
  const Trajectory tr = Drive(3, 2, 200);
  WheelConfig c;
  c.scale_error_sigma = 0;
  c.noise_sigma_mps = 0;
  c.slip_probability_per_s = 0;
  const auto wheels = SimulateWheels(tr, c, 1);
  ASSERT_GT(wheels.size(), 1000u);
  int turning = 0;
  for (const auto& w : wheels) {
    const VehicleState s = tr.StateAt(w.timestamp_ns);
    if (std::abs(s.speed_mps) < 1e-3) {  // encoders do not tick at a crawl this slow
      for (double v : w.speed_mps) EXPECT_EQ(v, 0.0);
      continue;
    }
    EXPECT_NEAR(w.RearAxleSpeed(), s.speed_mps, 1e-9);
    // Turning left (yaw rate > 0) the right wheel runs outside, faster.
    EXPECT_NEAR(w.speed_mps[3] - w.speed_mps[2], s.yaw_rate_radps * c.track_m, 1e-9);
    if (std::abs(s.yaw_rate_radps) > 0.2) {
      ++turning;
      // The front axle runs on a larger radius than the rear.
      EXPECT_GT(w.speed_mps[0] + w.speed_mps[1], w.speed_mps[2] + w.speed_mps[3]);
    }
  }
  EXPECT_GT(turning, 50);
}

TEST(SimulateWheelsTest, ScaleNoiseAndSlipAsConfigured) {
  const Trajectory tr = Drive(3, 2, 600);
  WheelConfig c;
  c.slip_probability_per_s = 0.2;  // more bursts so a few land in this short drive
  const auto wheels = SimulateWheels(tr, c, 7);
  WheelConfig clean = c;
  clean.scale_error_sigma = clean.noise_sigma_mps = clean.slip_probability_per_s = 0;
  const auto truth = SimulateWheels(tr, clean, 7);
  ASSERT_EQ(wheels.size(), truth.size());
  // Residuals: scale error (constant), noise (white) and slip (bursts, > 4 sigma).
  double r2 = 0;
  int n = 0, slips = 0;
  for (size_t k = 1; k < wheels.size(); ++k)
    for (int i = 0; i < 4; ++i) {
      if (truth[k].speed_mps[i] == 0.0) {
        EXPECT_EQ(wheels[k].speed_mps[i], 0.0);
        continue;
      }
      const double e = wheels[k].speed_mps[i] - truth[k].speed_mps[i];
      const double e_prev = wheels[k - 1].speed_mps[i] - truth[k - 1].speed_mps[i];
      if (std::abs(e) > 0.03 * std::abs(truth[k].speed_mps[i]) + 4 * c.noise_sigma_mps) ++slips;
      r2 += (e - e_prev) * (e - e_prev);
      ++n;
    }
  // Differences cancel the constant scale error: sigma of noise = rms(diff) / sqrt(2); slip
  // bursts and speed changes inflate it a little.
  EXPECT_NEAR(std::sqrt(r2 / n / 2), c.noise_sigma_mps, 0.15 * c.noise_sigma_mps);
  EXPECT_GT(slips, 5);
}

// Planar dead reckoning: gyro z for heading, mean rear wheel speed for distance.
TEST(DeadReckoningTest, DriftIsPlausible) {
  std::vector<double> drift;
  for (uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    const Trajectory tr = Drive(seed, seed + 100, 300);
    const auto imu = SimulateImu(tr, ImuConfig(), seed);
    const auto wheels = SimulateWheels(tr, WheelConfig(), seed);
    SE2 pose = tr.PlanarPoseAt(tr.start_ns());
    size_t wi = 0;
    for (size_t k = 1; k < imu.size(); ++k) {
      const double dt = (imu[k].timestamp_ns - imu[k - 1].timestamp_ns) * 1e-9;
      while (wi + 1 < wheels.size() && wheels[wi + 1].timestamp_ns <= imu[k].timestamp_ns) ++wi;
      const double v = wheels[wi].RearAxleSpeed();
      const double w = imu[k].gyro_radps.z();
      pose = pose * SE2(v * dt, 0, w * dt);
    }
    const SE2 truth = tr.PlanarPoseAt(imu.back().timestamp_ns);
    drift.push_back((pose.translation() - truth.translation()).norm());
    std::printf("seed %lu: dead-reckoning error %.2f m over %.0f m (%.2f %%)\n",
                static_cast<unsigned long>(seed), drift.back(), tr.length_m(),
                100 * drift.back() / tr.length_m());
  }
  std::sort(drift.begin(), drift.end());
  for (double d : drift) EXPECT_GT(d, 0.1);  // never perfect
  EXPECT_LT(drift[2], 0.10 * 300);            // the median run drifts under 10 %
  EXPECT_LT(drift.back(), 0.25 * 300);        // and none absurdly
}

}  // namespace
}  // namespace lessmap::sim
