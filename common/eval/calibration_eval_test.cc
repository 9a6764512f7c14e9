#include "common/eval/calibration_eval.h"

#include <cmath>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

// A camera 1 m up at the body origin looking along +y (a left mirror camera), 30 deg down;
// camera frame x right, y down, z forward.
Eigen::Isometry3d LeftCamera() {
  const double down = 30.0 * M_PI / 180.0;
  const Eigen::Vector3d z(0.0, std::cos(down), -std::sin(down));  // optical axis in B
  const Eigen::Vector3d x(-1.0, 0.0, 0.0);                         // image right: backwards
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear().col(0) = x;
  t.linear().col(1) = y;
  t.linear().col(2) = z;
  t.translation() = Eigen::Vector3d(0.0, 0.0, 1.0);
  return t;
}

TEST(GroundProjectionTest, ExactRigHasNoError) {
  const GroundProjectionError e = GroundProjection(LeftCamera(), LeftCamera());
  EXPECT_GT(e.points, 100);
  EXPECT_NEAR(e.rms_m, 0.0, 1e-12);
  EXPECT_NEAR(e.scale_x, 0.0, 1e-9);
  EXPECT_NEAR(e.scale_y, 0.0, 1e-9);
}

TEST(GroundProjectionTest, AHeightErrorIsAScaleAboutTheCameraFoot) {
  Eigen::Isometry3d est = LeftCamera();
  est.translation().z() += 0.01;  // written 1 cm high: every ground point 1 % farther
  const GroundProjectionError e = GroundProjection(LeftCamera(), est);
  EXPECT_NEAR(e.scale_x, 0.01, 1e-9);
  EXPECT_NEAR(e.scale_y, 0.01, 1e-9);
  EXPECT_GT(e.rms_m, 0.015);  // 1 % of 1.5-4 m
  EXPECT_LT(e.rms_m, 0.04);
}

TEST(GroundProjectionTest, ATiltDownShrinksTheGroundAcrossMoreThanAlong) {
  Eigen::Isometry3d est = LeftCamera();
  // 0.5 deg more down: about body -x, which tips the +y optical axis towards -z.
  est.linear() = Eigen::AngleAxisd(-0.5 * M_PI / 180.0, Eigen::Vector3d::UnitX()).toRotationMatrix() * est.linear();
  const GroundProjectionError e = GroundProjection(LeftCamera(), est);
  EXPECT_LT(e.scale_y, -0.01);          // across the car: (y^2 + h^2) / (h y) * 0.0087, 1.5-3 %
  EXPECT_LT(e.scale_x, 0.0);
  EXPECT_GT(e.scale_x, 0.5 * e.scale_y);  // along the car much less
}

TEST(GroundProjectionTest, AShiftMovesPointsWithoutScale) {
  Eigen::Isometry3d est = LeftCamera();
  est.translation().x() += 0.02;  // 2 cm forward
  const GroundProjectionError e = GroundProjection(LeftCamera(), est);
  EXPECT_NEAR(e.rms_m, 0.02, 1e-9);
  EXPECT_NEAR(e.scale_x, 0.0, 1e-9);
  EXPECT_NEAR(e.scale_y, 0.0, 1e-9);
}

}  // namespace
}  // namespace lessmap
