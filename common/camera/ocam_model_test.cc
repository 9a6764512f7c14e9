#include "common/camera/ocam_model.h"

#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>

#include "common/camera/rig.h"

namespace lessmap {
namespace {

OCamModel TestModel() {
  auto m = MakeFisheyeModel(640, 480, 190.0 * M_PI / 180.0, -0.02, {3.5, -2.0});
  EXPECT_TRUE(m.ok()) << m.status();
  return *m;
}

TEST(OCamModel, RoundTripPixelRayPixelOverWholeImage) {
  const OCamModel m = TestModel();
  double worst = 0.0;
  for (int v = 0; v < m.height(); v += 2) {
    for (int u = 0; u < m.width(); u += 2) {
      const Eigen::Vector2d px(u + 0.25, v + 0.75);
      const Eigen::Vector3d ray = m.PixelToRay(px);
      ASSERT_NEAR(ray.norm(), 1.0, 1e-12);
      Eigen::Vector2d back;
      ASSERT_TRUE(m.RayToPixel(ray, &back)) << u << "," << v;
      worst = std::max(worst, (back - px).norm());
    }
  }
  EXPECT_LT(worst, 0.01);
}

TEST(OCamModel, ForwardRayHitsCentreAndAxesAreRightDownForward) {
  const OCamModel m = TestModel();
  Eigen::Vector2d c;
  ASSERT_TRUE(m.RayToPixel(Eigen::Vector3d::UnitZ(), &c));
  EXPECT_NEAR(c.x(), m.center_col(), 1e-9);
  EXPECT_NEAR(c.y(), m.center_row(), 1e-9);
  Eigen::Vector2d right, down;
  ASSERT_TRUE(m.RayToPixel(Eigen::Vector3d(0.3, 0, 1).normalized(), &right));
  ASSERT_TRUE(m.RayToPixel(Eigen::Vector3d(0, 0.3, 1).normalized(), &down));
  EXPECT_GT(right.x(), c.x() + 10);
  EXPECT_NEAR(right.y(), c.y(), 1e-6);
  EXPECT_GT(down.y(), c.y() + 10);
  // A fisheye of 190 degrees still sees a ray slightly behind the sensor plane.
  Eigen::Vector2d side;
  EXPECT_TRUE(m.RayToPixel(Eigen::Vector3d(1, 0, -0.05).normalized(), &side));
  EXPECT_FALSE(m.RayToPixel(Eigen::Vector3d(0, 0, -1), &side));
}

TEST(OCamModel, WrittenCalibrationRereadsToSameModel) {
  const OCamModel m = TestModel();
  const std::string path = ::testing::TempDir() + "/ocam_calib_results.txt";
  ASSERT_TRUE(WriteOCamCalib(m, path).ok());
  auto r = ReadOCamCalib(path);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->width(), m.width());
  EXPECT_EQ(r->height(), m.height());
  ASSERT_EQ(r->poly().size(), m.poly().size());
  for (size_t i = 0; i < m.poly().size(); ++i) EXPECT_DOUBLE_EQ(r->poly()[i], m.poly()[i]);
  for (int v = 0; v < m.height(); v += 37)
    for (int u = 0; u < m.width(); u += 41) {
      const Eigen::Vector3d a = m.PixelToRay({u, v}), b = r->PixelToRay({u, v});
      EXPECT_LT((a - b).norm(), 1e-12);
    }
}

TEST(OCamModel, MalformedFilesGetSpecificErrors) {
  const std::string dir = ::testing::TempDir();
  EXPECT_EQ(ReadOCamCalib(dir + "/does_not_exist.txt").status().code(), absl::StatusCode::kNotFound);
  const std::string bad = dir + "/bad_calib.txt";
  FILE* f = std::fopen(bad.c_str(), "w");
  std::fputs("# direct\n5 -200 0 0.001\n", f);  // truncated
  std::fclose(f);
  auto r = ReadOCamCalib(bad);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("polynomial"), std::string::npos) << r.status();
  f = std::fopen(bad.c_str(), "w");
  std::fputs("5 200 0 0.001 0 0\n2 1 1\n240 320\n1 0 0\n480 640\n", f);  // a0 > 0
  std::fclose(f);
  EXPECT_EQ(ReadOCamCalib(bad).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(Rig, WriteReadRoundTrip) {
  Rig rig;
  CameraInfo cam;
  cam.name = "front";
  cam.model = TestModel();
  cam.body_from_camera.translation() << 3.7, 0.0, 0.6;
  cam.body_from_camera.linear() =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  rig.cameras.push_back(cam);
  rig.imu_rate_hz = 200.0;
  const std::string dir = ::testing::TempDir() + "/rig_test";
  ASSERT_TRUE(WriteRig(rig, dir).ok());
  auto r = ReadRig(dir);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->cameras.size(), 1u);
  EXPECT_EQ(r->cameras[0].name, "front");
  EXPECT_DOUBLE_EQ(r->imu_rate_hz, 200.0);
  EXPECT_TRUE(r->cameras[0].body_from_camera.isApprox(cam.body_from_camera, 1e-12));
  EXPECT_EQ(ReadRig(dir + "/nope").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace lessmap
