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

}  // namespace
}  // namespace lessmap
