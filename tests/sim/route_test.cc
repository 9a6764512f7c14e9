#include "tests/sim/route.h"

#include <cstdio>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/sim/world_gen.h"

namespace lessmap::sim {
namespace {

using Eigen::Vector2d;

World TestWorld(uint64_t seed, double car_density = 0.6) {
  WorldOptions o;
  o.seed = seed;
  o.car_density = car_density;
  o.rasterize = false;
  auto w = GenerateWorld(o);
  EXPECT_TRUE(w.ok()) << w.status();
  return *w;
}

bool InStop(const Trajectory& tr, int64_t t) {
  for (const auto& [a, b] : tr.stop_intervals())
    if (t >= a && t <= b) return true;
  return false;
}

TEST(PlanRouteTest, FollowsAislesWithinVehicleLimits) {
  const World w = TestWorld(3, 1.0);
  RouteOptions o;
  o.seed = 8;
  auto tr = PlanRoute(w, o);
  ASSERT_TRUE(tr.ok()) << tr.status();
  EXPECT_GE(tr->length_m(), o.length_m);
  EXPECT_LT(tr->length_m(), o.length_m + 1.0);
  const auto& st = tr->states();
  ASSERT_GT(st.size(), 1000u);
  const double kappa_max = std::tan(kMaxSteeringRad) / o.wheelbase_m;
  double max_pitch = 0, max_roll = 0, max_lat = 0;
  int slow = 0;
  for (size_t i = 0; i < st.size(); ++i) {
    const auto& s = st[i];
    EXPECT_LE(std::abs(s.steering_rad), kMaxSteeringRad + 1e-9);
    EXPECT_LE(s.speed_mps, o.max_speed_mps + 0.05);
    EXPECT_GE(s.speed_mps, 0.0);
    if (s.speed_mps > 0.3) {
      EXPECT_LE(std::abs(s.yaw_rate_radps / s.speed_mps), kappa_max + 1e-6);
    }
    if (s.speed_mps < o.min_speed_mps - 0.01) {
      ++slow;
      EXPECT_TRUE(InStop(*tr, s.timestamp_ns)) << "slow outside a stop at state " << i;
    }
    max_lat = std::max(max_lat, std::abs(s.speed_mps * s.yaw_rate_radps));
    const Eigen::Matrix3d R = s.world_from_body.linear();
    max_pitch = std::max(max_pitch, std::abs(std::asin(R(2, 0))));
    max_roll = std::max(max_roll, std::abs(std::atan2(R(2, 1), R(2, 2))));
    EXPECT_LT(std::abs(s.world_from_body.translation().z()), 0.03);
    if (i > 0) {
      // Smooth speed: bounded acceleration.
      EXPECT_LE(std::abs(s.speed_mps - st[i - 1].speed_mps), 2.0 / kInternalRateHz + 1e-9);
    }
  }
  EXPECT_GT(slow, 0);
  EXPECT_GE(tr->stop_intervals().size(), 2u);  // pull-away at the start plus a stop
  EXPECT_LT(max_lat, 1.5);
  // Wobble: present, and of the configured size (not zero, not absurd).
  EXPECT_GT(max_pitch * 180 / M_PI, 0.15);
  EXPECT_LT(max_pitch * 180 / M_PI, 1.5);
  EXPECT_GT(max_roll * 180 / M_PI, 0.05);
  EXPECT_LT(max_roll * 180 / M_PI, 1.2);
}

TEST(PlanRouteTest, HasLoopClosureOpportunityAndAvoidsOccluders) {
  for (uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    const World w = TestWorld(seed, 1.0);
    RouteOptions o;
    o.seed = seed * 11;
    auto tr = PlanRoute(w, o);
    ASSERT_TRUE(tr.ok()) << tr.status();
    // Positions every 0.5 m of driving, with the distance driven.
    std::vector<Vector2d> p;
    std::vector<double> s;
    double odo = 0;
    Vector2d last = tr->states().front().world_from_body.translation().head<2>();
    for (const auto& st : tr->states()) {
      const Vector2d q = st.world_from_body.translation().head<2>();
      odo += (q - last).norm();
      last = q;
      if (s.empty() || odo - s.back() >= 0.5) p.push_back(q), s.push_back(odo);
    }
    bool loop = false;
    for (size_t j = 0; j < p.size() && !loop; ++j)
      for (size_t i = 0; i < j && s[j] - s[i] >= 50.0; ++i)
        if ((p[j] - p[i]).norm() < 2.0) {
          loop = true;
          break;
        }
    EXPECT_TRUE(loop) << "seed " << seed;
    // The body outline never touches a car or pillar.
    int near = 0;
    for (const auto& st : tr->states()) {
      const SE2 pose = SE2::FromIsometry3(st.world_from_body);
      const auto body = BodyFootprint(pose, o.wheelbase_m);
      for (const auto& oc : w.occluders) {
        if ((oc.center - pose.translation()).norm() > 8.0) continue;
        ++near;
        ASSERT_FALSE(PolygonsIntersect(body, OccluderFootprint(oc)))
            << "seed " << seed << " at " << pose.translation().transpose();
      }
    }
    EXPECT_GT(near, 100) << "route should pass parked cars";
  }
}

TEST(PlanRouteTest, StatesAreKinematicallyConsistent) {
  const World w = TestWorld(2);
  RouteOptions o;
  o.seed = 4;
  o.length_m = 120;
  auto tr = PlanRoute(w, o);
  ASSERT_TRUE(tr.ok()) << tr.status();
  const auto& st = tr->states();
  double acc_err = 0, vel_err = 0, yaw_err = 0;
  int n = 0;
  for (size_t i = 1; i + 1 < st.size(); ++i) {
    const double h = (st[i + 1].timestamp_ns - st[i - 1].timestamp_ns) * 1e-9;
    const Eigen::Vector3d dv = (st[i + 1].velocity_world - st[i - 1].velocity_world) / h;
    const Eigen::Vector3d dp =
        (st[i + 1].world_from_body.translation() - st[i - 1].world_from_body.translation()) / h;
    // Angular velocity from the rotation increment, in the body frame.
    const Eigen::AngleAxisd aa(st[i - 1].world_from_body.linear().transpose() *
                               st[i + 1].world_from_body.linear());
    const Eigen::Vector3d w = aa.axis() * aa.angle() / h;
    acc_err += (dv - st[i].accel_world_mps2).head<2>().squaredNorm();
    vel_err += (dp - st[i].velocity_world).squaredNorm();
    yaw_err += (w - st[i].angular_velocity_body_radps).squaredNorm();
    ++n;
  }
  EXPECT_LT(std::sqrt(acc_err / n), 0.05);
  EXPECT_LT(std::sqrt(vel_err / n), 0.01);
  EXPECT_LT(std::sqrt(yaw_err / n), 0.01);
  // Interpolation between samples is continuous.
  const int64_t t = st[500].timestamp_ns + 2'500'000;
  const VehicleState mid = tr->StateAt(t);
  EXPECT_LT((mid.world_from_body.translation() -
             0.5 * (st[500].world_from_body.translation() + st[501].world_from_body.translation()))
                .norm(),
            0.01);
  EXPECT_EQ(tr->StateAt(tr->start_ns() - 1000).timestamp_ns, tr->start_ns());
  EXPECT_NEAR(tr->PlanarPoseAt(t).yaw(), SE2::FromIsometry3(mid.world_from_body).yaw(), 1e-12);
}

TEST(PlanRouteTest, DeterministicAndDifferentAcrossSeedsAndOffsets) {
  const World w = TestWorld(1);
  RouteOptions o;
  o.length_m = 150;
  auto a = PlanRoute(w, o), b = PlanRoute(w, o);
  o.seed = 2;
  auto c = PlanRoute(w, o);
  o.seed = 1;
  o.start_offset_m = 37;
  auto d = PlanRoute(w, o);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok() && d.ok());
  ASSERT_EQ(a->states().size(), b->states().size());
  const int64_t t = a->start_ns() + 30'000'000'000;
  EXPECT_EQ(a->PlanarPoseAt(t).translation(), b->PlanarPoseAt(t).translation());
  EXPECT_GT((a->PlanarPoseAt(t).translation() - c->PlanarPoseAt(t).translation()).norm(), 1.0);
  EXPECT_GT((a->PlanarPoseAt(a->start_ns()).translation() -
             d->PlanarPoseAt(d->start_ns()).translation()).norm(), 5.0);
}

TEST(PlanRouteTest, FollowsClosedWaypointLoop) {
  World w;
  w.bounds = Eigen::AlignedBox2d(Vector2d(-10, -10), Vector2d(50, 40));
  RouteOptions o;
  o.length_m = 250;
  o.waypoints = {{0, 0}, {40, 0}, {40, 30}, {0, 30}, {0, 0}};
  auto tr = PlanRoute(w, o);
  ASSERT_TRUE(tr.ok()) << tr.status();
  EXPECT_GE(tr->length_m(), 250.0);
  double max_dev = 0;
  for (const auto& s : tr->states()) {
    const Vector2d p = s.world_from_body.translation().head<2>();
    const double dx = std::min(std::abs(p.x()), std::abs(p.x() - 40));
    const double dy = std::min(std::abs(p.y()), std::abs(p.y() - 30));
    max_dev = std::max(max_dev, std::min(dx, dy));
  }
  EXPECT_LT(max_dev, 2.5);  // corners are rounded, straights tracked
  EXPECT_GT(max_dev, 0.3);  // and corners really are rounded
}

TEST(PlanRouteTest, OpenWaypointRouteEndsAtItsLastWaypoint) {
  World w;
  w.bounds = Eigen::AlignedBox2d(Vector2d(-10, -10), Vector2d(80, 40));
  RouteOptions o;
  o.waypoints = {{0, 0}, {60, 0}, {60, 20}};
  auto tr = PlanRoute(w, o);
  ASSERT_TRUE(tr.ok()) << tr.status();
  EXPECT_LT(tr->length_m(), 80.0);
  EXPECT_GT(tr->length_m(), 70.0);
  const VehicleState end = tr->StateAt(tr->end_ns());
  EXPECT_LT((end.world_from_body.translation().head<2>() - Vector2d(60, 20)).norm(), 2.5);
  EXPECT_NEAR(end.speed_mps, 0.0, 1e-9);
}

TEST(PlanRouteTest, RejectsBadRequests) {
  World empty;
  empty.bounds = Eigen::AlignedBox2d(Vector2d(0, 0), Vector2d(10, 10));
  RouteOptions o;
  EXPECT_EQ(PlanRoute(empty, o).status().code(), absl::StatusCode::kFailedPrecondition);
  const World w = TestWorld(1);
  o.length_m = 0;
  EXPECT_EQ(PlanRoute(w, o).status().code(), absl::StatusCode::kInvalidArgument);
  o = RouteOptions();
  o.min_speed_mps = 3;
  o.max_speed_mps = 2;
  EXPECT_EQ(PlanRoute(w, o).status().code(), absl::StatusCode::kInvalidArgument);
  o = RouteOptions();
  o.waypoints = {{1, 1}};
  EXPECT_EQ(PlanRoute(w, o).status().code(), absl::StatusCode::kInvalidArgument);
  // A waypoint route straight through a parked car is refused.
  World blocked = empty;
  Occluder car;
  car.center = Vector2d(5, 0);
  car.half_extent = Vector2d(2.3, 0.9);
  blocked.occluders.push_back(car);
  o = RouteOptions();
  o.waypoints = {{-10, 0}, {20, 0}};
  auto st = PlanRoute(blocked, o);
  EXPECT_EQ(st.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(st.status().message().find("occluder"), std::string::npos);
  // An aisle network without a loop.
  World corridor = empty;
  corridor.aisles = {{{0, 5}, {10, 5}}};
  o = RouteOptions();
  EXPECT_EQ(PlanRoute(corridor, o).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(ReadWaypointsCsvTest, ReadsAndReportsErrors) {
  const std::string dir = ::testing::TempDir();
  const std::string good = dir + "/wp_good.csv", bad = dir + "/wp_bad.csv";
  std::ofstream(good) << "x,y\n0,0\n# a comment\n\n10.5, 2\n20,-3.25\n";
  std::ofstream(bad) << "x,y\n0,0\n1,abc\n";
  auto wp = ReadWaypointsCsv(good);
  ASSERT_TRUE(wp.ok()) << wp.status();
  ASSERT_EQ(wp->size(), 3u);
  EXPECT_EQ((*wp)[1], Vector2d(10.5, 2));
  EXPECT_EQ((*wp)[2], Vector2d(20, -3.25));
  auto b = ReadWaypointsCsv(bad);
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(b.status().message().find(":3:"), std::string::npos) << b.status();
  EXPECT_EQ(ReadWaypointsCsv(dir + "/nope.csv").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace lessmap::sim
