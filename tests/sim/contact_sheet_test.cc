#include "tests/sim/contact_sheet.h"

#include <cstdlib>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/sim/camera_rig.h"
#include "tests/sim/renderer.h"
#include "tests/sim/world_gen.h"

namespace lessmap::sim {
namespace {

TEST(ContactSheetTest, ShowsCamerasLabelsAndTheVehicleOnTheTopView) {
  WorldOptions wo;
  wo.slot_rows = 2;
  wo.slots_per_row = 12;
  auto world = GenerateWorld(wo);
  ASSERT_TRUE(world.ok()) << world.status();
  ASSERT_FALSE(world->aisles.empty());
  auto rig = MakeSurroundRig(640, 480);
  ASSERT_TRUE(rig.ok());
  auto renderer = Renderer::Create(*rig, &*world, RenderOptions{});
  ASSERT_TRUE(renderer.ok()) << renderer.status();
  const auto& aisle = world->aisles.front();
  ASSERT_GE(aisle.size(), 2u);
  const Eigen::Vector2d dir = (aisle[1] - aisle[0]).normalized();
  const SE2 pose(0.5 * (aisle[0] + aisle[1]), std::atan2(dir.y(), dir.x()));
  ContactSheetInput in;
  renderer->Render(pose.ToIsometry3(), 0, &in.images, &in.labels);
  for (const auto& c : rig->cameras) in.names.push_back(c.name);
  in.route = aisle;
  in.world_from_body = pose;
  in.caption = "contact sheet test";
  auto sheet = MakeContactSheet(*world, in);
  ASSERT_TRUE(sheet.ok()) << sheet.status();
  EXPECT_GE(sheet->cols, 960 + 100);
  EXPECT_GE(sheet->rows, 720 + 180);
  // The vehicle is drawn red on the top view (right of the camera tiles).
  const cv::Mat top = (*sheet)(cv::Rect(960, 0, sheet->cols - 960, 720));
  cv::Mat red;
  cv::inRange(top, cv::Scalar(0, 0, 250), cv::Scalar(5, 5, 255), red);
  EXPECT_GT(cv::countNonZero(red), 10);
  const std::string path = ::testing::TempDir() + "/contact_sheet_test.png";
  ASSERT_TRUE(WriteContactSheet(path, *world, in).ok());
  const cv::Mat back = cv::imread(path);
  EXPECT_EQ(back.size(), sheet->size());
}

TEST(ContactSheetTest, RejectsMismatchedInputs) {
  World world;
  ContactSheetInput in;
  EXPECT_EQ(MakeContactSheet(world, in).status().code(), absl::StatusCode::kInvalidArgument);
  in.images = {cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3)), cv::Mat(48, 64, CV_8UC3)};
  in.labels = {cv::Mat(48, 64, CV_8U)};
  auto s = MakeContactSheet(world, in);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("1 label masks for 2 images"), std::string::npos);
  in.labels.clear();
  EXPECT_EQ(WriteContactSheet("/nonexistent-dir/x.png", world, in).code(),
            absl::StatusCode::kPermissionDenied);
}

}  // namespace
}  // namespace lessmap::sim
