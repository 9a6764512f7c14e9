// The localizer through a stretch the map lacks: a straight drive over a row of slot lines
// whose map has a 40 m hole; the gyro has a bias the odometry never saw at a standstill.
// Before the hole the localizer learns the odometry's gyro bias from its fixes, so the
// heading carried through the hole stays close; the status says ODOMETRY_ONLY, then LOST,
// honestly; past the hole it localizes again (by registration, or by the relocalization
// search when the carried pose is too far off for it).
#include "client_sdk/localization/localizer.h"

#include <cmath>
#include <functional>
#include <random>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

// Paint edges of one lot row: slot stripes (0.1 m wide, 2.5 m long) at irregular spacing
// north of the lane and a lane line south of it, from x = 0 to 130.
// One paint edge from a to b with outward normal n.
LineFeature Edge(Eigen::Vector2d a, Eigen::Vector2d b, Eigen::Vector2d n) {
  LineFeature l;
  l.p0 = a;
  l.p1 = b;
  l.normal = n;
  l.confidence = 1.f;
  return l;
}

std::vector<LineFeature> WorldEdges() {
  std::vector<LineFeature> out;
  auto edge = [&](Eigen::Vector2d a, Eigen::Vector2d b, Eigen::Vector2d n) { out.push_back(Edge(a, b, n)); };
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> pitch(2.2, 3.2);
  for (double x = 1.0; x < 130.0; x += pitch(rng)) {
    edge({x - 0.05, 3.0}, {x - 0.05, 5.5}, {-1, 0});
    edge({x + 0.05, 3.0}, {x + 0.05, 5.5}, {1, 0});
    edge({x - 0.05, 3.0}, {x + 0.05, 3.0}, {0, -1});
  }
  for (double x = 0.0; x < 130.0; x += 6.0) {  // dashed lane line
    edge({x, -3.05}, {x + 3.0, -3.05}, {0, -1});
    edge({x, -2.95}, {x + 3.0, -2.95}, {0, 1});
  }
  return out;
}

class LinesMapSource : public MapSource {
 public:
  explicit LinesMapSource(std::vector<MapLine> lines) : lines_(std::move(lines)) {}
  absl::StatusOr<MapView> Query(const Eigen::Vector2d& c, double r) override {
    MapView v;
    for (const MapLine& l : lines_)
      if ((l.Midpoint() - c).cwiseAbs().maxCoeff() <= r) v.lines.push_back(l);
    v.signature = v.lines.size();
    return v;
  }
  std::string Describe() const override { return "lines"; }

 private:
  std::vector<MapLine> lines_;
};

// The map: every edge except those with their midpoint's x in (hole_from, hole_to).
std::vector<MapLine> MapWithHole(const std::vector<LineFeature>& world, double hole_from = 35.0,
                                 double hole_to = 75.0) {
  std::vector<MapLine> out;
  uint64_t id = 1;
  for (const LineFeature& e : world) {
    const double x = e.Midpoint().x();
    if (x > hole_from && x < hole_to) continue;
    MapLine m;
    m.id = id++;
    m.p0 = e.p0;
    m.p1 = e.p1;
    m.normal = e.normal;
    m.log_odds = 6.0;
    m.tentative = false;
    out.push_back(m);
  }
  return out;
}

// What the vehicle at `pose` sees: edges within 7 m, sampled every 5 cm, in the body frame.
FrameFeatures View(const std::vector<LineFeature>& world, const SE2& pose, int64_t t) {
  FrameFeatures f;
  f.timestamp_ns = t;
  const SE2 inv = pose.inverse();
  for (const LineFeature& e : world) {
    if ((e.Midpoint() - pose.translation()).norm() > 7.0) continue;
    LineFeature b = e;
    b.p0 = inv * e.p0;
    b.p1 = inv * e.p1;
    b.normal = inv.Rotate(e.normal);
    const int id = static_cast<int>(f.lines.size());
    const int n = std::max(2, static_cast<int>(b.Length() / 0.05));
    for (int k = 0; k <= n; ++k) {
      ContourPoint p;
      p.position = b.p0 + (b.p1 - b.p0) * (static_cast<double>(k) / n);
      p.normal = b.normal;
      p.line_id = id;
      p.confidence = 1.f;
      f.points.push_back(p);
    }
    b.point_count = n + 1;
    f.lines.push_back(b);
  }
  return f;
}

