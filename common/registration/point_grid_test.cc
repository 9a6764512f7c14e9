#include "common/registration/point_grid.h"

#include <random>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

int BruteForce(const std::vector<Eigen::Vector2d>& pts, const Eigen::Vector2d& q, double r) {
  int best = -1;
  double best_sq = r * r;
  for (size_t i = 0; i < pts.size(); ++i) {
    const double d = (pts[i] - q).squaredNorm();
    if (d < best_sq) {
      best_sq = d;
      best = static_cast<int>(i);
    }
  }
  return best;
}

TEST(PointGridTest, MatchesBruteForceIncludingOutsideQueries) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-5.0, 5.0), wide(-7.0, 7.0);
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < 2000; ++i) pts.emplace_back(u(rng), 0.3 * u(rng));  // clustered in y
  PointGrid grid;
  grid.Build(pts, 0.1);
  int found = 0;
  for (int i = 0; i < 5000; ++i) {
    const Eigen::Vector2d q(wide(rng), wide(rng));
    for (double r : {0.05, 0.3, 1.0}) {
      const int expected = BruteForce(pts, q, r);
      const int got = grid.Nearest(q, r);
      ASSERT_EQ(got < 0, expected < 0) << q.transpose() << " r " << r;
      if (got >= 0) {
        ++found;
        EXPECT_DOUBLE_EQ((pts[got] - q).squaredNorm(), (pts[expected] - q).squaredNorm());
      }
    }
  }
  EXPECT_GT(found, 1000);
  PointGrid empty;
  empty.Build({}, 0.1);
  EXPECT_EQ(empty.Nearest({0, 0}, 1.0), -1);
}

TEST(PointGridTest, NearestLabelMatchesTheLabelOfTheNearestPoint) {
  // Labelled clusters (contours) close enough together that many cells see two labels, and
  // far apart ones whose cells answer from the label table.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0), wide(-1.0, 13.0);
  std::vector<Eigen::Vector2d> pts;
  std::vector<int32_t> labels;
  for (int c = 0; c < 12; ++c) {
    const Eigen::Vector2d a(c * (c < 6 ? 0.35 : 1.5), 0.0), d(0.05 * u(rng), 1.0);
    for (int k = 0; k < 200; ++k) {
      pts.push_back(a + 4.0 * u(rng) * d + Eigen::Vector2d(0.01 * u(rng), 0.0));
      labels.push_back(c % 3 == 2 ? -2 - c : 100 + c);  // negative labels too
    }
  }
  PointGrid grid;
  grid.Build(pts, 0.1, &labels);
  int found = 0, mismatches = 0;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector2d q(wide(rng), wide(rng) * 0.4);
    for (double r : {0.1, 0.3, 0.5}) {
      const int nearest = grid.Nearest(q, r);
      const int32_t label = grid.NearestLabel(q, r);
      if (nearest < 0) {
        EXPECT_EQ(label, PointGrid::kNoPoint);
        continue;
      }
      ++found;
      // Equidistant points of two labels are the only allowed difference (none here).
      mismatches += label != labels[nearest];
    }
  }
  EXPECT_GT(found, 10000);
  EXPECT_EQ(mismatches, 0);
  PointGrid unlabelled;
  unlabelled.Build(pts, 0.1);
  EXPECT_EQ(unlabelled.NearestLabel(pts[0], 0.5), PointGrid::kNoPoint);
}

}  // namespace
}  // namespace lessmap
