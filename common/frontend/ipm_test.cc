#include "common/frontend/ipm.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/frontend/test_scene.h"

namespace lessmap {
namespace {

constexpr double kFov = 190.0 * M_PI / 180.0;

// A camera 5 m above the body origin looking straight down through an equidistant fisheye
// (r = F * angle): a pixel at radius r sees the ground at f = h tan(r / F), so
// ||grad f|| = h / (F cos^2(angle)) and eq. (4) gives bel = 1 / (1 + exp(b (a - F cos^2 / h))).
TEST(IpmTest, ConfidenceFollowsEquationFourOnDownwardCamera) {
  CameraInfo cam;
  cam.model = *MakeFisheyeModel(640, 480, kFov);
  const double h = 5.0;
  cam.body_from_camera = testing::CameraPose({0.0, 0.0, h}, 0.0, M_PI / 2);
  IpmOptions options;
  options.max_range_m = 30.0;
  auto ipm = CameraIpm::Create(cam, options);
  ASSERT_TRUE(ipm.ok()) << ipm.status();
  const double focal = 320.0 / (0.5 * kFov);
  const double cu = 0.5 * (640 - 1), cv_ = 0.5 * (480 - 1);
  // Centre pixel sees the ground under the camera.
  const cv::Vec2f g0 = ipm->ground_points().at<cv::Vec2f>(240, 320);
  EXPECT_NEAR(std::hypot(g0[0], g0[1]), 0.5 / focal * h, 0.02);
  int checked = 0;
  for (double deg : {10.0, 30.0, 40.0, 50.0, 55.0, 60.0}) {
    const double angle = deg * M_PI / 180.0;
    const double r = focal * angle;
    const int u = static_cast<int>(std::lround(cu + r));
    const int v = static_cast<int>(std::lround(cv_));
    const double actual_angle = (u - cu) / focal;
    const double px_per_m = focal * std::pow(std::cos(actual_angle), 2) / h;
    const double expected = IpmConfidence(px_per_m, options);
    EXPECT_NEAR(ipm->confidence().at<float>(v, u), expected, 0.03) << deg << " deg";
    const cv::Vec2f g = ipm->ground_points().at<cv::Vec2f>(v, u);
    EXPECT_NEAR(std::hypot(g[0], g[1]), h * std::tan(actual_angle), 0.02 * h * std::tan(actual_angle) + 0.01);
    ++checked;
  }
  EXPECT_EQ(checked, 6);
  // The normalisation is 0.5 exactly at a pixels per metre and monotonic.
  EXPECT_NEAR(IpmConfidence(options.a_px_per_m, options), 0.5, 1e-12);
  EXPECT_GT(IpmConfidence(30.0, options), IpmConfidence(25.0, options));
}

TEST(IpmTest, AboveHorizonAndBeyondRangeInvalid) {
  CameraInfo cam;
  cam.model = *MakeFisheyeModel(640, 480, kFov);
  cam.body_from_camera = testing::CameraPose({0.0, 0.0, 1.0}, 0.0, 0.0);  // horizontal
  IpmOptions options;
  options.max_range_m = 8.0;
  auto ipm = CameraIpm::Create(cam, options);
  ASSERT_TRUE(ipm.ok()) << ipm.status();
  // Upper half (rays above the horizon) invalid.
  for (int v = 0; v < 235; v += 20)
    for (int u = 0; u < 640; u += 40) {
      EXPECT_EQ(ipm->confidence().at<float>(v, u), 0.f);
      EXPECT_TRUE(std::isnan(ipm->ground_points().at<cv::Vec2f>(v, u)[0]));
    }
  // Lower half: valid points are within range, and some are valid.
  int valid = 0;
  for (int v = 250; v < 480; v += 5)
    for (int u = 0; u < 640; u += 5) {
      const cv::Vec2f g = ipm->ground_points().at<cv::Vec2f>(v, u);
      if (std::isnan(g[0])) continue;
      ++valid;
      EXPECT_LE(std::hypot(g[0], g[1]), 8.0 + 1e-3);
    }
  EXPECT_GT(valid, 500);
}

TEST(IpmTest, RejectsCameraBelowGround) {
  CameraInfo cam;
  cam.name = "under";
  cam.model = *MakeFisheyeModel(64, 48, kFov);
  cam.body_from_camera = testing::CameraPose({0.0, 0.0, -0.1}, 0.0, 0.3);
  const auto ipm = CameraIpm::Create(cam, {});
  EXPECT_FALSE(ipm.ok());
  EXPECT_NE(ipm.status().message().find("under"), std::string::npos);
}

}  // namespace
}  // namespace lessmap