struct DriveResult {
  std::vector<LocalizationResult> frames;
  std::vector<SE2> truth;
  double gyro_bias = 0.0, gyro_bias_sigma = 0.0;  // learned, at the end
};

// 3 m/s from (2, 0) heading +x for `end_x` - 2 metres: along y = 0, or with `curvature` [1/m]
// at arc length s, turning. The wheels read `wheel_scale` times the true speed. Frames at 10 Hz, IMU 100 Hz (gyro z = the turn rate plus bias
// plus white noise of `gyro_noise_density` rad/s/sqrt(Hz), seeded), wheels 50 Hz. The truth
// turns at each IMU sample's rate until the next, as the preintegration integrates it.
DriveResult Drive(const LocalizerOptions& options, double gyro_bias, const std::vector<LineFeature>& world,
                  std::vector<MapLine> map_lines, const SE2& hint, double end_x, double gyro_noise_density = 0.0,
                  uint32_t seed = 1, const std::function<double(double)>& curvature = {},
                  double wheel_scale = 1.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gyro_noise(0.0, gyro_noise_density * std::sqrt(100.0));
  LinesMapSource map(std::move(map_lines));
  Localizer loc(&map, options);
  loc.SetInitialHint(hint);
  DriveResult out;
  const double v = 3.0;
  const int64_t frame_ns = 100'000'000, imu_ns = 10'000'000;
  int64_t imu_t = 0, wheel_t = 0;
  double s_m = 0.0, yaw = 0.0;
  double rate = 0.0;  // the last IMU sample's turn rate, held until the next
  Eigen::Vector2d xy(2.0, 0.0);
  for (int i = 0; 2.0 + i * 0.1 * v < end_x; ++i) {
    const int64_t t = static_cast<int64_t>(i) * frame_ns;
    for (; imu_t <= t; imu_t += imu_ns) {
      if (imu_t > 0) {  // the truth from the previous sample to this one
        const double dt = 1e-9 * imu_ns;
        xy += v * dt * Eigen::Vector2d(std::cos(yaw + 0.5 * rate * dt), std::sin(yaw + 0.5 * rate * dt));
        yaw += rate * dt;
        s_m += v * dt;
      }
      rate = curvature ? curvature(s_m) * v : 0.0;
      ImuSample s;
      s.timestamp_ns = imu_t;
      s.gyro_radps = Eigen::Vector3d(0, 0, rate + gyro_bias + (gyro_noise_density > 0 ? gyro_noise(rng) : 0.0));
      s.accel_mps2 = Eigen::Vector3d(0, 0, 9.80665);
      loc.AddImu(s);
    }
    for (; wheel_t <= t; wheel_t += 20'000'000) {
      WheelSample s;
      s.timestamp_ns = wheel_t;
      s.speed_mps = {v * wheel_scale, v * wheel_scale, v * wheel_scale, v * wheel_scale};
      loc.AddWheel(s);
    }
    const SE2 truth(xy.x(), xy.y(), yaw);
    auto r = loc.ProcessFrame(View(world, truth, t));
    EXPECT_TRUE(r.ok()) << r.status();
    if (!r.ok()) break;
    out.frames.push_back(*r);

    out.truth.push_back(truth);
  }
  out.gyro_bias = loc.odometry().gyro_bias();
  out.gyro_bias_sigma = std::sqrt(loc.odometry().gyro_bias_variance());
  return out;
}

DriveResult Drive(const LocalizerOptions& options, double gyro_bias) {
  static const std::vector<LineFeature> world = WorldEdges();
  return Drive(options, gyro_bias, world, MapWithHole(world), SE2(2.3, 0.2, 0.02) /* a little off */, 120.0);
}

double YawError(const LocalizationResult& r, const SE2& truth) {
  return std::abs(SE2(0, 0, r.world_from_body.yaw() - truth.yaw()).yaw());
}

