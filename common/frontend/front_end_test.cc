#include "common/frontend/front_end.h"

#include <filesystem>
#include <cstdio>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "common/frontend/test_scene.h"

namespace lessmap {
namespace {

using testing::ParkingStripes;
using testing::TestStripe;

// The stripes' true edges as segments with outward normals.
struct Edge {
  Eigen::Vector2d a, b, n;
};
std::vector<Edge> TrueEdges(const std::vector<TestStripe>& stripes) {
  std::vector<Edge> e;
  for (const TestStripe& s : stripes) {
    const Eigen::Vector2d c = s.centre, h = s.half;
    e.push_back({c + Eigen::Vector2d(-h.x(), -h.y()), c + Eigen::Vector2d(h.x(), -h.y()), {0, -1}});
    e.push_back({c + Eigen::Vector2d(-h.x(), h.y()), c + Eigen::Vector2d(h.x(), h.y()), {0, 1}});
    e.push_back({c + Eigen::Vector2d(-h.x(), -h.y()), c + Eigen::Vector2d(-h.x(), h.y()), {-1, 0}});
    e.push_back({c + Eigen::Vector2d(h.x(), -h.y()), c + Eigen::Vector2d(h.x(), h.y()), {1, 0}});
  }
  return e;
}
double SegDist(const Eigen::Vector2d& p, const Edge& e) {
  const Eigen::Vector2d d = e.b - e.a;
  const double s = std::clamp((p - e.a).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (e.a + s * d - p).norm();
}

// Fraction of line length within `tol` of a true edge with the same normal.
double Precision(const FrameFeatures& f, const std::vector<Edge>& edges, double tol) {
  double good = 0.0, total = 0.0;
  for (const LineFeature& l : f.lines) {
    for (int k = 0; k < 50; ++k) {
      const Eigen::Vector2d q = l.p0 + (k + 0.5) / 50.0 * (l.p1 - l.p0);
      total += l.Length() / 50;
      for (const Edge& e : edges)
        if (SegDist(q, e) < tol && e.n.dot(l.normal) > 0.9) {
          good += l.Length() / 50;
          break;
        }
    }
  }
  return total > 0 ? good / total : 0.0;
}

class FrontEndTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    rig_ = new Rig(testing::MakeTestRig());
    images_ = new std::vector<cv::Mat>;
    labels_ = new std::vector<cv::Mat>;
    const auto stripes = ParkingStripes();
    const auto texture = testing::ParkingTexture(stripes);
    const auto label_texture = [&](const Eigen::Vector2d& p) {
      const cv::Vec3b c = texture(p);
      const uint8_t v = c[0] > 150 ? 2 : (c[2] > 150 ? 3 : 1);
      return cv::Vec3b(v, v, v);
    };
    for (size_t i = 0; i < rig_->cameras.size(); ++i) {
      images_->push_back(testing::RenderCamera(rig_->cameras[i], texture, 2.0, i + 1));
      cv::Mat l;
      cv::extractChannel(testing::RenderCamera(rig_->cameras[i], label_texture, 0.0), l, 0);
      labels_->push_back(l);
    }
  }
  static void TearDownTestSuite() {
    delete rig_;
    delete images_;
    delete labels_;
  }
  static Rig* rig_;
  static std::vector<cv::Mat>* images_;
  static std::vector<cv::Mat>* labels_;
};
Rig* FrontEndTest::rig_ = nullptr;
std::vector<cv::Mat>* FrontEndTest::images_ = nullptr;
std::vector<cv::Mat>* FrontEndTest::labels_ = nullptr;

TEST_F(FrontEndTest, ClassicalSegmenterFindsStripeEdgesFromPixels) {
  // Known cells down to confidence 0.3 so the side cameras' view reaches y = 4 m, where the
  // checks below look for both edges of a slot line over more than 1 m.
  FrontEndOptions options;
  options.stitch.min_confidence = 0.3;
  auto fe = FrontEnd::Create(*rig_, options, CreateClassicalSegmenter({}));
  ASSERT_TRUE(fe.ok()) << fe.status();
  auto f = fe->Process(*images_, 42);
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->timestamp_ns, 42);
  const auto edges = TrueEdges(ParkingStripes());
  EXPECT_GT(f->lines.size(), 10u);
  EXPECT_GT(Precision(*f, edges, 0.03), 0.95);
  // The yellow lane line's two long edges come out yellow, slot lines white.
  int yellow = 0;
  for (const LineFeature& l : f->lines) {
    const bool on_lane = std::abs(l.Midpoint().y() - 0.96) < 0.1 && l.Midpoint().x() > 4.9;
    if (on_lane) {
      EXPECT_EQ(l.label, Label::kYellowPaint);
      ++yellow;
    } else {
      EXPECT_EQ(l.label, Label::kWhitePaint);
    }
  }
  EXPECT_GE(yellow, 2);
  // Both long edges of the slot line at x = 0, y in [2.5, 7.5] (beside the car) are found.
  int found = 0;
  for (const LineFeature& l : f->lines)
    if (std::abs(l.Midpoint().x()) < 0.12 && l.Midpoint().y() > 2.5 && l.Length() > 1.0) ++found;
  EXPECT_EQ(found, 2);
  // The front end exposes the stitched images.
  EXPECT_EQ(fe->last_bev_label().size(), fe->last_bev_bgr().size());
  EXPECT_EQ(fe->last_bev_label().rows, fe->grid().rows());
}

