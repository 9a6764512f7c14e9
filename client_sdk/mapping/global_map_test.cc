// Global-map assembly from keyframes at known poses: lines land at their world positions,
// repeated sightings merge into one line, weak lines are filtered.
#include "client_sdk/mapping/global_map.h"

#include <cmath>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

LineFeature Line(Eigen::Vector2d a, Eigen::Vector2d b, Eigen::Vector2d n, float confidence) {
  LineFeature l;
  l.p0 = a;
  l.p1 = b;
  l.normal = n;
  l.confidence = confidence;
  l.point_count = 40;
  return l;
}

// What a vehicle at `world_from_body` sees of two world lines (y = 2 from x = 0..4 facing +y,
// and x = 6 from y = -1..1 facing +x): the lines in the body frame.
FrameFeatures See(const SE2& world_from_body, int64_t t) {
  const SE2 b = world_from_body.inverse();
  FrameFeatures f;
  f.timestamp_ns = t;
  f.lines.push_back(Line(b * Eigen::Vector2d(0, 2), b * Eigen::Vector2d(4, 2), b.Rotate(Eigen::Vector2d(0, 1)), 0.9f));
  f.lines.push_back(Line(b * Eigen::Vector2d(6, -1), b * Eigen::Vector2d(6, 1), b.Rotate(Eigen::Vector2d(1, 0)), 0.9f));
  return f;
}

TEST(KnownPoseMapperTest, LinesLandAtTheirWorldPositionsAndMerge) {
  KnownPoseMapper mapper;
  // 5 m of driving with a turn: several keyframes (2 m apart by default).
  for (int i = 0; i <= 25; ++i) {
    const SE2 pose(0.2 * i, 0.05 * i, 0.01 * i);
    mapper.AddFrame(See(pose, i * 100'000'000LL), pose);
  }
  const std::vector<MapLine> lines = mapper.Finish();
  EXPECT_GE(mapper.num_keyframes(), 2u);
  ASSERT_EQ(lines.size(), 2u);  // one per world line across all keyframes
  for (const MapLine& l : lines) {
    EXPECT_FALSE(l.tentative);
    EXPECT_GT(l.observations, 20);
    const bool horizontal = std::abs(l.p1.y() - l.p0.y()) < 0.01;
    if (horizontal) {
      EXPECT_NEAR(l.p0.y(), 2.0, 1e-3);
      EXPECT_NEAR(l.normal.y(), 1.0, 1e-3);
    } else {
      EXPECT_NEAR(l.p0.x(), 6.0, 1e-3);
      EXPECT_NEAR(l.normal.x(), 1.0, 1e-3);
    }
  }
}

TEST(AssembleGlobalMapTest, FiltersByLogOddsAndObservations) {
  LineBatch strong{Line({0, 0}, {2, 0}, {0, 1}, 0.9f), 6.0, 5};
  LineBatch weak{Line({0, 3}, {2, 3}, {0, 1}, 0.6f), 0.5, 1};
  std::vector<LineBatch> batches = {strong, weak};
  const std::vector<MapLine> out = AssembleGlobalMap({{SE2(10, 0, M_PI / 2), &batches}});
  ASSERT_EQ(out.size(), 1u);
  // Keyframe at (10, 0) rotated 90 deg: (0,0)-(2,0) -> (10,0)-(10,2).
  EXPECT_NEAR(out[0].p0.x(), 10.0, 1e-6);
  EXPECT_NEAR(std::abs(out[0].p1.y() - out[0].p0.y()), 2.0, 1e-6);
  EXPECT_NEAR(out[0].normal.x(), -1.0, 1e-6);
}

// One edge seen by ten keyframes: the five best-observed put it 2 cm to one side (a camera's
// range error where they saw it), five nearly as good 2 cm to the other. The map line averages
// `best_members` of them: all ten by default, only the five best when told so.
TEST(AssembleGlobalMapTest, LineAveragesItsBestObservedKeyframes) {
  std::vector<std::vector<LineBatch>> keyframes;
  for (int k = 0; k < 10; ++k) {
    const double y = k < 5 ? 0.02 : -0.02;
    keyframes.push_back({LineBatch{Line({0, y}, {2, y}, {0, 1}, 0.9f), k < 5 ? 5.0 : 4.9, 5}});
  }
  std::vector<PlacedKeyframe> placed;
  for (const auto& b : keyframes) placed.push_back({SE2(), &b});
  GlobalMapOptions options;
  const std::vector<MapLine> all = AssembleGlobalMap(placed, options);
  ASSERT_EQ(all.size(), 1u);
  EXPECT_NEAR(0.5 * (all[0].p0.y() + all[0].p1.y()), 0.0, 0.002);
  options.best_members = 5;
  const std::vector<MapLine> best = AssembleGlobalMap(placed, options);
  ASSERT_EQ(best.size(), 1u);
  EXPECT_NEAR(0.5 * (best[0].p0.y() + best[0].p1.y()), 0.02, 0.001);
  // Fewer than one member is read as one: the best-observed batch alone.
  options.best_members = 0;
  const std::vector<MapLine> one = AssembleGlobalMap(placed, options);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_NEAR(0.5 * (one[0].p0.y() + one[0].p1.y()), 0.02, 0.001);
}

}  // namespace
}  // namespace lessmap
