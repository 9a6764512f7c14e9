#include "tests/sim/scenario.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/io/dataset.h"
#include "common/io/geojson.h"

namespace lessmap::sim {
namespace {

namespace fs = std::filesystem;

ScenarioOptions Short() {
  ScenarioOptions o;
  o.seed = 3;
  o.route_length_m = 15;
  o.width = 320;
  o.height = 240;
  return o;
}

TEST(ScenarioTest, WritesADatasetThatReadsBack) {
  const std::string dir = ::testing::TempDir() + "/scenario_short";
  fs::remove_all(dir);
  double last = 0.0;
  int calls = 0;
  ASSERT_TRUE(WriteDataset(Short(), dir, [&](double f) {
                EXPECT_GE(f, last);
                last = f;
                ++calls;
              }).ok());
  EXPECT_EQ(last, 1.0);
  auto ds = Dataset::Open(dir);
  ASSERT_TRUE(ds.ok()) << ds.status();
  ASSERT_GT(ds->num_frames(), 30u);  // >= 15 m at <= 4 m/s, 10 Hz
  EXPECT_EQ(ds->meta().preset, "sunny");
  EXPECT_EQ(ds->meta().seed, 3u);
  EXPECT_EQ(ds->meta().variant, "none");
  EXPECT_EQ(ds->meta().world, "procedural-outdoor");
  EXPECT_NEAR(ds->meta().route_length_m, 15.0, 1.0);
  EXPECT_TRUE(ds->has_labels());
  // Rates: frames 10 Hz, IMU ~100 Hz, wheels ~50 Hz over the same span.
  const auto& ft = ds->frame_timestamps();
  const double span_s = (ft.back() - ft.front()) * 1e-9;
  EXPECT_NEAR((ft.size() - 1) / span_s, 10.0, 0.01);
  const double imu_span = (ds->imu().back().timestamp_ns - ds->imu().front().timestamp_ns) * 1e-9;
  const double wheel_span = (ds->wheel().back().timestamp_ns - ds->wheel().front().timestamp_ns) * 1e-9;
  EXPECT_NEAR((ds->imu().size() - 1) / imu_span, 100.0, 1.0);
  EXPECT_NEAR((ds->wheel().size() - 1) / wheel_span, 50.0, 0.5);
  EXPECT_GE(imu_span, span_s - 0.1);
  // Ground truth: one pose per frame, at the frame times.
  ASSERT_EQ(ds->ground_truth().size(), ds->num_frames());
  for (size_t i = 0; i < ft.size(); ++i) EXPECT_EQ(ds->ground_truth()[i].timestamp_ns, ft[i]);
  // The vehicle moved about the route length.
  EXPECT_GT((ds->ground_truth().back().world_from_body.translation() -
             ds->ground_truth().front().world_from_body.translation()).norm(), 5.0);
  // The calibration on disk is the perturbed one: 0.5 deg off the rendering rig.
  auto vehicle = SimVehicle::Create(Short());
  ASSERT_TRUE(vehicle.ok());
  ASSERT_EQ(ds->rig().cameras.size(), 4u);
  for (size_t k = 0; k < 4; ++k) {
    const Eigen::Matrix3d d = ds->rig().cameras[k].body_from_camera.linear().transpose() *
                              (*vehicle)->true_rig().cameras[k].body_from_camera.linear();
    EXPECT_NEAR(Eigen::AngleAxisd(d).angle() * 180 / M_PI, 0.5, 1e-4);
  }
  // Images and labels at the calibrated size; the ground-truth world parses.
  auto img = ds->LoadImage(ds->num_frames() / 2, 2);
  ASSERT_TRUE(img.ok()) << img.status();
  EXPECT_EQ(img->cols, 320);
  auto lab = ds->LoadLabel(0, 0);
  ASSERT_TRUE(lab.ok());
  auto world = ReadGeoJson(ds->world_geojson_path());
  ASSERT_TRUE(world.ok()) << world.status();
  EXPECT_GT(world->size(), 50u);
  // The stream gives the same frames as the data set.
  SimFrame f;
  ASSERT_TRUE((*vehicle)->NextFrame(&f));
  EXPECT_EQ(f.timestamp_ns, ft[0]);
  const auto imu = (*vehicle)->ImuUntil(ft[1]);
  ASSERT_FALSE(imu.empty());
  EXPECT_LE(imu.back().timestamp_ns, ft[1]);
  EXPECT_TRUE((*vehicle)->ImuUntil(ft[1]).empty());
  fs::remove_all(dir);
}

TEST(ScenarioTest, VariantChangesTheWorldNotTheRoute) {
  auto base = SimVehicle::Create(Short());
  ScenarioOptions o = Short();
  o.variant = "removed";
  auto changed = SimVehicle::Create(o);
  ASSERT_TRUE(base.ok() && changed.ok()) << changed.status();
  EXPECT_LT((*changed)->world().markings.size(), (*base)->world().markings.size());
  EXPECT_EQ((*changed)->Meta().variant, "removed");
  ASSERT_EQ((*changed)->num_frames(), (*base)->num_frames());
  const int64_t t = (*base)->frame_time_ns((*base)->num_frames() / 2);
  EXPECT_LT(((*changed)->trajectory().StateAt(t).world_from_body.translation() -
             (*base)->trajectory().StateAt(t).world_from_body.translation()).norm(), 1e-9);
}

TEST(ScenarioTest, FloorImageWorldWithWaypoints) {
  // A 40 x 24 m floor at 5 cm/px: grey concrete, white slot lines across the top and bottom.
  cv::Mat floor(480, 800, CV_8UC3, cv::Scalar(95, 95, 95));
  for (int i = 0; i < 14; ++i) {
    cv::rectangle(floor, cv::Rect(60 + 50 * i, 20, 3, 100), cv::Scalar(235, 235, 235), cv::FILLED);
    cv::rectangle(floor, cv::Rect(60 + 50 * i, 360, 3, 100), cv::Scalar(235, 235, 235), cv::FILLED);
  }
  const std::string png = ::testing::TempDir() + "/scenario_floor_world.png";
  const std::string csv = ::testing::TempDir() + "/scenario_floor_route.csv";
  ASSERT_TRUE(cv::imwrite(png, floor));
  std::ofstream(csv) << "x,y\n5,12\n15,12\n25,12\n35,12\n";
  ScenarioOptions o = Short();
  o.floor_png = png;
  o.floor_mpp = 0.05;
  o.waypoints_csv = csv;
  o.route_length_m = 20;
  auto v = SimVehicle::Create(o);
  ASSERT_TRUE(v.ok()) << v.status();
  EXPECT_EQ((*v)->Meta().world, "floor:scenario_floor_world.png");
  const SimFrame f = (*v)->RenderFrame((*v)->num_frames() / 2);
  ASSERT_EQ(f.labels.size(), 4u);
  // The side cameras see the painted slot lines.
  EXPECT_GT(cv::countNonZero(f.labels[2] == uchar(Label::kWhitePaint)), 100);
  EXPECT_GT(cv::countNonZero(f.labels[3] == uchar(Label::kWhitePaint)), 100);
}

TEST(ScenarioTest, BadInputsFailBeforeAnythingIsWritten) {
  const std::string dir = ::testing::TempDir() + "/scenario_bad";
  fs::remove_all(dir);
  auto expect = [&](ScenarioOptions o, absl::StatusCode code, const std::string& text) {
    const absl::Status st = WriteDataset(o, dir);
    EXPECT_EQ(st.code(), code) << st;
    EXPECT_NE(st.message().find(text), std::string::npos) << st;
    EXPECT_FALSE(fs::exists(dir)) << text;
  };
  ScenarioOptions o = Short();
  o.preset = "noon";
  expect(o, absl::StatusCode::kInvalidArgument, "sunny, dusk, cloudy, night_indoor");
  o = Short();
  o.variant = "repainted";
  expect(o, absl::StatusCode::kInvalidArgument, "repainted");
  o = Short();
  o.floor_png = "/nonexistent/floor.png";
  o.floor_mpp = 0.05;
  expect(o, absl::StatusCode::kNotFound, "/nonexistent/floor.png");
  o = Short();
  o.floor_mpp = 0.05;
  expect(o, absl::StatusCode::kInvalidArgument, "--floor");
  const std::string png = ::testing::TempDir() + "/scenario_floor.png";
  std::ofstream(png) << "x";
  o = Short();
  o.floor_png = png;
  o.floor_mpp = -1;
  expect(o, absl::StatusCode::kInvalidArgument, "metres-per-pixel");
  o = Short();
  o.waypoints_csv = "/nonexistent/route.csv";
  expect(o, absl::StatusCode::kNotFound, "/nonexistent/route.csv");
  o = Short();
  o.car_density = 1.5;
  expect(o, absl::StatusCode::kInvalidArgument, "density");
  o = Short();
  o.width = 8;
  expect(o, absl::StatusCode::kInvalidArgument, "8x240");
  // An output path below a regular file cannot be created.
  const absl::Status st = WriteDataset(Short(), png + "/out");
  EXPECT_EQ(st.code(), absl::StatusCode::kFailedPrecondition) << st;
  EXPECT_NE(st.message().find("not a directory"), std::string::npos);
}

}  // namespace
}  // namespace lessmap::sim
