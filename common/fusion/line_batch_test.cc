#include "common/fusion/line_batch.h"

#include <random>

#include <gtest/gtest.h>

#include "common/fusion/log_odds.h"

namespace lessmap {
namespace {

LineFeature Noisy(std::mt19937* rng, double y, Eigen::Vector2d normal, double x0, double x1, float conf) {
  std::normal_distribution<double> n(0.0, 0.01);
  LineFeature l;
  l.p0 = {x0, y + n(*rng)};
  l.p1 = {x1, y + n(*rng)};
  l.normal = normal;
  l.confidence = conf;
  l.point_count = 40;
  return l;
}

TEST(KeyframeBatcher, ObservationsOfOneEdgeFuseWithSummedLogOdds) {
  // Over many trials, the fused line is closer to the true edge (y = 1) than a single
  // observation, and its log-odds is the sum of the observations'.
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double fused_err = 0.0, single_err = 0.0;
  auto offset = [](const LineFeature& l) { return 0.5 * (std::abs(l.p0.y() - 1.0) + std::abs(l.p1.y() - 1.0)); };
  for (uint32_t trial = 0; trial < 50; ++trial) {
    std::mt19937 rng(trial);
    KeyframeBatcher batcher;
    double expected = 0.0;
    for (int i = 0; i < 20; ++i) {
      const float c = static_cast<float>(0.6 + 0.3 * u(rng));
      const LineFeature l = Noisy(&rng, 1.0, {0, 1}, 0.5 * u(rng), 3.0 + u(rng), c);
      single_err += offset(l) / 20.0;
      expected += LogOdds(c);
      batcher.Add(l);
    }
    const auto b = batcher.batches();
    ASSERT_EQ(b.size(), 1u);
    EXPECT_EQ(b[0].observations, 20);
    EXPECT_NEAR(b[0].log_odds, expected, 1e-9);
    EXPECT_LT(b[0].fused.p0.x(), 0.1);  // extent covers all members
    EXPECT_GT(b[0].fused.p1.x(), 3.8);
    EXPECT_GT(b[0].fused.normal.y(), 0.99);
    fused_err += offset(b[0].fused);
  }
  EXPECT_LT(fused_err, 0.7 * single_err);
}

TEST(KeyframeBatcher, StripeEdgesStayApartAndSamplesFollowLines) {
  std::mt19937 rng(8);
  KeyframeBatcher batcher;
  for (int i = 0; i < 10; ++i) {
    batcher.Add(Noisy(&rng, 0.0, {0, -1}, 0.0, 4.0, 0.8f));   // bottom edge
    batcher.Add(Noisy(&rng, 0.12, {0, 1}, 0.0, 4.0, 0.8f));   // top edge, 12 cm above
  }
  ASSERT_EQ(batcher.size(), 2u);
  const auto pts = batcher.SamplePoints(0.05);
  EXPECT_GE(pts.size(), 2u * 80u);
  for (const auto& p : pts) EXPECT_NEAR(std::abs(p.normal.y()), 1.0, 1e-3);
}

TEST(KeyframeBatcher, WeightedVotesAddTheirLogOdds) {
  KeyframeBatcher batcher;
  LineFeature l;
  l.p0 = {0, 0};
  l.p1 = {2, 0};
  l.normal = {0, 1};
  l.confidence = 0.7f;
  batcher.AddWeighted(l, 2.5, 6);
  l.p0.y() = l.p1.y() = 0.01;
  batcher.AddWeighted(l, 1.5, 4);
  const auto b = batcher.batches();
  ASSERT_EQ(b.size(), 1u);
  EXPECT_NEAR(b[0].log_odds, 4.0, 1e-12);
  EXPECT_EQ(b[0].observations, 10);
}

}  // namespace
}  // namespace lessmap
