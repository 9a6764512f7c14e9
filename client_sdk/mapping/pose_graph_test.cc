#include "client_sdk/mapping/pose_graph.h"

#include <random>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

// A square loop of 4 x 20 m driven twice with drifting odometry; one true loop closure at
// the end and, in the second test, one wrong loop factor injected.
struct Scenario {
  std::vector<SE2> truth;
  PoseGraph graph;
};

Scenario MakeSquare(uint32_t seed) {
  Scenario s;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  SE2 pose;
  for (int i = 0; i < 80; ++i) {
    s.truth.push_back(pose);
    const bool corner = (i % 10) == 9;
    pose = pose * SE2(2.0, 0.0, corner ? M_PI / 2 : 0.0);
  }
  Eigen::Matrix3d cov = Eigen::Vector3d(0.02 * 0.02, 0.02 * 0.02, 0.004 * 0.004).asDiagonal();
  SE2 est = s.truth[0];
  s.graph.AddNode(est);
  for (size_t i = 1; i < s.truth.size(); ++i) {
    const SE2 rel = s.truth[i - 1].inverse() * s.truth[i];
    // Systematic yaw bias plus noise: drift grows along the route.
    const SE2 meas(rel.x() + 0.02 * n(rng), rel.y() + 0.02 * n(rng), rel.yaw() + 0.0008 + 0.004 * n(rng));
    est = est * meas;
    s.graph.AddNode(est);
    s.graph.AddOdometry(static_cast<int>(i) - 1, static_cast<int>(i), meas, cov);
  }
  return s;
}

double Rmse(const Scenario& s) {
  double e = 0.0;
  for (size_t i = 0; i < s.truth.size(); ++i)
    e += (s.graph.node(static_cast<int>(i)).translation() - s.truth[i].translation()).squaredNorm();
  return std::sqrt(e / s.truth.size());
}

void AddTrueLoops(Scenario* s) {
  const Eigen::Matrix3d loop_cov = Eigen::Vector3d(0.01 * 0.01, 0.01 * 0.01, 0.002 * 0.002).asDiagonal();
  for (int i = 40; i < 80; i += 5)
    s->graph.AddLoop(i - 40, i, s->truth[i - 40].inverse() * s->truth[i], loop_cov);
}

TEST(PoseGraph, LoopClosuresRemoveDrift) {
  Scenario s = MakeSquare(1);
  const double before = Rmse(s);
  AddTrueLoops(&s);
  std::vector<LoopReport> loops;
  ASSERT_TRUE(s.graph.Optimize(&loops));
  const double after = Rmse(s);
  EXPECT_GT(before, 0.3);  // the scenario drifts enough to matter
  EXPECT_LT(after, 0.5 * before);
  for (const auto& l : loops) EXPECT_FALSE(l.rejected) << l.from << "->" << l.to << " " << l.chi2;
}

TEST(PoseGraph, WrongLoopFactorIsRejectedByRobustGraph) {
  Scenario good = MakeSquare(2);
  AddTrueLoops(&good);
  ASSERT_TRUE(good.graph.Optimize());
  const double good_rmse = Rmse(good);

  Scenario bad = MakeSquare(2);
  AddTrueLoops(&bad);
  // A perceptual-aliasing loop: node 65 claimed to be 5 m beside node 15.
  const Eigen::Matrix3d loop_cov = Eigen::Vector3d(0.01 * 0.01, 0.01 * 0.01, 0.002 * 0.002).asDiagonal();
  bad.graph.AddLoop(15, 65, SE2(0.0, 5.0, 0.0), loop_cov);
  std::vector<LoopReport> loops;
  ASSERT_TRUE(bad.graph.OptimizeRejectingOutliers(&loops));
  int rejected = 0;
  for (const auto& l : loops) {
    if (l.from == 15 && l.to == 65) {
      EXPECT_TRUE(l.rejected) << l.chi2;
    }
    rejected += l.rejected;
  }
  EXPECT_EQ(rejected, 1);
  EXPECT_LT(Rmse(bad), good_rmse + 0.05);
}

// A gyro whose bias estimate is 0.01 rad/s off: 20 yaw factors of 1 s each, all integrated
// with that estimate, and the true heading known only at node 10 (a loop, a map fix). The
// bias state learns the error there and carries the correction to nodes 11-20; independent
// factors (the same sigma, no state) leave the second half drifting.
TEST(PoseGraph, GyroBiasStateCarriesTheCorrectionBeyondTheFix) {
  constexpr double kError = 0.01, kSigma = 0.001;
  for (bool with_state : {false, true}) {
    PoseGraph g;
    g.AddNode(SE2());
    const int bias = with_state ? g.AddGyroBias(0.02) : -1;
    for (int i = 1; i <= 20; ++i) {
      g.AddNode(SE2(i, 0, kError * i));  // the drifted guess
      // Measured increment = true (0) + error * dt; the Jacobian d(delta)/d(bias) is -dt.
      g.AddOdometry(i - 1, i, SE2(1, 0, kError), Eigen::Vector3d(1e-4, 1e-4, 1.0).asDiagonal());
      g.AddYaw(i - 1, i, kError, kSigma, bias, -1.0);
    }
    g.SetConstant(0);
    g.AddPrior(10, SE2(10, 0, 0.0), Eigen::Vector3d(1e-4, 1e-4, 1e-6).asDiagonal());
    ASSERT_TRUE(g.Optimize());
    SCOPED_TRACE(with_state ? "bias state" : "independent factors");
    if (with_state) {
      EXPECT_NEAR(g.gyro_bias(bias), kError, 1e-3);
      EXPECT_NEAR(g.node(5).yaw(), 0.0, 0.002);
      EXPECT_NEAR(g.node(20).yaw(), 0.0, 0.002);
    } else {
      EXPECT_GT(g.node(20).yaw(), 0.08);  // ten factors of 0.01 beyond the fix
    }
  }
}

}  // namespace
}  // namespace lessmap