TEST(Localizer, CarriesTheHeadingThroughAnUnmappedStretchAndLocalizesAgain) {
  // This drive's gyro reads its bias without noise, and the localizer is told so: the bias is
  // learned from the fixes before the hole as well as they allow.
  LocalizerOptions o;
  o.odometry.noise.gyro_noise_density = 1e-4;
  const DriveResult d = Drive(o, 0.004);
  const double yaw_rate = d.gyro_bias;
  int localized_before = 0, odometry_only = 0, lost = 0, localized_after = 0;
  double max_before = 0, max_after = 0, yaw_at_end_of_hole = 0;
  double first_fix_after_m = 1e9;
  for (size_t i = 0; i < d.frames.size(); ++i) {
    const LocalizationResult& r = d.frames[i];
    const double x = d.truth[i].x();
    const double e = (r.world_from_body.translation() - d.truth[i].translation()).norm();
    if (x > 8 && x < 30) {
      EXPECT_EQ(r.status, LocalizationStatus::kLocalized) << "x " << x;
      localized_before += r.status == LocalizationStatus::kLocalized;
      max_before = std::max(max_before, e);
    }
    if (x > 42 && x < 68) {  // the frames see no map (7 m view)
      EXPECT_NE(r.status, LocalizationStatus::kLocalized) << "x " << x;
      odometry_only += r.status == LocalizationStatus::kOdometryOnly;
      lost += r.status == LocalizationStatus::kLost;
    }
    if (x < 68) yaw_at_end_of_hole = YawError(r, d.truth[i]);
    if (x > 68 && r.status == LocalizationStatus::kLocalized) {
      first_fix_after_m = std::min(first_fix_after_m, x - 68.0);
      if (x > 85) {
        ++localized_after;
        max_after = std::max(max_after, e);
      }
    }
  }
  EXPECT_GT(localized_before, 60);
  EXPECT_LT(max_before, 0.05);
  EXPECT_GT(odometry_only, 0);
  EXPECT_GT(lost, 0) << "more than lost_after_m without a fix is LOST";
  // 0.004 rad/s unlearned over the hole's ~15 s would be ~3.4 deg.
  EXPECT_LT(yaw_at_end_of_hole, 0.5 * M_PI / 180) << "heading through the hole";
  EXPECT_LT(first_fix_after_m, 10.0);
  EXPECT_NEAR(yaw_rate, 0.004, 0.0005) << "the odometry's gyro bias learned";
  EXPECT_GT(localized_after, 80);
  EXPECT_LT(max_after, 0.05);
}

// Through a 40 m stretch without paint (26 m with nothing in view) the odometry, its wheels
// 4 % long, carries the pose 1 m ahead of the
// truth, beyond the registration's 0.8 m correction gate. Just there the map holds a partial
// look-alike: every other edge past the hole again, 1 m further on (old paint, a ghost). The
// registration from the carried pose settles on it and passes the gates (overlap ~0.5); the
// relocalization search over the carried pose's radius finds the true place, which overlaps
// better, and only that place is taken.
TEST(Localizer, FarFromTheLastFixALookAlikeNearTheCarriedPoseIsNotTaken) {
  // No paint in the hole either: the odometry runs on the wheels and the gyro alone there.
  std::vector<LineFeature> world;
  for (const LineFeature& e : WorldEdges())
    if (e.Midpoint().x() <= 35.0 || e.Midpoint().x() >= 75.0) world.push_back(e);
  std::vector<MapLine> map = MapWithHole(world);
  const size_t n = map.size();
  uint64_t id = n + 1;
  for (size_t i = 0; i < n; ++i) {
    const double x = map[i].Midpoint().x();
    if (x < 75.0 || x > 110.0 || i % 2 != 0) continue;
    MapLine ghost = map[i];
    ghost.id = id++;
    ghost.p0.x() += 1.0;
    ghost.p1.x() += 1.0;
    map.push_back(ghost);
  }
  LocalizerOptions o;
  o.odometry.noise.gyro_noise_density = 1e-4;
  const DriveResult d = Drive(o, 0.0, world, map, SE2(2.3, 0.2, 0.02), 120.0, 0.0, 1, {}, 1.04);
  int localized_after = 0;
  double max_after = 0.0, carried_at_end_of_hole = 0.0;
  for (size_t i = 0; i < d.frames.size(); ++i) {
    const LocalizationResult& r = d.frames[i];
    const double x = d.truth[i].x();
    const double e = (r.world_from_body.translation() - d.truth[i].translation()).norm();
    if (x < 68.0) carried_at_end_of_hole = e;
    if (x > 68.0 && r.status == LocalizationStatus::kLocalized) {
      ++localized_after;
      max_after = std::max(max_after, e);
    }
  }
  EXPECT_GT(carried_at_end_of_hole, 0.85) << "the drive must carry the pose beyond the gate";
  EXPECT_GT(localized_after, 80);
  EXPECT_LT(max_after, 0.1) << "a fix on the look-alike";
}

