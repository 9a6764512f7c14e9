#include "common/registration/overlap.h"

#include <gtest/gtest.h>

#include "common/registration/point_to_line.h"
#include "common/registration/test_scene.h"

namespace lessmap {
namespace {

TEST(OverlapTest, FrameOntoItselfIsFull) {
  const FrameFeatures f = testing::SeeFrame(testing::ParkingLayout(), SE2(0.3, -0.2, 0.1));
  ASSERT_GT(f.lines.size(), 20u);
  EXPECT_NEAR(OverlapRatio(f.lines, f.lines), 1.0, 1e-9);
}

TEST(OverlapTest, RegisteredFrameOverlapsAndShiftedFrameDoesNot) {
  testing::SceneOptions o;
  o.noise_m = 0.01;
  const SE2 world_from_a(0.0, 0.0, 0.0), world_from_b(0.4, 0.1, 0.05);
  const FrameFeatures a = testing::SeeFrame(testing::ParkingLayout(), world_from_a, o);
  o.seed = 9;
  const FrameFeatures b = testing::SeeFrame(testing::ParkingLayout(), world_from_b, o);
  const SE2 a_from_b = world_from_a.inverse() * world_from_b;
  const RegistrationResult r = Register(b.points, RegistrationTarget::FromFrame(a),
                                        a_from_b * SE2(0.1, -0.1, 0.02));
  ASSERT_TRUE(r.converged);
  const OverlapIndex index(a.lines);
  // Lines of b moved into a by the registration: most of b's view is also in a's.
  EXPECT_GT(index.Ratio(TransformLines(b.lines, r.target_from_source)), 0.8);
  // 1 m off (diagonally, so no line family just slides along itself).
  EXPECT_LT(index.Ratio(TransformLines(b.lines, SE2(0.8, 0.6, 0.0) * r.target_from_source)),
            0.1);
}

TEST(OverlapTest, UnrelatedLayoutDoesNotOverlap) {
  const FrameFeatures a = testing::SeeFrame(testing::ParkingLayout(), SE2());
  const FrameFeatures c = testing::SeeFrame(testing::ParkingLayout(), SE2(0.9, 1.3, 0.7));
  EXPECT_LT(OverlapRatio(c.lines, a.lines), 0.1);
  EXPECT_EQ(OverlapRatio({}, a.lines), 0.0);
  EXPECT_EQ(OverlapRatio(a.lines, {}), 0.0);
}

TEST(OverlapTest, WeightsByLengthTimesConfidence) {
  LineFeature t;
  t.p0 = {0, 0};
  t.p1 = {4, 0};
  t.normal = {0, 1};
  t.confidence = 1.f;
  LineFeature hit = t;  // merges into t
  hit.p1 = {3, 0};      // length 3
  hit.confidence = 0.5f;
  LineFeature miss = t;  // 1 m away: no merge
  miss.p0 = {0, 1};
  miss.p1 = {1, 1};  // length 1
  miss.confidence = 0.5f;
  EXPECT_NEAR(OverlapRatio({hit, miss}, {t}), 3.0 / 4.0, 1e-9);
  miss.confidence = 1.5f;
  EXPECT_NEAR(OverlapRatio({hit, miss}, {t}), 1.5 / 3.0, 1e-9);
}

}  // namespace
}  // namespace lessmap
