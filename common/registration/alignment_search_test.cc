#include "common/registration/alignment_search.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/registration/test_scene.h"

namespace lessmap {
namespace {

constexpr double kDeg = M_PI / 180.0;

TEST(HintWeightTest, DistanceAndHeadingEachWeighOnlyWithTheirSigma) {
  AlignmentSearchOptions o;
  const SE2 hint(1.0, 2.0, 0.1);
  const SE2 pose(4.0, 6.0, 0.1 + 6.0 * kDeg);  // 5 m and 6 deg from the hint
  EXPECT_EQ(HintWeight(pose, hint, o), 1.0);
  o.hint_sigma_m = 5.0;
  EXPECT_NEAR(HintWeight(pose, hint, o), std::exp(-0.5), 1e-12);
  o.hint_yaw_sigma_rad = 3.0 * kDeg;
  EXPECT_NEAR(HintWeight(pose, hint, o), std::exp(-0.5 - 2.0), 1e-12);
  o.hint_sigma_m = 0.0;
  EXPECT_NEAR(HintWeight(pose, hint, o), std::exp(-2.0), 1e-12);
  // Headings wrap: -179 deg is 2 deg from 179 deg.
  EXPECT_NEAR(HintWeight(SE2(1.0, 2.0, -179.0 * kDeg), SE2(1.0, 2.0, 179.0 * kDeg), o),
              std::exp(-0.5 * (2.0 / 3.0) * (2.0 / 3.0)), 1e-9);
}

// The map holds one marking pattern twice: at the true place A, and at B, 3 m along and 6 deg
// turned. The view matches both in full. The hint (2 deg off in heading) is nearer B in
// position, so distance alone takes B; its heading tells them apart.
TEST(SearchAlignmentTest, TheHintsHeadingPicksBetweenTwoFullMatches) {
  const std::vector<testing::Stripe> pattern = {
      {{0.0, 0.0}, 0.0, 1.5}, {{0.7, 0.6}, M_PI / 2, 1.2}, {{-0.5, 0.7}, M_PI / 4, 0.6}};
  const SE2 a(0.0, 0.0, 0.0), b(3.0, 0.5, 6.0 * kDeg);
  std::vector<testing::Stripe> world;
  for (const SE2& place : {a, b})
    for (const testing::Stripe& s : pattern) world.push_back({place * s.centre, place.yaw() + s.yaw_rad, s.length_m});
  testing::SceneOptions so;
  so.range_m = 3.0;
  const FrameFeatures view = testing::SeeFrame(pattern, SE2(), so);  // the pattern from A's body frame
  std::vector<LineFeature> map_lines = testing::SeeFrame(world, SE2(), testing::SceneOptions{}).lines;
  const RegistrationTarget target = RegistrationTarget::FromLines(map_lines);
  const OverlapIndex index(map_lines);
  const SE2 hint(1.8, 0.3, 2.0 * kDeg);

  AlignmentSearchOptions o;
  o.hint_sigma_m = 4.0;
  const auto by_distance = SearchAlignment(view.points, view.lines, target, index, hint, o, {});
  ASSERT_TRUE(by_distance.has_value());
  EXPECT_LT((by_distance->registration.target_from_source.translation() - b.translation()).norm(), 0.05);
  EXPECT_GT(by_distance->runner_up_overlap, 0.95 * by_distance->overlap);  // A matched as well

  o.hint_yaw_sigma_rad = 5.0 * kDeg;
  const auto with_heading = SearchAlignment(view.points, view.lines, target, index, hint, o, {});
  ASSERT_TRUE(with_heading.has_value());
  EXPECT_LT((with_heading->registration.target_from_source.translation() - a.translation()).norm(), 0.05);
  EXPECT_NEAR(with_heading->registration.target_from_source.yaw(), 0.0, 0.5 * kDeg);
  EXPECT_GT(with_heading->overlap, 0.9);
}

}  // namespace
}  // namespace lessmap
