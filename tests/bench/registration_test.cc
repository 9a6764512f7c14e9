// Registration on the bench's realistic synthetic frame pairs (noise, occlusion, fitted
// lines): ours against the truth and against the point-to-point baseline.
#include <cmath>

#include <gtest/gtest.h>

#include "common/registration/point_to_line.h"
#include "tests/bench/point_icp.h"
#include "tests/bench/synthetic_frames.h"

namespace lessmap::bench {
namespace {

constexpr double kDeg = M_PI / 180.0;

TEST(SyntheticFramesTest, LooksLikeAFrontEndFrame) {
  SyntheticFrames gen(5);
  const FramePair p = gen.NextPair();
  EXPECT_GT(p.source.points.size(), 1500u);
  EXPECT_LT(p.source.points.size(), 6000u);
  EXPECT_GT(p.source.lines.size(), 10u);
  for (const ContourPoint& c : p.source.points) {
    EXPECT_NEAR(c.normal.norm(), 1.0, 1e-9);
    EXPECT_LE(c.position.norm(), 8.0 + 0.1);
    EXPECT_GT(c.confidence, 0.f);
    if (c.line_id >= 0) {
      ASSERT_LT(c.line_id, static_cast<int>(p.source.lines.size()));
      EXPECT_EQ(p.source.lines[c.line_id].contour_id, c.contour_id);
    }
  }
}

TEST(RegistrationOnSyntheticPairsTest, RecoversFromThirtyCentimetresAndThreeDegrees) {
  SyntheticFrames gen(11);
  int ok = 0;
  const int n = 20;
  for (int i = 0; i < n; ++i) {
    const FramePair p = gen.NextPair();
    const double sign = i % 2 ? 1.0 : -1.0;
    const SE2 initial = p.target_from_source * SE2(0.24 * sign, 0.18, 3.0 * kDeg * sign);
    const RegistrationResult r =
        Register(p.source.points, RegistrationTarget::FromFrame(p.target), initial);
    const double te = (r.target_from_source.translation() - p.target_from_source.translation()).norm();
    const double ye = std::abs(NormalizeAngle(r.target_from_source.yaw() - p.target_from_source.yaw()));
    ok += r.converged && te < 0.01 && ye < 0.1 * kDeg;
  }
  EXPECT_GE(ok, n - 1);  // occasionally a view with only one marking direction is ambiguous
}

TEST(RegistrationOnSyntheticPairsTest, GridAndKdTreeAssociateIdentically) {
  SyntheticFrames gen(3);
  const FramePair p = gen.NextPair();
  RegistrationTargetOptions kd;
  kd.nearest_index = RegistrationTargetOptions::NearestIndex::kKdTree;
  const RegistrationTarget a = RegistrationTarget::FromFrame(p.target);
  const RegistrationTarget b = RegistrationTarget::FromFrame(p.target, kd);
  int associated = 0;
  for (const ContourPoint& c : p.source.points) {
    const Eigen::Vector2d q = p.initial_target_from_source * c.position;
    const Eigen::Vector2d n = p.initial_target_from_source.Rotate(c.normal);
    const int la = a.Associate(q, n, 0.5, 0.8), lb = b.Associate(q, n, 0.5, 0.8);
    EXPECT_EQ(la, lb);
    associated += la >= 0;
  }
  EXPECT_GT(associated, static_cast<int>(p.source.points.size()) / 2);
}

TEST(RegistrationOnSyntheticPairsTest, OursBeatsPointToPointIcpOnError) {
  SyntheticFrames gen(21);
  double ours_sum = 0.0, icp_sum = 0.0;
  for (int i = 0; i < 10; ++i) {
    const FramePair p = gen.NextPair();
    const RegistrationResult r = Register(p.source.points, RegistrationTarget::FromFrame(p.target),
                                          p.initial_target_from_source);
    const PointIcpResult q = PointToPointIcp(p.source.points, PointIcpTarget(p.target.points),
                                             p.initial_target_from_source);
    ours_sum += (r.target_from_source.translation() - p.target_from_source.translation()).norm();
    icp_sum += (q.target_from_source.translation() - p.target_from_source.translation()).norm();
    // The baseline does register (it is a real ICP, not a stub): better than its start.
    const double start =
        (p.initial_target_from_source.translation() - p.target_from_source.translation()).norm();
    const double icp_err = (q.target_from_source.translation() - p.target_from_source.translation()).norm();
    EXPECT_LT(icp_err, std::max(0.02, 0.5 * start));
  }
  EXPECT_LT(ours_sum, icp_sum);
}

}  // namespace
}  // namespace lessmap::bench
