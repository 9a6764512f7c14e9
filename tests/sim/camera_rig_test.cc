#include "tests/sim/camera_rig.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

namespace lessmap::sim {
namespace {

double AngleDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180.0 / M_PI;
}

TEST(CameraRigTest, FourFisheyesLookingAtTheGroundAroundTheCar) {
  auto rig = MakeSurroundRig(640, 480);
  ASSERT_TRUE(rig.ok()) << rig.status();
  ASSERT_EQ(rig->cameras.size(), 4u);
  EXPECT_EQ(rig->camera_rate_hz, 10.0);
  EXPECT_EQ(rig->imu_rate_hz, 100.0);
  EXPECT_EQ(rig->wheel_rate_hz, 50.0);
  const char* names[] = {"front", "rear", "left", "right"};
  // Where each optical axis meets the ground, in B: ahead, behind, left, right of the car.
  const Eigen::Vector2d expected_dir[] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  for (int i = 0; i < 4; ++i) {
    const CameraInfo& c = rig->cameras[i];
    EXPECT_EQ(c.name, names[i]);
    EXPECT_EQ(c.calib_file, std::string(names[i]) + "_calib_results.txt");
    EXPECT_EQ(c.model.width(), 640);
    EXPECT_EQ(c.model.height(), 480);
    EXPECT_NEAR(c.model.MaxAngleFromAxis() * 180.0 / M_PI, 95.0, 25.0);
    const Eigen::Vector3d axis = c.body_from_camera.linear().col(2);
    const Eigen::Vector3d pos = c.body_from_camera.translation();
    ASSERT_LT(axis.z(), -0.3) << c.name << " must look down";
    const Eigen::Vector2d hit = pos.head<2>() + axis.head<2>() * (-pos.z() / axis.z());
    EXPECT_GT((hit - pos.head<2>()).normalized().dot(expected_dir[i]), 0.99) << c.name;
    EXPECT_NEAR(c.body_from_camera.linear().determinant(), 1.0, 1e-12);
  }
  EXPECT_NEAR(rig->cameras[0].body_from_camera.translation().x(), 3.7, 0.1);
  // Centre offsets differ per camera (a real rig's lenses are not identical).
  EXPECT_NE(rig->cameras[0].model.center_col(), rig->cameras[1].model.center_col());
}

TEST(CameraRigTest, RoundTripsThroughCalibrationFiles) {
  auto rig = MakeSurroundRig(320, 240);
  ASSERT_TRUE(rig.ok());
  const std::string dir = ::testing::TempDir() + "/rig_roundtrip";
  ASSERT_TRUE(WriteRig(*rig, dir).ok());
  auto back = ReadRig(dir);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->cameras.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    EXPECT_LT((back->cameras[i].body_from_camera.matrix() -
               rig->cameras[i].body_from_camera.matrix()).norm(), 1e-9);
    Eigen::Vector2d a, b;
    const Eigen::Vector3d ray = Eigen::Vector3d(0.3, 0.2, 1.0).normalized();
    ASSERT_TRUE(rig->cameras[i].model.RayToPixel(ray, &a));
    ASSERT_TRUE(back->cameras[i].model.RayToPixel(ray, &b));
    EXPECT_LT((a - b).norm(), 1e-6);
  }
  std::filesystem::remove_all(dir);
}

TEST(CameraRigTest, RejectsBadImageSize) {
  auto rig = MakeSurroundRig(10, 480);
  ASSERT_FALSE(rig.ok());
  EXPECT_EQ(rig.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(rig.status().message().find("10x480"), std::string::npos);
}

TEST(CameraRigTest, PerturbationHasTheRequestedMagnitude) {
  auto rig = MakeSurroundRig();
  ASSERT_TRUE(rig.ok());
  const Rig calib = PerturbRig(*rig, 0.5, 0.01, 7);
  const Rig calib2 = PerturbRig(*rig, 0.5, 0.01, 8);
  for (size_t i = 0; i < 4; ++i) {
    const auto& t = rig->cameras[i].body_from_camera;
    const auto& c = calib.cameras[i].body_from_camera;
    EXPECT_NEAR(AngleDeg(t.linear(), c.linear()), 0.5, 1e-6);
    EXPECT_NEAR((t.translation() - c.translation()).norm(), 0.01, 1e-9);
    // Another seed draws another error.
    EXPECT_GT(AngleDeg(c.linear(), calib2.cameras[i].body_from_camera.linear()), 0.01);
    // Intrinsics are untouched.
    EXPECT_EQ(calib.cameras[i].model.poly(), rig->cameras[i].model.poly());
  }
  const Rig same = PerturbRig(*rig, 0.0, 0.0, 7);
  for (size_t i = 0; i < 4; ++i)
    EXPECT_LT((same.cameras[i].body_from_camera.matrix() -
               rig->cameras[i].body_from_camera.matrix()).norm(), 1e-12);
}

}  // namespace
}  // namespace lessmap::sim
