#include "common/fusion/line_association.h"

#include <gtest/gtest.h>

#include "common/fusion/log_odds.h"

namespace lessmap {
namespace {

LineFeature Line(Eigen::Vector2d p0, Eigen::Vector2d p1, Eigen::Vector2d n) {
  LineFeature l;
  l.p0 = p0;
  l.p1 = p1;
  l.normal = n.normalized();
  l.confidence = 0.8f;
  return l;
}

TEST(LineAssociation, SameEdgeMatchesOppositeEdgeOfStripeDoesNot) {
  // A 15 cm stripe along x: bottom edge normal -y, top edge normal +y.
  const LineFeature bottom = Line({0, 0}, {4, 0}, {0, -1});
  const LineFeature top = Line({0, 0.15}, {4, 0.15}, {0, 1});
  const LineFeature bottom_again = Line({0.5, 0.02}, {3.5, 0.01}, {0, -1});
  EXPECT_TRUE(CanMerge(bottom, bottom_again));
  EXPECT_TRUE(CanMerge(bottom_again, bottom));
  EXPECT_FALSE(CanMerge(bottom, top));  // 15 cm apart and normals opposite
  // Even if the stripe were narrow enough to pass the distance gate, normals keep them apart.
  const LineFeature top_close = Line({0, 0.05}, {4, 0.05}, {0, 1});
  EXPECT_FALSE(CanMerge(bottom, top_close));
}

TEST(LineAssociation, GatesOnDistanceDirectionAndOverlap) {
  const LineFeature a = Line({0, 0}, {4, 0}, {0, 1});
  EXPECT_FALSE(CanMerge(a, Line({0, 0.3}, {4, 0.3}, {0, 1})));              // too far
  EXPECT_FALSE(CanMerge(a, Line({0, 0}, {4, 1.5}, {-0.35, 0.94})));         // rotated 20 deg
  EXPECT_FALSE(CanMerge(a, Line({5, 0}, {7, 0}, {0, 1})));                  // no overlap
  EXPECT_TRUE(CanMerge(a, Line({3, 0.01}, {6, 0.01}, {0, 1})));             // 1 m of 3 m overlap
}

TEST(LogOdds, AccumulatesAndClamps) {
  EXPECT_NEAR(LogOdds(0.5), 0.0, 1e-12);
  EXPECT_GT(LogOdds(0.8), 0.0);
  EXPECT_DOUBLE_EQ(LogOdds(1.0), LogOdds(kMaxObservationProbability));
  double l = 0.0;
  for (int i = 0; i < 3; ++i) l += LogOdds(0.7);
  EXPECT_GT(ProbabilityFromLogOdds(l), 0.9);
}

}  // namespace
}  // namespace lessmap
