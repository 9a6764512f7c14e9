#include "common/map/map_line.h"

#include <gtest/gtest.h>

#include "common/fusion/log_odds.h"

namespace lessmap {
namespace {

TEST(MapLineTest, TileKeyUsesFloor) {
  EXPECT_EQ(TileKeyForPoint("s", 0, {31.9, 0.0}, 32.0).ix, 0);
  EXPECT_EQ(TileKeyForPoint("s", 0, {32.0, 0.0}, 32.0).ix, 1);
  EXPECT_EQ(TileKeyForPoint("s", 0, {-0.1, -32.1}, 32.0).ix, -1);
  EXPECT_EQ(TileKeyForPoint("s", 0, {-0.1, -32.1}, 32.0).iy, -2);
}

TEST(MapLineTest, LongLineSplitAtBorders) {
  MapLine l;
  l.id = 9;
  l.p0 = {-10.0, 5.0};
  l.p1 = {70.0, 5.0};
  const auto pieces = SplitAtTileBorders(l, 32.0);
  ASSERT_EQ(pieces.size(), 4u);  // tiles -1, 0, 1, 2
  EXPECT_DOUBLE_EQ(pieces[0].p1.x(), 0.0);
  EXPECT_DOUBLE_EQ(pieces[1].p1.x(), 32.0);
  EXPECT_DOUBLE_EQ(pieces[2].p1.x(), 64.0);
  double total = 0;
  for (const auto& p : pieces) total += p.Length();
  EXPECT_NEAR(total, 80.0, 1e-9);
  const auto tiles = AssignToTiles({l}, "s", 0, 32.0);
  ASSERT_EQ(tiles.size(), 4u);
  EXPECT_EQ(tiles.begin()->first.ix, -1);
  EXPECT_EQ(tiles.rbegin()->first.ix, 2);
}

TEST(MapLineTest, DiagonalSplitAndShortLineUnchanged) {
  MapLine l;
  l.p0 = {30.0, 30.0};
  l.p1 = {34.0, 35.0};
  const auto pieces = SplitAtTileBorders(l, 32.0);
  ASSERT_EQ(pieces.size(), 3u);  // crosses x = 32 and y = 32
  for (const auto& p : pieces) {
    const TileKey k = TileKeyForPoint("s", 0, p.Midpoint(), 32.0);
    EXPECT_GE(p.p0.x(), k.ix * 32.0 - 1e-9);
    EXPECT_LE(p.p1.x(), (k.ix + 1) * 32.0 + 1e-9);
  }
  MapLine s;
  s.p0 = {1, 1};
  s.p1 = {3, 1};
  ASSERT_EQ(SplitAtTileBorders(s, 32.0).size(), 1u);
}

TEST(MapLineTest, FeatureConversion) {
  LineFeature f;
  f.p0 = {1, 2};
  f.p1 = {3, 2};
  f.normal = {0, -1};
  f.label = Label::kYellowPaint;
  const MapLine m = FromLineFeature(f, 5, LogOdds(0.8), 1);
  EXPECT_EQ(m.id, 5u);
  const LineFeature back = ToLineFeature(m);
  EXPECT_EQ(back.p0, f.p0);
  EXPECT_EQ(back.normal, f.normal);
  EXPECT_EQ(back.label, Label::kYellowPaint);
  EXPECT_NEAR(back.confidence, 0.8, 1e-6);
}

}  // namespace
}  // namespace lessmap
