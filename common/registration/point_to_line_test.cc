#include "common/registration/point_to_line.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/registration/test_scene.h"

namespace lessmap {
namespace {

using testing::CorridorLayout;
using testing::ParkingLayout;
using testing::SceneOptions;
using testing::SeeFrame;

constexpr double kDeg = M_PI / 180.0;

struct Pair {
  FrameFeatures target, source;
  SE2 target_from_source;
};

Pair MakePair(const std::vector<testing::Stripe>& layout, const SE2& world_from_target,
              const SE2& world_from_source, double noise_m = 0.01) {
  SceneOptions o;
  o.noise_m = noise_m;
  o.seed = 3;
  Pair p;
  p.target = SeeFrame(layout, world_from_target, o);
  o.seed = 4;
  p.source = SeeFrame(layout, world_from_source, o);
  p.target_from_source = world_from_target.inverse() * world_from_source;
  return p;
}

double TranslationError(const SE2& a, const SE2& b) { return (a.translation() - b.translation()).norm(); }
double YawError(const SE2& a, const SE2& b) { return std::abs(NormalizeAngle(a.yaw() - b.yaw())); }

TEST(RegisterTest, RecoversKnownTransformFromFrameTarget) {
  const Pair p = MakePair(ParkingLayout(), SE2(0.3, 0.2, 0.1), SE2(0.55, 0.0, 0.1 + 2.0 * kDeg));
  ASSERT_GT(p.source.points.size(), 1500u);
  const RegistrationTarget target = RegistrationTarget::FromFrame(p.target);
  // Initial error 0.3 m / 3 deg.
  const SE2 initial = p.target_from_source * SE2(0.24, -0.18, 3.0 * kDeg);
  ASSERT_NEAR(TranslationError(initial, p.target_from_source), 0.3, 0.01);
  const RegistrationResult r = Register(p.source.points, target, initial);
  EXPECT_TRUE(r.converged);
  EXPECT_FALSE(r.degenerate);
  EXPECT_LT(TranslationError(r.target_from_source, p.target_from_source), 0.01);
  EXPECT_LT(YawError(r.target_from_source, p.target_from_source), 0.1 * kDeg);
  EXPECT_GT(r.inlier_ratio, 0.8);
  EXPECT_LT(r.rms_m, 0.02);
  EXPECT_LE(r.iterations, 20);
}

TEST(RegisterTest, RecoversKnownTransformFromLinesTarget) {
  const Pair p = MakePair(ParkingLayout(), SE2(0.0, 0.0, 0.0), SE2(0.3, 0.1, -2.0 * kDeg));
  const RegistrationTarget target = RegistrationTarget::FromLines(p.target.lines);
  const SE2 initial = p.target_from_source * SE2(-0.18, 0.24, -3.0 * kDeg);
  const RegistrationResult r = Register(p.source.points, target, initial);
  EXPECT_TRUE(r.converged);
  EXPECT_LT(TranslationError(r.target_from_source, p.target_from_source), 0.01);
  EXPECT_LT(YawError(r.target_from_source, p.target_from_source), 0.1 * kDeg);
}

TEST(RegisterTest, EmptyInputsFailCleanly) {
  const Pair p = MakePair(ParkingLayout(), SE2(), SE2(0.1, 0, 0));
  EXPECT_FALSE(Register({}, RegistrationTarget::FromFrame(p.target), SE2()).converged);
  EXPECT_FALSE(Register(p.source.points, RegistrationTarget(), SE2()).converged);
}

// Source points sit 9 cm off their edge toward the stripe's other edge (a 15 cm stripe):
// by distance alone the other edge is nearer; normals must keep them apart.
TEST(RegisterTest, NormalsKeepStripeEdgesApart) {
  const Pair p = MakePair(ParkingLayout(), SE2(), SE2(), 0.0);
  const RegistrationTarget target = RegistrationTarget::FromFrame(p.target);
  const double cos_gate = std::cos(RegistrationOptions().max_normal_angle_rad);
  int wrong_with = 0, wrong_without = 0, checked = 0;
  for (const ContourPoint& sp : p.source.points) {
    if (p.target.lines[sp.line_id].Length() < 1.0) continue;  // stripe ends are 15 cm long
    const Eigen::Vector2d q = sp.position - 0.09 * sp.normal;  // pushed inward
    // Same scene seen from the same pose: the source line id is the target line id.
    const int with = target.Associate(q, sp.normal, 0.5, cos_gate);
    const int without = target.Associate(q, sp.normal, 0.5, -2.0);
    ++checked;
    wrong_with += with != sp.line_id;
    wrong_without += without != sp.line_id;
  }
  ASSERT_GT(checked, 1000);
  EXPECT_LT(wrong_with, checked / 100);        // only near corners
  EXPECT_GT(wrong_without, checked / 2);       // the nearer, opposite edge wins

  // The same effect on a registration: an initial error of 20 cm across the vertical
  // stripes. Without the normal gate the estimate locks one stripe width (15 cm) off.
  const Pair q = MakePair(ParkingLayout(), SE2(), SE2(0.2, 0.0, 0.0));
  const RegistrationTarget tq = RegistrationTarget::FromFrame(q.target);
  const SE2 initial = q.target_from_source * SE2(0.2, 0.0, 0.5 * kDeg);
  RegistrationOptions no_normals;
  no_normals.use_normals = false;
  const RegistrationResult good = Register(q.source.points, tq, initial);
  const RegistrationResult bad = Register(q.source.points, tq, initial, no_normals);
  const double e_good = TranslationError(good.target_from_source, q.target_from_source);
  const double e_bad = TranslationError(bad.target_from_source, q.target_from_source);
  EXPECT_LT(e_good, 0.01);
  EXPECT_GT(e_bad, 0.1);
}

TEST(RegisterTest, CorridorIsDegenerateAlongItAndFollowsThePrior) {
  const Pair p = MakePair(CorridorLayout(), SE2(), SE2(0.3, 0.05, 1.0 * kDeg));
  const RegistrationTarget target = RegistrationTarget::FromFrame(p.target);
  const SE2 initial = p.target_from_source * SE2(0.1, 0.08, 1.0 * kDeg);

  const RegistrationResult r = Register(p.source.points, target, initial);
  EXPECT_TRUE(r.degenerate);
  // The corridor runs along the target x axis.
  EXPECT_GT(std::abs(r.degenerate_direction.x()), 0.99);
  // Observable directions are still recovered.
  EXPECT_NEAR(r.target_from_source.y(), p.target_from_source.y(), 0.01);
  EXPECT_NEAR(r.target_from_source.yaw(), p.target_from_source.yaw(), 0.1 * kDeg);
  // Covariance is larger along the corridor than across it.
  EXPECT_GT(r.covariance(0, 0), 100.0 * r.covariance(1, 1));
  EXPECT_GT(r.covariance(0, 0), 100.0 * r.covariance(2, 2));

  // With a prior (wheels + gyro) the along-corridor translation follows it.
  RegistrationPrior prior;
  prior.target_from_source = SE2(p.target_from_source.x() + 0.04, p.target_from_source.y() + 0.05,
                                 p.target_from_source.yaw() - 0.5 * kDeg);
  prior.information = Eigen::Vector3d(1e4, 1e4, 1e5).asDiagonal();  // 1 cm, 0.18 deg
  const RegistrationResult rp = Register(p.source.points, target, initial, {}, &prior);
  EXPECT_TRUE(rp.degenerate);  // judged on the data alone
  EXPECT_NEAR(rp.target_from_source.x(), prior.target_from_source.x(), 2e-3);
  EXPECT_NEAR(rp.target_from_source.y(), p.target_from_source.y(), 0.01);  // data wins across
  EXPECT_NEAR(rp.target_from_source.yaw(), p.target_from_source.yaw(), 0.1 * kDeg);
  // The posterior is bounded along the corridor once the prior is in.
  EXPECT_LT(rp.covariance(0, 0), 1.5 / prior.information(0, 0));
}

TEST(RegisterTest, CovarianceShrinksWithMoreData) {
  const Pair p = MakePair(ParkingLayout(), SE2(), SE2(0.2, 0.1, 0.02));
  const RegistrationTarget target = RegistrationTarget::FromFrame(p.target);
  std::vector<ContourPoint> half;
  for (size_t i = 0; i < p.source.points.size(); i += 4) half.push_back(p.source.points[i]);
  const RegistrationResult all = Register(p.source.points, target, p.target_from_source);
  const RegistrationResult few = Register(half, target, p.target_from_source);
  EXPECT_LT(all.covariance.trace(), few.covariance.trace());
  EXPECT_GT(all.information.trace(), few.information.trace());
}

}  // namespace
}  // namespace lessmap
