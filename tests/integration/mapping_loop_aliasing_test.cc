// Loop closure under perceptual aliasing (oracle test): a lot of identical slot rows, dashed
// lane lines and arrows repeating every few metres, driven twice round both lanes with a
// drifting odometry (wheel scale error, gyro bias), so the loop search window around the
// drifted guess holds several places that look alike. Every loop the map builder accepts must
// be a true one: its registered relative pose agrees with the ground truth.
#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>

#include "client_sdk/mapping/map_builder.h"
#include "tests/bench/synthetic_frames.h"

namespace lessmap {
namespace {

constexpr double kSpeedMps = 3.0;
constexpr double kLaneY = 1.6;  // lanes at y = -1.6 (eastbound) and +1.6 (westbound)

// The route: east along the south lane, a U-turn, west along the north lane, a U-turn; twice.
class LapRoute {
 public:
  explicit LapRoute(double half_length_m) : x_(half_length_m) {}
  double lap_m() const { return 4.0 * x_ + 2.0 * M_PI * kLaneY; }
  // Pose and yaw rate at arc length `s`.
  SE2 Pose(double s, double* yaw_rate) const {
    s = std::fmod(s, lap_m());
    const double arc = M_PI * kLaneY;
    *yaw_rate = 0.0;
    if (s < 2.0 * x_) return SE2(-x_ + s, -kLaneY, 0.0);
    s -= 2.0 * x_;
    if (s < arc) return Turn(x_, s / kLaneY, yaw_rate);
    s -= arc;
    if (s < 2.0 * x_) return SE2(x_ - s, kLaneY, M_PI);
    s -= 2.0 * x_;
    return Turn(-x_, M_PI + s / kLaneY, yaw_rate);
  }

 private:
  static SE2 Turn(double cx, double phi, double* yaw_rate) {
    *yaw_rate = kSpeedMps / kLaneY;
    return SE2(cx + kLaneY * std::sin(phi), -kLaneY * std::cos(phi), phi);
  }
  double x_;
};

TEST(LoopClosureAliasing, EveryAcceptedLoopIsTrue) {
  bench::LotOptions lot;
  lot.slots_per_row = 30;
  lot.occupied_fraction = 0.0;  // no parked cars: nothing tells one slot from the next
  bench::SyntheticFrames frames(5, lot);
  const double half = frames.lot().aisle_half_length_m - 6.0;
  const LapRoute route(half);
  const double length_m = 2.0 * route.lap_m();

  // Drifting dead reckoning: wheels read 3% long, the gyro has a bias.
  constexpr double kWheelScale = 1.03, kGyroBias = 0.0015;
  constexpr int64_t kStartNs = 1'000'000'000'000LL;
  constexpr double kStandstillS = 2.0;  // the odometry learns part of the bias here
  MapBuilder builder;
  const double duration_s = kStandstillS + length_m / kSpeedMps;
  std::vector<std::pair<int64_t, SE2>> truth;
  int step = 0;
  for (double t = 0.0; t <= duration_s; t += 0.01, ++step) {
    const int64_t ns = kStartNs + static_cast<int64_t>(std::llround(t * 1e9));
    const double moving_s = std::max(0.0, t - kStandstillS);
    const double v = t < kStandstillS ? 0.0 : kSpeedMps;
    double yaw_rate = 0.0;
    const SE2 pose = route.Pose(moving_s * kSpeedMps, &yaw_rate);
    if (t < kStandstillS) yaw_rate = 0.0;
    ImuSample imu;
    imu.timestamp_ns = ns;
    imu.gyro_radps = Eigen::Vector3d(0.0, 0.0, yaw_rate + kGyroBias);
    imu.accel_mps2 = Eigen::Vector3d(0.0, yaw_rate * v, 9.81);
    builder.AddImu(imu);
    if (step % 2 == 0) {
      WheelSample w;
      w.timestamp_ns = ns;
      // Rear wheels on the inner and outer side of a turn; fronts alike (unused here).
      const double d = 0.5 * 1.6 * yaw_rate;
      w.speed_mps = {kWheelScale * (v - d), kWheelScale * (v + d), kWheelScale * (v - d),
                     kWheelScale * (v + d)};
      builder.AddWheel(w);
    }
    if (step % 10 == 0) {
      FrameFeatures f = frames.See(pose);
      f.timestamp_ns = ns;
      builder.AddFrame(f);
      truth.push_back({ns, pose});
    }
  }
  builder.Finish();

  auto truth_at = [&](int64_t ns) {
    for (const auto& [t, p] : truth)
      if (t == ns) return p;
    ADD_FAILURE() << "no frame at " << ns;
    return SE2();
  };
  int accepted = 0;
  for (const LoopClosureRecord& rec : builder.loop_closures()) {
    if (!rec.accepted) continue;
    ++accepted;
    const SE2 true_rel = truth_at(rec.from_timestamp_ns).inverse() * truth_at(rec.to_timestamp_ns);
    const SE2 err = true_rel.inverse() * rec.from_from_to;
    // A false loop is at least a slot width (2.4 m) off; a true one within centimetres.
    EXPECT_LT(err.translation().norm(), 0.3)
        << "false loop accepted: keyframes " << rec.from_keyframe << " -> " << rec.to_keyframe
        << " overlap " << rec.overlap << " error " << err.translation().transpose();
    EXPECT_LT(std::abs(err.yaw()), 0.03) << "keyframes " << rec.from_keyframe << " -> " << rec.to_keyframe;
  }
  // The drive revisits every place: the builder must still close loops.
  EXPECT_GE(accepted, 3) << builder.stats().loop_candidates << " candidates";
  // How far the odometry alone drifted over the drive (reported, for the record).
  const auto odo = builder.Trajectory(/*optimized=*/false);
  ASSERT_EQ(odo.size(), truth.size());
  const SE2 true_end = truth.front().second.inverse() * truth.back().second;
  const SE2 odo_end = odo.front().Planar().inverse() * odo.back().Planar();
  std::printf("route %.0f m, %zu keyframes, %d loop candidates, %d accepted, odometry end error %.2f m\n",
              length_m, builder.Keyframes().size(), builder.stats().loop_candidates, accepted,
              (true_end.translation() - odo_end.translation()).norm());
}

}  // namespace
}  // namespace lessmap
