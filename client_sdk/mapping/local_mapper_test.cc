// Local mapping's negative evidence: frames that saw a line's place and found no line there
// vote against it, weighted by the place's eq. (4) confidence; ground no frame saw gives none.
#include "client_sdk/mapping/local_mapper.h"

#include <gtest/gtest.h>

#include "common/fusion/log_odds.h"

namespace lessmap {
namespace {

LineFeature WorldLine(const SE2& body_from_world, Eigen::Vector2d a, Eigen::Vector2d b, Eigen::Vector2d n) {
  LineFeature l;
  l.p0 = body_from_world * a;
  l.p1 = body_from_world * b;
  l.normal = body_from_world.Rotate(n);
  l.confidence = 0.9f;
  l.point_count = 40;
  return l;
}

// Ground cells 0.5 m on a side around the vehicle (body frame), confidence 1 where the world y
// is below 2.75 m and 0.5 (the stitcher's threshold) above: the far side is seen unreliably.
std::vector<ObservedCell> Ground(const SE2& world_from_body) {
  std::vector<ObservedCell> cells;
  for (double x = -1.75; x < 6.0; x += 0.5)
    for (double y = -3.75; y < 4.0; y += 0.5) {
      const Eigen::Vector2d c(x, y);
      cells.push_back({c, (world_from_body * c).y() < 2.75 ? 1.f : 0.5f});
    }
  return cells;
}

struct Batches {
  double marking = 0.0, ghost = 0.0, far_ghost = 0.0, outside = 0.0;
  int found = 0;
};

// Eight frames 10 cm apart, one keyframe. The marking (y = 2) is seen in every frame; a ghost
// at y = -2, another at y = 3.5 (low confidence) and one at x = 9 (no observed cell) only in
// the first two.
Batches MapEightFrames(double miss_log_odds) {
  LocalMapperOptions o;
  o.miss_log_odds = miss_log_odds;
  LocalMapper mapper(o);
  for (int i = 0; i < 8; ++i) {
    const SE2 world_from_body(0.1 * i, 0.0, 0.0);
    const SE2 b = world_from_body.inverse();
    FrameFeatures f;
    f.timestamp_ns = i * 100'000'000LL;
    f.lines.push_back(WorldLine(b, {0, 2}, {3, 2}, {0, 1}));
    if (i < 2) {
      f.lines.push_back(WorldLine(b, {1, -2}, {2, -2}, {0, 1}));
      f.lines.push_back(WorldLine(b, {1, 3.5}, {2, 3.5}, {0, 1}));
      f.lines.push_back(WorldLine(b, {9, 1}, {9, 2}, {1, 0}));
    }
    EXPECT_FALSE(mapper.AddFrame(f, world_from_body, Ground(world_from_body)).has_value());
  }
  const std::optional<LocalKeyframe> kf = mapper.Flush();
  EXPECT_TRUE(kf.has_value());
  Batches out;
  if (!kf) return out;
  for (const LineBatch& batch : kf->batches) {
    const Eigen::Vector2d m = kf->frame_from_keyframe * batch.fused.Midpoint();
    double* slot = std::abs(m.y() - 2.0) < 0.1 ? &out.marking
                   : std::abs(m.y() + 2.0) < 0.1 ? &out.ghost
                   : std::abs(m.y() - 3.5) < 0.1 ? &out.far_ghost
                   : std::abs(m.x() - 9.0) < 0.1 ? &out.outside
                                                 : nullptr;
    EXPECT_NE(slot, nullptr) << "unexpected batch at " << m.transpose();
    if (slot) *slot = batch.log_odds;
    ++out.found;
  }
  return out;
}

TEST(LocalMapperTest, FramesThatSeeALinesPlaceWithoutItVoteAgainstIt) {
  const double hit = LogOdds(0.9f);  // the float confidence a line carries
  const Batches without = MapEightFrames(0.0);
  ASSERT_EQ(without.found, 4);
  EXPECT_NEAR(without.marking, 8 * hit, 1e-9);
  EXPECT_NEAR(without.ghost, 2 * hit, 1e-9);

  const Batches with = MapEightFrames(2.0);
  ASSERT_EQ(with.found, 4);
  EXPECT_NEAR(with.marking, 8 * hit, 1e-9);    // seen by every frame that saw its place
  EXPECT_NEAR(with.ghost, 2 * hit - 6 * 2.0, 1e-9);  // six frames saw the place and no line
  EXPECT_LT(with.ghost, 0.0);
  EXPECT_NEAR(with.far_ghost, 2 * hit, 1e-9);  // confidence 0.5: no evidence either way
  EXPECT_NEAR(with.outside, 2 * hit, 1e-9);    // no frame saw the ground there
}

TEST(ObservedCellsTest, CellsCarryTheMeanConfidenceOfTheirSeenGround) {
  BevGridOptions go;
  go.x_min_m = -1.0;
  go.x_max_m = 1.0;
  go.y_min_m = -1.0;
  go.y_max_m = 1.0;
  go.cell_m = 0.05;
  const BevGrid grid(go);
  cv::Mat label(grid.rows(), grid.cols(), CV_8U, cv::Scalar(static_cast<int>(Label::kGround)));
  cv::Mat confidence(grid.rows(), grid.cols(), CV_32F, cv::Scalar(0.8));
  // One 0.5 m cell (10 x 10 grid cells) half occluded: below the 0.7 seen fraction, dropped.
  label(cv::Rect(0, 0, 10, 5)).setTo(static_cast<int>(Label::kOther));
  // Another with two confidences: the mean of its cells.
  confidence(cv::Rect(10, 10, 10, 5)).setTo(0.6);
  const std::vector<ObservedCell> cells = ObservedCells(label, grid, 0.5, 0.7, confidence);
  ASSERT_EQ(cells.size(), 15u);  // 16 cells, one dropped
  int mixed = 0;
  for (const ObservedCell& c : cells) {
    const Eigen::Vector2d cell = grid.BodyToCell(c.centre);
    if (cell.x() > 10 && cell.x() < 20 && cell.y() > 10 && cell.y() < 20) {
      EXPECT_NEAR(c.confidence, 0.7, 1e-5);
      ++mixed;
    } else {
      EXPECT_NEAR(c.confidence, 0.8, 1e-5);
    }
  }
  EXPECT_EQ(mixed, 1);
  // Without a confidence image every cell counts as sure.
  for (const ObservedCell& c : ObservedCells(label, grid, 0.5, 0.7)) EXPECT_EQ(c.confidence, 1.f);
}

}  // namespace
}  // namespace lessmap