// A turn in the unmapped stretch: the row is mapped up to x = 35, then the drive leaves it at
// x = 40 in a 90 deg left turn (radius 15 m) and goes on north, unmapped. The gyro is a
// consumer part's (the data-sheet model, the localizer told so). The window's gyro yaw
// factors between its last fixes were once integrated again at every solve, from an
// odometry buffer that no longer held their samples (it keeps 2 s): seconds into the turn
// they read the turn's rate, and the window turned the carried heading by degrees.
TEST(Localizer, CarriesTheHeadingThroughATurnWhereTheMapEnds) {
  static const std::vector<LineFeature> world = WorldEdges();
  LocalizerOptions o;
  o.odometry.noise = PreintegrationNoise{};
  const double radius = 15.0, turn_from = 38.0, turn_to = turn_from + 0.5 * M_PI * radius;
  const DriveResult d = Drive(o, 0.0, world, MapWithHole(world, 35.0, 1e9), SE2(2.3, 0.2, 0.02), 2.0 + 80.0,
                              o.odometry.noise.gyro_noise_density, 3,
                              [&](double s) { return s >= turn_from && s < turn_to ? 1.0 / radius : 0.0; });
  double max_yaw_error = 0.0;
  int localized_before = 0, unmapped = 0;
  for (size_t i = 0; i < d.frames.size(); ++i) {
    const double s = 0.3 * static_cast<double>(i);
    if (s > 6 && s < 30) localized_before += d.frames[i].status == LocalizationStatus::kLocalized;
    if (s < 36) continue;
    unmapped += d.frames[i].status != LocalizationStatus::kLocalized;
    max_yaw_error = std::max(max_yaw_error, YawError(d.frames[i], d.truth[i]));
  }
  EXPECT_GT(localized_before, 70);
  EXPECT_GT(unmapped, 130) << "no map after the turn";
  EXPECT_NEAR(d.truth.back().yaw(), 0.5 * M_PI, 0.01) << "the drive this test needs";
  // The gyro's own error over the 15 s unmapped: white noise 0.11 deg (5e-4 rad/s/sqrt(Hz)).
  EXPECT_LT(max_yaw_error, 0.3 * M_PI / 180) << "heading carried through the turn";
}

// A noisy gyro (0.005 rad/s/sqrt(Hz), ten times a consumer part: 0.0029 rad/s over one 3 s
// baseline), the localizer told so, and a map without a hole: 40 s of fixes learn the bias, and the filter's own sigma
// covers its error. Measurements weighed by the fixes' yaw variance alone (0.001 rad/s) made
// it overconfident, and its 3-sigma gate then refused the measurements that would have
// corrected it: in the fleet a 0.004 rad/s bias was held at 0.0074.
TEST(Localizer, LearnsTheGyroBiasFromNoisyRatesWithAnHonestSigma) {
  static const std::vector<LineFeature> world = WorldEdges();
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    const double bias = 0.004;
    LocalizerOptions o;
    o.odometry.noise.gyro_noise_density = 0.005;
    const DriveResult d = Drive(o, bias, world, MapWithHole(world, 0.0, 0.0), SE2(2.3, 0.2, 0.02), 122.0,
                                o.odometry.noise.gyro_noise_density, seed);
    SCOPED_TRACE(testing::Message() << "seed " << seed << ": bias " << d.gyro_bias << " sigma " << d.gyro_bias_sigma);
    EXPECT_LT(std::abs(d.gyro_bias - bias), 3.0 * d.gyro_bias_sigma);
    EXPECT_LT(std::abs(d.gyro_bias - bias), 0.0015) << "13 baselines of 0.0029 rad/s each";
    EXPECT_LT(d.gyro_bias_sigma, 0.0015);
  }
}