TEST_F(FrontEndTest, LabelMaskSegmenterReadsShippedMasks) {
  const auto dir = std::filesystem::temp_directory_path() / "lessmap_front_end_test_labels";
  for (size_t i = 0; i < labels_->size(); ++i) {
    std::filesystem::create_directories(dir / ("cam" + std::to_string(i)));
    ASSERT_TRUE(cv::imwrite((dir / ("cam" + std::to_string(i)) / "1000_label.png").string(), (*labels_)[i]));
  }
  auto fe = FrontEnd::Create(*rig_, {}, CreateLabelMaskSegmenter(dir.string()));
  ASSERT_TRUE(fe.ok()) << fe.status();
  auto f = fe->Process(*images_, 1000);
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_GT(f->lines.size(), 10u);
  EXPECT_GT(Precision(*f, TrueEdges(ParkingStripes()), 0.03), 0.95);
  // A frame without masks is an error naming the file.
  auto missing = fe->Process(*images_, 2000);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("2000_label.png"), std::string::npos);
  std::filesystem::remove_all(dir);
}

// Mean distance from the line samples to the nearest true edge with the same normal.
double MeanEdgeDistance(const FrameFeatures& f, const std::vector<Edge>& edges) {
  double sum = 0.0;
  int n = 0;
  for (const LineFeature& l : f.lines)
    for (int k = 0; k < 20; ++k) {
      const Eigen::Vector2d q = l.p0 + (k + 0.5) / 20.0 * (l.p1 - l.p0);
      double best = 1.0;
      for (const Edge& e : edges)
        if (e.n.dot(l.normal) > 0.9) best = std::min(best, SegDist(q, e));
      sum += best;
      ++n;
    }
  return n > 0 ? sum / n : 1.0;
}

