#include "tests/sim/floor_world.h"

#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/sim/route.h"
#include "tests/sim/world_gen.h"

namespace lessmap::sim {
namespace {

using Eigen::Vector2d;
using Polygon = std::vector<Vector2d>;

constexpr double kMpp = 0.02;

// Paints the pixels of a top-down image whose centres lie inside a W polygon.
void Paint(cv::Mat* img, const Polygon& poly, const cv::Scalar& bgr, double mpp) {
  for (int r = 0; r < img->rows; ++r)
    for (int c = 0; c < img->cols; ++c)
      if (PointInPolygon(poly, Vector2d((c + 0.5) * mpp, (img->rows - r - 0.5) * mpp)))
        img->at<cv::Vec3b>(r, c) = cv::Vec3b(bgr[0], bgr[1], bgr[2]);
}

double MaxDistance(const Polygon& from, const Polygon& to) {
  double d = 0;
  for (const auto& p : from) d = std::max(d, DistanceToPolygonBoundary(to, p));
  return d;
}

TEST(FloorWorldTest, RecoversPaintPolygonsWithinTwoCentimetres) {
  cv::Mat img(300, 500, CV_8UC3, cv::Scalar(75, 78, 80));
  const Polygon stripe = {{2.0, 1.0}, {2.15, 1.0}, {2.15, 5.5}, {2.0, 5.5}};
  Polygon arrow;
  const Eigen::Rotation2Dd r(0.3);
  for (const auto& q : ArrowPolygon(ArrowShape::kLeft, 0.18)) arrow.push_back(Vector2d(5, 1.5) + r * q);
  Paint(&img, stripe, cv::Scalar(232, 232, 230), kMpp);
  Paint(&img, arrow, cv::Scalar(40, 190, 220), kMpp);
  const std::string path = ::testing::TempDir() + "/floor_test.png";
  ASSERT_TRUE(cv::imwrite(path, img));

  auto w = WorldFromFloorImage(path, kMpp, 3);
  ASSERT_TRUE(w.ok()) << w.status();
  EXPECT_TRUE(w->bounds.isApprox(Eigen::AlignedBox2d(Vector2d(0, 0), Vector2d(10, 6))));
  ASSERT_EQ(w->markings.size(), 2u);
  const Marking* white = nullptr;
  const Marking* yellow = nullptr;
  for (const auto& m : w->markings) (m.colour == Label::kWhitePaint ? white : yellow) = &m;
  ASSERT_TRUE(white && yellow);
  EXPECT_EQ(white->type, MarkingType::kSlotLine);
  EXPECT_GT(SignedArea(white->polygon), 0.0);
  EXPECT_GT(SignedArea(yellow->polygon), 0.0);
  // Both ways: recovered vertices near the true outline and true vertices near the recovered.
  EXPECT_LT(MaxDistance(white->polygon, stripe), 0.02);
  EXPECT_LT(MaxDistance(stripe, white->polygon), 0.02);
  EXPECT_LT(MaxDistance(yellow->polygon, arrow), 0.02);
  EXPECT_LT(MaxDistance(arrow, yellow->polygon), 0.02);
  // Areas agree to the half-pixel band along the outline that pixel quantization allows.
  auto perimeter = [](const Polygon& p) {
    double l = 0;
    for (size_t i = 0; i < p.size(); ++i) l += (p[(i + 1) % p.size()] - p[i]).norm();
    return l;
  };
  EXPECT_NEAR(SignedArea(white->polygon), SignedArea(stripe), perimeter(stripe) * kMpp / 2);
  EXPECT_NEAR(SignedArea(yellow->polygon), SignedArea(arrow), perimeter(arrow) * kMpp / 2);
  // The raster uses the recovered paint.
  ASSERT_FALSE(w->labels.empty());
  const int c = static_cast<int>(2.07 / kMpp), row = static_cast<int>(3.0 / kMpp);
  EXPECT_EQ(w->labels.at<uint8_t>(row, c), static_cast<uint8_t>(Label::kWhitePaint));
}

TEST(FloorWorldTest, RegionsWithHolesBecomeSimplePieces) {
  cv::Mat img(200, 250, CV_8UC3, cv::Scalar(140, 140, 140));
  // A painted box outline (a slot drawn all round): one region with a hole.
  const Polygon outer = {{1, 1}, {4, 1}, {4, 3}, {1, 3}};
  const Polygon inner = {{1.15, 1.15}, {3.85, 1.15}, {3.85, 2.85}, {1.15, 2.85}};
  Paint(&img, outer, cv::Scalar(235, 235, 235), kMpp);
  Paint(&img, inner, cv::Scalar(140, 140, 140), kMpp);
  auto w = WorldFromFloorMat(img, kMpp, 1);
  ASSERT_TRUE(w.ok()) << w.status();
  ASSERT_GE(w->markings.size(), 2u);
  double area = 0;
  for (const auto& m : w->markings) {
    area += SignedArea(m.polygon);
    // No piece covers the unpainted middle.
    EXPECT_FALSE(PointInPolygon(m.polygon, Vector2d(2.5, 2.0)));
  }
  const double truth = SignedArea(outer) - SignedArea(inner);
  EXPECT_NEAR(area, truth, 0.04 * truth);
}

TEST(FloorWorldTest, RejectsBadInput) {
  const std::string missing = ::testing::TempDir() + "/no_such_floor.png";
  auto a = WorldFromFloorImage(missing, kMpp, 1);
  EXPECT_EQ(a.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(a.status().message().find(missing), std::string::npos);
  const std::string junk = ::testing::TempDir() + "/junk_floor.png";
  std::ofstream(junk) << "not a png";
  auto b = WorldFromFloorImage(junk, kMpp, 1);
  EXPECT_EQ(b.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(b.status().message().find(junk), std::string::npos);
  for (double mpp : {0.0, -0.02, std::nan("")}) {
    auto c = WorldFromFloorImage(junk, mpp, 1);
    EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(c.status().message().find("metres per pixel must be positive"), std::string::npos);
  }
}

TEST(FloorWorldTest, FindsARingAisleAroundASlotRow) {
  const double mpp = 0.05;
  cv::Mat img(480, 960, CV_8UC3, cv::Scalar(70, 72, 74));  // 48 m x 24 m
  for (int k = 0; k <= 11; ++k) {
    const double x = 10 + 2.5 * k;
    Paint(&img, {{x, 9.5}, {x + 0.15, 9.5}, {x + 0.15, 14.7}, {x, 14.7}},
          cv::Scalar(230, 230, 230), mpp);
  }
  Paint(&img, {{10, 14.7}, {37.65, 14.7}, {37.65, 14.85}, {10, 14.85}},
        cv::Scalar(230, 230, 230), mpp);
  auto w = WorldFromFloorMat(img, mpp, 2);
  ASSERT_TRUE(w.ok()) << w.status();
  EXPECT_EQ(w->markings.size(), 1u);  // the comb of slot lines is one paint region
  ASSERT_FALSE(w->aisles.empty());
  // Aisle centre lines keep clear of the slot row block.
  const Eigen::AlignedBox2d block(Vector2d(10, 9.5), Vector2d(37.65, 14.85));
  for (const auto& a : w->aisles)
    for (const auto& p : a) EXPECT_GT(block.exteriorDistance(p), 1.2) << p.transpose();
  // The ring is a loop a route can drive around, repeatedly.
  RouteOptions ro;
  ro.length_m = 150;
  auto tr = PlanRoute(*w, ro);
  ASSERT_TRUE(tr.ok()) << tr.status();
  EXPECT_GE(tr->length_m(), 150.0);
  for (const auto& s : tr->states())
    EXPECT_GT(block.exteriorDistance(s.world_from_body.translation().head<2>()), 1.0);
}

}  // namespace
}  // namespace lessmap::sim