TEST(Localizer, RelocalizesWhenTheCarriedPoseIsBeyondTheRegistrationGates) {
  // No yaw-rate learning: the carried pose leaves the hole about 1 m and 3 deg off, beyond
  // the 0.8 m the registration may correct; the search has to find the vehicle again.
  LocalizerOptions o;
  o.yaw_rate_from_fixes = false;
  const DriveResult d = Drive(o, 0.006);
  double worst_in_hole = 0, max_after = 0;
  int localized_after = 0, relocalized = 0;
  for (size_t i = 0; i < d.frames.size(); ++i) {
    const LocalizationResult& r = d.frames[i];
    const double x = d.truth[i].x();
    const double e = (r.world_from_body.translation() - d.truth[i].translation()).norm();
    if (x < 80) worst_in_hole = std::max(worst_in_hole, e);
    relocalized += r.relocalized;
    if (x > 95 && r.status == LocalizationStatus::kLocalized) {
      ++localized_after;
      max_after = std::max(max_after, e);
    }
  }
  EXPECT_GT(worst_in_hole, 0.8) << "the drift this test needs";
  EXPECT_GE(relocalized, 1);
  EXPECT_GT(localized_after, 60);
  EXPECT_LT(max_after, 0.05);
}

// An aisle between two solid lane lines whose first marking across it (a stripe pair) is at
// x = 30: until it is in view the position along the aisle is unobservable, and the start-up
// must neither report a guess as LOCALIZED nor lock to the hint's 0.9 m along-aisle error.
TEST(Localizer, StartUpInAnAisleWaitsForAMarkingAcrossIt) {
  std::vector<LineFeature> world;
  auto edge = [&](Eigen::Vector2d a, Eigen::Vector2d b, Eigen::Vector2d n) { world.push_back(Edge(a, b, n)); };
  for (double y : {-3.0, 3.0})
    for (double x = 0.0; x < 60.0; x += 2.0) {  // solid lane lines, in pieces as a view cuts them
      edge({x, y - 0.05}, {x + 2.0, y - 0.05}, {0, -1});
      edge({x, y + 0.05}, {x + 2.0, y + 0.05}, {0, 1});
    }
  for (double x : {30.0, 31.5}) {  // two stripes across the south half
    edge({x - 0.05, -2.9}, {x - 0.05, -0.5}, {-1, 0});
    edge({x + 0.05, -2.9}, {x + 0.05, -0.5}, {1, 0});
  }
  const DriveResult d = Drive(LocalizerOptions{}, 0.0, world, MapWithHole(world, 0.0, 0.0), SE2(2.9, 0.1, 0.01), 40.0);
  int localized = 0;
  double max_error = 0.0, first_localized_x = 1e9;
  for (size_t i = 0; i < d.frames.size(); ++i) {
    const LocalizationResult& r = d.frames[i];
    if (r.status != LocalizationStatus::kLocalized) continue;
    const double x = d.truth[i].x();
    first_localized_x = std::min(first_localized_x, x);
    ++localized;
    max_error = std::max(max_error, (r.world_from_body.translation() - d.truth[i].translation()).norm());
  }
  EXPECT_GT(first_localized_x, 30.0 - 7.0 - 0.5) << "LOCALIZED before a marking across the aisle was in view";
  EXPECT_LT(first_localized_x, 32.0) << "the stripes in view constrain the start-up";
  EXPECT_GT(localized, 35) << "LOCALIZED while the stripes are in view (x 24.5-38)";
  EXPECT_LT(max_error, 0.05);
}

