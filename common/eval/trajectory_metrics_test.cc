#include "common/eval/trajectory_metrics.h"

#include <random>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

std::vector<StampedPose> Circle(int n, double radius) {
  std::vector<StampedPose> out;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    StampedPose p;
    p.timestamp_ns = 1'000'000'000LL + i * 100'000'000LL;
    p.world_from_body = SE2(radius * std::cos(a), radius * std::sin(a), a + M_PI / 2).ToIsometry3();
    out.push_back(p);
  }
  return out;
}

TEST(TrajectoryMetrics, AlignmentRemovesRigidOffsetButNotNoise) {
  const auto gt = Circle(200, 20.0);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.05);
  const SE2 offset(5.0, -3.0, 0.4);
  std::vector<StampedPose> est = gt;
  for (auto& p : est) {
    SE2 q = p.Planar();
    q = offset * SE2(q.x() + noise(rng), q.y() + noise(rng), q.yaw());
    p.world_from_body = q.ToIsometry3();
  }
  auto aligned = EvaluateTrajectory(est, gt);
  ASSERT_TRUE(aligned.ok()) << aligned.status();
  EXPECT_EQ(aligned->matched, 200u);
  EXPECT_NEAR(aligned->ate_rmse_m, 0.05 * std::sqrt(2.0), 0.015);
  EXPECT_NEAR(aligned->length_m, 2 * M_PI * 20.0, 1.0);
  TrajectoryEvalOptions raw;
  raw.align = false;
  auto unaligned = EvaluateTrajectory(est, gt, raw);
  ASSERT_TRUE(unaligned.ok());
  EXPECT_GT(unaligned->ate_rmse_m, 3.0);
}

TEST(TrajectoryMetrics, NoTimeOverlapIsAnError) {
  auto gt = Circle(10, 5.0);
  auto est = gt;
  for (auto& p : est) p.timestamp_ns += 10'000'000'000LL;
  EXPECT_FALSE(EvaluateTrajectory(est, gt).ok());
}

}  // namespace
}  // namespace lessmap

namespace lessmap {
namespace {

// A map 0.5 % too small, turned and shifted: the similarity fit finds the scale, the rotation
// and the shift, and leaves only the noise; the rigid fit cannot remove the scale.
TEST(TrajectoryMetrics, SimilarityFitRecoversScale) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.002);
  const SE2 truth_from_map(4.0, -2.0, 0.3);
  std::vector<Eigen::Vector2d> map, truth;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d t(0.35 * i - 30.0, 12.0 * std::sin(0.05 * i));  // a 70 m drive
    map.push_back(t / 1.005);
    truth.push_back(truth_from_map * t + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  const Similarity2D s = AlignPoints2DSimilarity(map, truth);
  EXPECT_NEAR(s.scale, 1.005, 1e-4);
  EXPECT_NEAR(s.rigid.yaw(), 0.3, 1e-4);
  double sim_sq = 0.0, rigid_sq = 0.0;
  const SE2 rigid = AlignPoints2D(map, truth);
  for (size_t i = 0; i < map.size(); ++i) {
    sim_sq += (s(map[i]) - truth[i]).squaredNorm();
    rigid_sq += (rigid * map[i] - truth[i]).squaredNorm();
  }
  EXPECT_LT(std::sqrt(sim_sq / map.size()), 0.004);   // the noise only
  EXPECT_GT(std::sqrt(rigid_sq / map.size()), 0.03);  // 0.5 % of a 70 m drive remains
}

}  // namespace
}  // namespace lessmap
