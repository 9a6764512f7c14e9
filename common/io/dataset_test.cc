// Bad input for data sets (DESIGN.md section 15): a missing, truncated or inconsistent data
// set gets a specific status naming the problem from Dataset::Open / LoadImage, never a crash.
#include "common/io/dataset.h"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/frontend/test_scene.h"
#include "common/io/tum.h"

namespace lessmap {
namespace {

namespace fs = std::filesystem;

constexpr int kWidth = 64, kHeight = 48;
constexpr int kFrames = 3;

int64_t FrameTime(int i) { return 1'000'000'000LL + i * 100'000'000LL; }

// A small complete data set: four 64x48 cameras, three frames, 100 Hz IMU, 50 Hz wheels.
std::string WriteSmallDataset(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "/dataset_test_" + name;
  fs::remove_all(dir);
  auto writer = DatasetWriter::Create(dir, testing::MakeTestRig(kWidth, kHeight));
  EXPECT_TRUE(writer.ok()) << writer.status();
  for (int i = 0; i < kFrames; ++i) {
    std::vector<cv::Mat> images(4, cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar(40, 80, 120)));
    std::vector<cv::Mat> labels(4, cv::Mat(kHeight, kWidth, CV_8U, cv::Scalar(1)));
    EXPECT_TRUE(writer->WriteFrame(FrameTime(i), images, labels).ok());
  }
  for (int64_t t = FrameTime(0) - 50'000'000; t <= FrameTime(kFrames - 1) + 50'000'000; t += 10'000'000) {
    ImuSample s;
    s.timestamp_ns = t;
    s.accel_mps2 = Eigen::Vector3d(0.0, 0.0, 9.81);
    writer->AddImu(s);
    if ((t / 10'000'000) % 2 == 0) {
      WheelSample w;
      w.timestamp_ns = t;
      writer->AddWheel(w);
    }
    StampedPose p;
    p.timestamp_ns = t;
    writer->AddGroundTruth(p);
  }
  DatasetMeta meta;
  meta.preset = "sunny";
  meta.num_frames = kFrames;
  EXPECT_TRUE(writer->Finish(meta).ok());
  return dir;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::trunc);
  out << text;
}
std::string Png(const std::string& dir, int cam, int frame) {
  return dir + "/cam" + std::to_string(cam) + "/" + std::to_string(FrameTime(frame)) + ".png";
}

// The status must carry `code` and name the problem (`needle` in the message).
void ExpectError(const absl::Status& st, absl::StatusCode code, const std::string& needle) {
  EXPECT_EQ(st.code(), code) << st;
  EXPECT_NE(std::string(st.message()).find(needle), std::string::npos) << st;
}

TEST(DatasetBadInput, CompleteDataSetOpensAndLoads) {
  const std::string dir = WriteSmallDataset("ok");
  auto ds = Dataset::Open(dir);
  ASSERT_TRUE(ds.ok()) << ds.status();
  EXPECT_EQ(ds->num_frames(), static_cast<size_t>(kFrames));
  EXPECT_EQ(ds->rig().cameras.size(), 4u);
  EXPECT_FALSE(ds->imu().empty());
  EXPECT_FALSE(ds->wheel().empty());
  EXPECT_TRUE(ds->has_labels());
  auto img = ds->LoadImage(1, 2);
  ASSERT_TRUE(img.ok()) << img.status();
  EXPECT_EQ(img->cols, kWidth);
  EXPECT_TRUE(ds->LoadLabel(0, 0).ok());
  EXPECT_EQ(ds->LoadImage(kFrames, 0).status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_EQ(ds->LoadImage(0, 4).status().code(), absl::StatusCode::kOutOfRange);
  // Every camera of one frame, in the rig's order.
  auto frame = ds->LoadImages(1);
  ASSERT_TRUE(frame.ok()) << frame.status();
  ASSERT_EQ(frame->size(), 4u);
  EXPECT_EQ(cv::norm((*frame)[2], *img, cv::NORM_INF), 0.0);
  EXPECT_EQ(ds->LoadImages(kFrames).status().code(), absl::StatusCode::kOutOfRange);
}

TEST(DatasetBadInput, MissingDirectory) {
  ExpectError(Dataset::Open(::testing::TempDir() + "/no_such_dataset").status(),
              absl::StatusCode::kNotFound, "no data set directory");
}

TEST(DatasetBadInput, MissingMetaYamlIsAnIncompleteDataSet) {
  const std::string dir = WriteSmallDataset("no_meta");
  fs::remove(dir + "/meta.yaml");
  ExpectError(Dataset::Open(dir).status(), absl::StatusCode::kFailedPrecondition, "no meta.yaml");
}

TEST(DatasetBadInput, CorruptMetaYaml) {
  const std::string dir = WriteSmallDataset("bad_meta");
  WriteText(dir + "/meta.yaml", "seed: [unclosed\n");
  ExpectError(Dataset::Open(dir).status(), absl::StatusCode::kInvalidArgument, "meta.yaml");
}

TEST(DatasetBadInput, MissingCalibration) {
  const std::string dir = WriteSmallDataset("no_rig");
  fs::remove(dir + "/calib/rig.yaml");
  ExpectError(Dataset::Open(dir).status(), absl::StatusCode::kNotFound, "rig.yaml");

  const std::string dir2 = WriteSmallDataset("no_ocam");
  fs::remove(dir2 + "/calib/left_calib_results.txt");
  const absl::Status st = Dataset::Open(dir2).status();
  EXPECT_FALSE(st.ok());
  EXPECT_NE(std::string(st.message()).find("left_calib_results.txt"), std::string::npos) << st;

  const std::string dir3 = WriteSmallDataset("bad_ocam");
  WriteText(dir3 + "/calib/front_calib_results.txt", "#polynomial\n5 -100 0\n");
  const absl::Status st3 = Dataset::Open(dir3).status();
  EXPECT_FALSE(st3.ok());
  EXPECT_NE(std::string(st3.message()).find("front_calib_results.txt"), std::string::npos) << st3;
}

TEST(DatasetBadInput, TruncatedImuCsv) {
  const std::string dir = WriteSmallDataset("trunc_imu");
  const std::string text = ReadText(dir + "/imu.csv");
  // Cut in the middle of a row (after its third field), as an interrupted copy leaves it.
  size_t cut = text.find('\n', text.size() / 2) + 1;
  for (int k = 0; k < 3; ++k) cut = text.find(',', cut) + 1;
  WriteText(dir + "/imu.csv", text.substr(0, cut));
  ExpectError(Dataset::Open(dir).status(), absl::StatusCode::kInvalidArgument, "imu.csv");

  WriteText(dir + "/imu.csv", "");  // truncated to nothing
  ExpectError(Dataset::Open(dir).status(), absl::StatusCode::kDataLoss, "imu.csv");

  fs::remove(dir + "/imu.csv");
  ExpectError(Dataset::Open(dir).status(), absl::StatusCode::kNotFound, "imu.csv");
}

TEST(DatasetBadInput, BadCsvRows) {
  const std::string dir = WriteSmallDataset("bad_rows");
  const std::string header = ReadText(dir + "/wheel.csv").substr(0, ReadText(dir + "/wheel.csv").find('\n') + 1);
  WriteText(dir + "/wheel.csv", header + "1000,1,1,1,1\n900,1,1,1,1\n");
  ExpectError(Dataset::Open(dir).status(), absl::StatusCode::kInvalidArgument, "timestamps must increase");
  WriteText(dir + "/wheel.csv", header + "1000,1,nan,1,1\n");
  ExpectError(Dataset::Open(dir).status(), absl::StatusCode::kInvalidArgument, "not a finite number");
}

TEST(DatasetBadInput, MismatchedCameraTimestamps) {
  // A camera lacking the last frame: caught at open.
  const std::string dir = WriteSmallDataset("cam_last");
  fs::remove(Png(dir, 3, kFrames - 1));
  ExpectError(Dataset::Open(dir).status(), absl::StatusCode::kDataLoss, "cam3 lacks frame");

  // A camera lacking a middle frame: the data set opens, that frame's image reports it.
  const std::string dir2 = WriteSmallDataset("cam_middle");
  fs::rename(Png(dir2, 1, 1), dir2 + "/cam1/" + std::to_string(FrameTime(1) + 1) + ".png");
  auto ds = Dataset::Open(dir2);
  ASSERT_TRUE(ds.ok()) << ds.status();
  ExpectError(ds->LoadImage(1, 1).status(), absl::StatusCode::kDataLoss, "unreadable image");
  EXPECT_TRUE(ds->LoadImage(1, 0).ok());
  // The frame's images as one: the missing camera's error, not three images.
  ExpectError(ds->LoadImages(1).status(), absl::StatusCode::kDataLoss, "unreadable image");

  // meta.yaml and cam0 disagree on the frame count.
  const std::string dir3 = WriteSmallDataset("count");
  fs::remove(Png(dir3, 0, 1));
  ExpectError(Dataset::Open(dir3).status(), absl::StatusCode::kDataLoss, "meta.yaml lists 3 frames");
}

TEST(DatasetBadInput, CorruptAndWrongSizePng) {
  const std::string dir = WriteSmallDataset("corrupt_png");
  const std::string bytes = ReadText(Png(dir, 2, 0));
  WriteText(Png(dir, 2, 0), bytes.substr(0, bytes.size() / 3));  // truncated PNG
  WriteText(Png(dir, 0, 1), "not a png at all");
  auto ds = Dataset::Open(dir);
  ASSERT_TRUE(ds.ok()) << ds.status();
  ExpectError(ds->LoadImage(0, 2).status(), absl::StatusCode::kDataLoss, Png(dir, 2, 0));
  ExpectError(ds->LoadImage(1, 0).status(), absl::StatusCode::kDataLoss, Png(dir, 0, 1));

  // An image of the wrong size for its calibration.
  const std::string dir2 = WriteSmallDataset("wrong_size");
  const cv::Mat small(10, 10, CV_8UC3, cv::Scalar(0, 0, 0));
  ASSERT_TRUE(fs::exists(Png(dir2, 1, 2)));
  {
    std::vector<uchar> png;
    ASSERT_TRUE(cv::imencode(".png", small, png));
    WriteText(Png(dir2, 1, 2), std::string(png.begin(), png.end()));
  }
  auto ds2 = Dataset::Open(dir2);
  ASSERT_TRUE(ds2.ok()) << ds2.status();
  ExpectError(ds2->LoadImage(2, 1).status(), absl::StatusCode::kDataLoss, "10x10");
}

// The trajectory lookup the tools use to pair frames with poses: nearest in time on either
// side, nothing beyond the gap.
TEST(NearestPose, PicksTheClosestSampleWithinTheGap) {
  std::vector<StampedPose> poses(3);
  for (int i = 0; i < 3; ++i) poses[i].timestamp_ns = 1'000'000'000LL * (i + 1);  // 1, 2, 3 s
  EXPECT_EQ(NearestPose(poses, 1'400'000'000LL, 500'000'000LL), &poses[0]);
  EXPECT_EQ(NearestPose(poses, 1'600'000'000LL, 500'000'000LL), &poses[1]);
  EXPECT_EQ(NearestPose(poses, 3'000'000'000LL, 0), &poses[2]);
  EXPECT_EQ(NearestPose(poses, 500'000'000LL, 600'000'000LL), &poses[0]);  // before the first
  EXPECT_EQ(NearestPose(poses, 3'700'000'000LL, 600'000'000LL), nullptr);  // 0.7 s after the last
  EXPECT_EQ(NearestPose(poses, 2'500'000'000LL, 400'000'000LL), nullptr);  // 0.5 s from both
  EXPECT_EQ(NearestPose({}, 0, 1'000'000'000LL), nullptr);
}

}  // namespace
}  // namespace lessmap