// A repainted start: the map still holds the first 8 m of the row where it was before the
// repaint, 1.9 m further east, so the start view matches the map 1.9 m ahead and little
// where the vehicle is. The start-up takes the look-alike; once the view holds the row beyond
// the repaint the map is lost (x 11), and the start-up is withdrawn and found again near the
// hint. The relocalization search (1.5 m around the carried pose, +0.04 m per metre) would
// reach it only after some 47 m.
TEST(Localizer, WithdrawsAStartUpOnALookAlikeOnceItLosesTheMap) {
  static const std::vector<LineFeature> world = WorldEdges();
  std::vector<MapLine> map = MapWithHole(world, 0.0, 0.0);
  for (MapLine& m : map)
    if (m.Midpoint().x() < 8.0) {
      m.p0.x() += 1.9;
      m.p1.x() += 1.9;
    }
  const DriveResult d = Drive(LocalizerOptions{}, 0.0, world, map, SE2(2.3, 0.2, 0.02), 70.0);
  double worst_start = 0.0, max_after = 0.0;
  int localized_after = 0;
  for (size_t i = 0; i < d.frames.size(); ++i) {
    const LocalizationResult& r = d.frames[i];
    const double x = d.truth[i].x();
    const double e = (r.world_from_body.translation() - d.truth[i].translation()).norm();
    if (x < 8.0 && r.status == LocalizationStatus::kLocalized) worst_start = std::max(worst_start, e);
    if (x > 35.0) {
      localized_after += r.status == LocalizationStatus::kLocalized;
      if (r.status == LocalizationStatus::kLocalized) max_after = std::max(max_after, e);
    }
  }
  EXPECT_GT(worst_start, 1.6) << "the look-alike this test needs";
  EXPECT_GT(localized_after, 100);
  EXPECT_LT(max_after, 0.05);

  // The map update's contract: the look-alike start-up is never reported confirmed, the one
  // after the withdrawal has a new number and is confirmed once tracked for 20 m.
  const LocalizerOptions o;
  int first_id = 0, last_id = 0;
  bool lookalike_confirmed = false;
  double confirmed_at_x = -1.0;
  for (size_t i = 0; i < d.frames.size(); ++i) {
    const LocalizationResult& r = d.frames[i];
    if (r.status == LocalizationStatus::kInitializing) continue;
    if (first_id == 0) first_id = r.start_id;
    last_id = r.start_id;
    if (r.start_id == first_id) lookalike_confirmed = lookalike_confirmed || r.start_confirmed;
    if (r.start_id != first_id && r.start_confirmed && confirmed_at_x < 0.0) confirmed_at_x = d.truth[i].x();
  }
  EXPECT_EQ(first_id, 1);
  EXPECT_GT(last_id, first_id) << "the withdrawn start-up and the next one share a number";
  EXPECT_FALSE(lookalike_confirmed) << "the look-alike start-up was confirmed";
  EXPECT_GT(confirmed_at_x, 8.0 + o.start_confirm_m) << "confirmed before it was tracked for start_confirm_m";
  EXPECT_LT(confirmed_at_x, 50.0);
}

// A repaint moved 20 m of a row 0.3 m across the aisle (stripes, their ends and the lane
// line alike), and the map still holds the old paint. Where every line in view agrees on the
// old place a registration alone follows the stale map 0.3 m aside within metres; the
// odometry does not. The fixes that moved against it are not taken: the pose stays on the
// driven path (ODOMETRY_ONLY, honestly) until the relocalization takes over after
// `relocalize_after_m`, as after any gap, and past the stretch the vehicle localizes again.
TEST(Localizer, DoesNotFollowMarkingsTheMapHoldsWhereTheyWereBeforeARepaint) {
  static const std::vector<LineFeature> world = WorldEdges();
  std::vector<MapLine> map = MapWithHole(world, 0.0, 0.0);
  for (MapLine& m : map)
    if (m.Midpoint().x() > 40.0 && m.Midpoint().x() < 60.0) {
      m.p0.y() += 0.3;
      m.p1.y() += 0.3;
    }
  const LocalizerOptions defaults;
  // Worst error from where the moved paint comes into view to the first relocalization;
  // moved fixes refused; LOCALIZED within 5 cm past the stretch.
  auto run = [&](const LocalizerOptions& o, double* worst, int* moved, int* localized_after) {
    const DriveResult d = Drive(o, 0.0, world, map, SE2(2.3, 0.2, 0.02), 90.0);
    *worst = 0.0;
    *moved = 0;
    *localized_after = 0;
    bool relocalized = false;
    for (size_t i = 0; i < d.frames.size(); ++i) {
      const LocalizationResult& r = d.frames[i];
      const double x = d.truth[i].x();
      const double e = (r.world_from_body.translation() - d.truth[i].translation()).norm();
      relocalized = relocalized || (x > 40.0 - 7.0 && r.relocalized);
      if (x > 40.0 - 7.0 && x < 60.0 && !relocalized) *worst = std::max(*worst, e);
      *moved += r.map_moved;
      if (x > 75.0) *localized_after += r.status == LocalizationStatus::kLocalized && e < 0.05;
    }
  };
  double worst = 0.0, worst_without = 0.0;
  int moved = 0, moved_without = 0, after = 0, after_without = 0;
  run(defaults, &worst, &moved, &after);
  LocalizerOptions without = defaults;
  without.map_moved_baseline_m = 0.0;
  run(without, &worst_without, &moved_without, &after_without);
  EXPECT_GT(worst_without, 0.25) << "the stale stretch this test needs";
  EXPECT_EQ(moved_without, 0);
  EXPECT_LT(worst, 0.05) << "followed the stale map";
  EXPECT_GT(moved, 10);
  EXPECT_GT(after, 40) << "LOCALIZED within 5 cm past the stretch";
}

}  // namespace
}  // namespace lessmap