TEST_F(FrontEndTest, BodyAttitudeProjectsOntoTheTiltedGround) {
  // The body pitched nose-down by 1 deg and rolled left side down by 0.8 deg (rotated about
  // its origin on the ground): the cameras see the ground through the tilted body. With the
  // attitude the front end finds the stripes where they are; with the level body, or with
  // the attitude's sign flipped, lines of the far ground miss by several centimetres.
  const double pitch = 1.0 * M_PI / 180, roll = -0.8 * M_PI / 180;
  Eigen::Isometry3d level_from_body = Eigen::Isometry3d::Identity();
  level_from_body.linear() = (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                 .toRotationMatrix();
  const auto texture = testing::ParkingTexture(ParkingStripes());
  std::vector<cv::Mat> images;
  for (size_t i = 0; i < rig_->cameras.size(); ++i) {
    CameraInfo tilted = rig_->cameras[i];
    tilted.body_from_camera = level_from_body * tilted.body_from_camera;
    images.push_back(testing::RenderCamera(tilted, texture, 2.0, i + 11));
  }
  FrontEndOptions options;
  options.stitch.min_confidence = 0.3;
  auto fe = FrontEnd::Create(*rig_, options, CreateClassicalSegmenter({}));
  ASSERT_TRUE(fe.ok()) << fe.status();
  const auto edges = TrueEdges(ParkingStripes());
  BodyAttitude attitude;
  attitude.pitch_rad = pitch;
  attitude.roll_rad = roll;
  auto with = fe->Process(images, 1, attitude);
  auto level = fe->Process(images, 2, BodyAttitude());
  BodyAttitude flipped;
  flipped.pitch_rad = -pitch;
  flipped.roll_rad = -roll;
  auto wrong = fe->Process(images, 3, flipped);
  ASSERT_TRUE(with.ok() && level.ok() && wrong.ok());
  EXPECT_EQ(fe->last_attitude().pitch_rad, -pitch);
  const double p_with = Precision(*with, edges, 0.03), p_level = Precision(*level, edges, 0.03);
  const double p_wrong = Precision(*wrong, edges, 0.03);
  const double d_with = MeanEdgeDistance(*with, edges), d_level = MeanEdgeDistance(*level, edges);
  const double d_wrong = MeanEdgeDistance(*wrong, edges);
  std::printf("precision with attitude %.3f, level %.3f, flipped %.3f; mean distance %.4f, %.4f, %.4f m\n",
              p_with, p_level, p_wrong, d_with, d_level, d_wrong);
  EXPECT_GT(p_with, 0.95);
  EXPECT_LT(p_level, p_with - 0.1);
  EXPECT_LT(p_wrong, p_level);
  EXPECT_LT(d_with, 0.5 * d_level);
  // Without IMU samples Process() keeps the level body.
  auto plain = fe->Process(images, 4);
  ASSERT_TRUE(plain.ok());
  EXPECT_TRUE(fe->last_attitude().IsLevel());
  EXPECT_EQ(plain->lines.size(), level->lines.size());
}

TEST_F(FrontEndTest, RejectsWrongImageCountAndSize) {
  auto fe = FrontEnd::Create(*rig_, {}, CreateClassicalSegmenter({}));
  ASSERT_TRUE(fe.ok());
  std::vector<cv::Mat> three(images_->begin(), images_->begin() + 3);
  EXPECT_FALSE(fe->Process(three, 0).ok());
  std::vector<cv::Mat> small = *images_;
  small[2] = cv::Mat(240, 320, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_FALSE(fe->Process(small, 0).ok());
}

TEST(SegmenterFactoryTest, DnnErrorsNameTheModelPath) {
  SegmenterOptions o;
  o.name = "dnn";
  o.dnn.model_path = "/nonexistent/model.onnx";
  auto s = CreateSegmenter(o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("/nonexistent/model.onnx"), std::string::npos);
  const auto bad = std::filesystem::temp_directory_path() / "lessmap_bad_model.onnx";
  std::ofstream(bad) << "this is not an onnx file";
  o.dnn.model_path = bad.string();
  s = CreateSegmenter(o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find(bad.string()), std::string::npos);
  std::filesystem::remove(bad);
  o.name = "nosuch";
  EXPECT_FALSE(CreateSegmenter(o).ok());
  o.name = "classical";
  EXPECT_TRUE(CreateSegmenter(o).ok());
}

}  // namespace
}  // namespace lessmap
