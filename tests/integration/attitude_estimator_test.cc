// The attitude estimator (common/sensor) against the simulator's ground truth: on simulated
// drives with the default wobble, the estimated pitch/roll must follow the true body tilt
// (world_from_body of the trajectory) much closer than assuming a level body does. This also
// pins the sign and frame conventions: a flipped sign doubles the error instead.
#include "common/sensor/attitude_estimator.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "tests/sim/motion_sensors.h"
#include "tests/sim/route.h"
#include "tests/sim/world_gen.h"

namespace lessmap {
namespace {

struct Errors {
  double truth_rms_pitch = 0, truth_rms_roll = 0;  // = error of assuming a level body
  double rms_pitch = 0, rms_roll = 0;
  int n = 0;
};

Errors RunDrive(uint64_t seed, double length_m, double wobble_scale,
                const sim::ImuConfig& imu_config = {}) {
  sim::WorldOptions wo;
  wo.seed = seed;
  wo.rasterize = false;
  auto world = sim::GenerateWorld(wo);
  EXPECT_TRUE(world.ok()) << world.status();
  sim::RouteOptions ro;
  ro.seed = seed;
  ro.length_m = length_m;
  ro.wobble_pitch_deg *= wobble_scale;
  ro.wobble_roll_deg *= wobble_scale;
  auto tr = sim::PlanRoute(*world, ro);
  EXPECT_TRUE(tr.ok()) << tr.status();
  const auto imu = sim::SimulateImu(*tr, imu_config, seed + 100);
  const auto wheels = sim::SimulateWheels(*tr, sim::WheelConfig{}, seed + 200);
  AttitudeEstimator est;
  Errors e;
  size_t i = 0, j = 0;
  // Compare at 10 Hz (the camera rate), skipping the first 2 s (filter start-up).
  for (int64_t t = tr->start_ns() + 2'000'000'000; t <= tr->end_ns(); t += 100'000'000) {
    while (i < imu.size() || j < wheels.size()) {
      const bool take_imu = j >= wheels.size() ||
                            (i < imu.size() && imu[i].timestamp_ns <= wheels[j].timestamp_ns);
      const int64_t ts = take_imu ? imu[i].timestamp_ns : wheels[j].timestamp_ns;
      if (ts > t) break;
      if (take_imu) est.AddImu(imu[i++]);
      else est.AddWheel(wheels[j++]);
    }
    const Eigen::Matrix3d r = tr->StateAt(t).world_from_body.linear();
    const double pitch = -std::asin(std::clamp(r(2, 0), -1.0, 1.0));
    const double roll = std::atan2(r(2, 1), r(2, 2));
    est.AdvanceTo(t);
    const BodyAttitude a = est.AttitudeAt(t);
    e.truth_rms_pitch += pitch * pitch;
    e.truth_rms_roll += roll * roll;
    e.rms_pitch += (a.pitch_rad - pitch) * (a.pitch_rad - pitch);
    e.rms_roll += (a.roll_rad - roll) * (a.roll_rad - roll);
    ++e.n;
  }
  const double k = 180.0 / M_PI;
  e.truth_rms_pitch = k * std::sqrt(e.truth_rms_pitch / e.n);
  e.truth_rms_roll = k * std::sqrt(e.truth_rms_roll / e.n);
  e.rms_pitch = k * std::sqrt(e.rms_pitch / e.n);
  e.rms_roll = k * std::sqrt(e.rms_roll / e.n);
  std::printf("seed %llu, %.0f m, wobble x%.1f: true tilt RMS pitch %.3f roll %.3f deg; "
              "estimate error RMS pitch %.3f roll %.3f deg (%d samples)\n",
              static_cast<unsigned long long>(seed), length_m, wobble_scale, e.truth_rms_pitch,
              e.truth_rms_roll, e.rms_pitch, e.rms_roll, e.n);
  return e;
}

// With the simulator's consumer-grade IMU (gyro 0.005 rad/s/sqrt(Hz): an angle random walk of
// 0.3 deg/sqrt(s), as large as the wobble) the estimate removes part of the tilt, not all:
// about 0.07 deg RMS remains of 0.09-0.12 deg. A flipped sign or a swapped axis would make the
// error larger than the tilt itself.
TEST(AttitudeEstimatorTest, TracksSimulatedWobble) {
  for (uint64_t seed : {1, 2, 3}) {
    const Errors e = RunDrive(seed, 200.0, 1.0);
    EXPECT_LT(e.rms_pitch, 0.8 * e.truth_rms_pitch) << "seed " << seed;
    EXPECT_LT(e.rms_roll, 0.75 * e.truth_rms_roll) << "seed " << seed;
    EXPECT_LT(e.rms_pitch, 0.085) << "seed " << seed;
    EXPECT_LT(e.rms_roll, 0.075) << "seed " << seed;
  }
}

TEST(AttitudeEstimatorTest, LargeWobbleKeepsSignsAndFrames) {
  // Five times the default wobble: the error stays a fraction of the tilt, which a wrong sign
  // or axis cannot do.
  const Errors e = RunDrive(4, 150.0, 5.0);
  EXPECT_LT(e.rms_pitch, 0.8 * e.truth_rms_pitch);
  EXPECT_LT(e.rms_roll, 0.65 * e.truth_rms_roll);
}

TEST(AttitudeEstimatorTest, NoWobbleStaysNearLevel) {
  const Errors e = RunDrive(5, 150.0, 0.0);
  EXPECT_LT(e.rms_pitch, 0.08);
  EXPECT_LT(e.rms_roll, 0.09);
}

TEST(AttitudeEstimatorTest, NoiselessSensorsTrackClosely) {
  sim::ImuConfig c;
  c.gyro_noise_density = c.gyro_bias_random_walk = c.gyro_bias_init_sigma = 0.0;
  c.accel_noise_density = c.accel_bias_random_walk = c.accel_bias_init_sigma = 0.0;
  const Errors e = RunDrive(1, 200.0, 1.0, c);
  EXPECT_LT(e.rms_pitch, 0.5 * e.truth_rms_pitch);
  EXPECT_LT(e.rms_roll, 0.3 * e.truth_rms_roll);
}

TEST(AttitudeEstimatorTest, LevelBeforeWarmUpAndWithoutSamples) {
  AttitudeEstimator est;
  EXPECT_TRUE(est.AttitudeAt(0).IsLevel());
  EXPECT_FALSE(est.ready());
  ImuSample s;
  s.accel_mps2 = Eigen::Vector3d(0, 0, 9.81);
  est.AddImu(s);
  EXPECT_TRUE(est.AttitudeAt(0).IsLevel());
}

}  // namespace
}  // namespace lessmap
