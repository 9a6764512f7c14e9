// The grid-map baseline on the bench's synthetic lot: the map marks the markings, and the
// localizer finds a vehicle from a hint metres off and tracks it with odometry + ICP.
#include <cmath>

#include <gtest/gtest.h>

#include "tests/bench/grid_map_localizer.h"
#include "tests/bench/synthetic_frames.h"

namespace lessmap::bench {
namespace {

constexpr double kDeg = M_PI / 180.0;

// A drive along the aisle (y = 0) from x = -16 to 16.
std::vector<SE2> Drive() {
  std::vector<SE2> poses;
  for (double x = -16.0; x <= 16.0; x += 0.4) poses.push_back(SE2(x, 0.1 * std::sin(0.2 * x), 0.02 * std::cos(0.2 * x)));
  return poses;
}

ProbabilityGridMap MapOf(SyntheticFrames* gen) {
  ProbabilityGridMap grid;
  for (const SE2& p : Drive()) grid.AddFrame(gen->See(p), p);
  grid.Finish();
  return grid;
}

TEST(ProbabilityGridMapTest, MarksPaintEdgesAndNotTheGroundBetween) {
  SyntheticFrames gen(3);
  const ProbabilityGridMap grid = MapOf(&gen);
  ASSERT_GT(grid.marking_cells().size(), 500u);
  // Every marking cell is near a marking polygon edge of the lot.
  int near = 0;
  for (const Eigen::Vector2d& c : grid.marking_cells()) {
    double best = 1e9;
    for (const MarkingPolygon& m : gen.lot().markings)
      for (size_t i = 0; i < m.vertices.size(); ++i) {
        const Eigen::Vector2d a = m.vertices[i], b = m.vertices[(i + 1) % m.vertices.size()];
        const double s = std::clamp((c - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
        best = std::min(best, (a + s * (b - a) - c).norm());
      }
    near += best < 0.08;
  }
  EXPECT_GT(near, 0.95 * grid.marking_cells().size());
  const Eigen::Vector2d c = grid.marking_cells()[grid.marking_cells().size() / 2];
  EXPECT_GT(grid.Likelihood(c), 0.9);
  EXPECT_GT(grid.Probability(c), grid.options().marking_probability);
  EXPECT_LT(grid.Likelihood(c + Eigen::Vector2d(50.0, 50.0)), 1e-6);  // off the map
}

TEST(GridMapLocalizerTest, FindsThePoseFromAHintMetresOffAndTracks) {
  SyntheticFrames gen(3);
  const ProbabilityGridMap grid = MapOf(&gen);
  GridMapLocalizer loc(&grid);
  const std::vector<SE2> drive = Drive();
  loc.SetInitialHint(drive[5] * SE2(0.6, -0.8, 3.0 * kDeg));  // stripes repeat every ~2.5 m
  // Odometry that drifts 2 % in distance and a little in yaw.
  SE2 odom;
  int valid = 0;
  double worst = 0.0;
  for (size_t i = 5; i + 5 < drive.size(); ++i) {
    if (i > 5) {
      const SE2 rel = drive[i - 1].inverse() * drive[i];
      odom = odom * SE2(1.02 * rel.x(), rel.y(), rel.yaw() + 0.002);
    }
    const GridLocalizationResult r = loc.ProcessFrame(gen.See(drive[i]), odom);
    ASSERT_TRUE(r.initialized) << "frame " << i;
    valid += r.valid;
    worst = std::max(worst, (r.world_from_body.translation() - drive[i].translation()).norm());
  }
  EXPECT_GT(valid, 0.7 * (drive.size() - 10));
  EXPECT_LT(worst, 0.10);
}

TEST(GridMapLocalizerTest, DoesNotInitializeOnAnEmptyMap) {
  SyntheticFrames gen(3);
  ProbabilityGridMap empty;
  empty.Finish();
  GridMapLocalizer loc(&empty);
  loc.SetInitialHint(SE2());
  const GridLocalizationResult r = loc.ProcessFrame(gen.See(SE2()), SE2());
  EXPECT_FALSE(r.initialized);
  EXPECT_FALSE(r.valid);
}

}  // namespace
}  // namespace lessmap::bench
