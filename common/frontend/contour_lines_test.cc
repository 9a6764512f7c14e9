#include "common/frontend/contour_lines.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace lessmap {
namespace {

Eigen::Vector2d Rot(const Eigen::Vector2d& p, double yaw) {
  return Eigen::Rotation2Dd(yaw) * p;
}

class ContourLinesTest : public ::testing::Test {
 protected:
  ContourLinesTest() : grid_(BevGridOptions{}) {
    label_ = cv::Mat(grid_.rows(), grid_.cols(), CV_8U, cv::Scalar(uint8_t(Label::kGround)));
    conf_ = cv::Mat(grid_.rows(), grid_.cols(), CV_32F, cv::Scalar(0.9f));
  }
  // Fills a body-frame polygon with `value`: a cell is inside when its centre is.
  void Fill(const std::vector<Eigen::Vector2d>& poly, Label value) {
    for (int r = 0; r < label_.rows; ++r)
      for (int c = 0; c < label_.cols; ++c) {
        const Eigen::Vector2d p = grid_.CellToBody(c, r);
        bool inside = false;
        for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++)
          if ((poly[i].y() > p.y()) != (poly[j].y() > p.y()) &&
              p.x() < (poly[j].x() - poly[i].x()) * (p.y() - poly[i].y()) / (poly[j].y() - poly[i].y()) + poly[i].x())
            inside = !inside;
        if (inside) label_.at<uint8_t>(r, c) = static_cast<uint8_t>(value);
      }
  }
  std::vector<Eigen::Vector2d> Rect(const Eigen::Vector2d& centre, double len, double width, double yaw) {
    std::vector<Eigen::Vector2d> out;
    for (const auto& c : {Eigen::Vector2d(-len / 2, -width / 2), Eigen::Vector2d(len / 2, -width / 2),
                          Eigen::Vector2d(len / 2, width / 2), Eigen::Vector2d(-len / 2, width / 2)})
      out.push_back(centre + Rot(c, yaw));
    return out;
  }
  FrameFeatures Run() { return ContourLineExtractor().Extract(label_, conf_, grid_); }

  BevGrid grid_;
  cv::Mat label_, conf_;
};

// Distance of p from segment a-b.
double SegDist(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d d = b - a;
  const double s = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (a + s * d - p).norm();
}

TEST_F(ContourLinesTest, RectangleNormalsPointOutward) {
  const Eigen::Vector2d centre(5.0, 3.0);
  const auto rect = Rect(centre, 2.0, 1.0, 0.35);
  Fill(rect, Label::kWhitePaint);
  const FrameFeatures f = Run();
  ASSERT_EQ(f.lines.size(), 4u);
  int outward = 0;
  for (const ContourPoint& p : f.points) outward += p.normal.dot(p.position - centre) > 0.0;
  EXPECT_EQ(outward, static_cast<int>(f.points.size()));
  EXPECT_GT(f.points.size(), 200u);
  for (const LineFeature& l : f.lines) {
    EXPECT_GT(l.normal.dot(l.Midpoint() - centre), 0.0);
    // Each line lies on one rectangle side, its normal is that side's outward normal.
    double best = 1e9;
    Eigen::Vector2d side_normal = Eigen::Vector2d::Zero();
    for (int i = 0; i < 4; ++i) {
      const double d = SegDist(l.Midpoint(), rect[i], rect[(i + 1) % 4]);
      if (d < best) {
        best = d;
        const Eigen::Vector2d t = (rect[(i + 1) % 4] - rect[i]).normalized();
        side_normal = Eigen::Vector2d(t.y(), -t.x());  // CCW rectangle: outward is right
      }
    }
    EXPECT_LT(best, 0.015);
    EXPECT_GT(l.normal.dot(side_normal), std::cos(0.03));
    EXPECT_LT(l.fit_rms, 0.01);
    EXPECT_EQ(l.label, Label::kWhitePaint);
  }
}

TEST_F(ContourLinesTest, StripeEdgesKeptApartByNormals) {
  const Eigen::Vector2d centre(6.0, -2.0);
  const double yaw = 0.2;
  Fill(Rect(centre, 4.0, 0.15, yaw), Label::kYellowPaint);
  const FrameFeatures f = Run();
  // The 15 cm ends are too short for a line: two long edges remain.
  ASSERT_EQ(f.lines.size(), 2u);
  const LineFeature& a = f.lines[0];
  const LineFeature& b = f.lines[1];
  EXPECT_LT(a.normal.dot(b.normal), -0.999);
  EXPECT_NEAR(std::abs(a.SignedDistance(b.Midpoint())), 0.15, 0.02);
  const Eigen::Vector2d across = Rot(Eigen::Vector2d(0, 1), yaw);
  for (const LineFeature& l : f.lines) {
    EXPECT_GT(l.normal.dot(l.Midpoint() - centre), 0.0);  // away from the stripe's axis
    EXPECT_GT(std::abs(l.normal.dot(across)), 0.999);
    EXPECT_NEAR(l.Length(), 4.0, 0.15);
    EXPECT_EQ(l.label, Label::kYellowPaint);
  }
  // Every point belongs to the line on its own side.
  for (const ContourPoint& p : f.points)
    EXPECT_GT(p.normal.dot(f.lines[p.line_id].normal), 0.9);
}

TEST_F(ContourLinesTest, USlotSplitsAtCorners) {
  const double w = 0.15, depth = 5.0, breadth = 2.5, yaw = 0.17;
  const Eigen::Vector2d origin(1.5, 1.5);
  const std::vector<Eigen::Vector2d> local = {{0, 0}, {depth, 0}, {depth, breadth}, {0, breadth},
                                              {0, breadth - w}, {depth - w, breadth - w},
                                              {depth - w, w}, {0, w}};
  std::vector<Eigen::Vector2d> poly;
  for (const auto& p : local) poly.push_back(origin + Rot(p, yaw));
  Fill(poly, Label::kWhitePaint);
  const FrameFeatures f = Run();
  // Eight sides; the two 15 cm arm ends are too short, so six lines, one per long side.
  ASSERT_EQ(f.lines.size(), 6u);
  std::vector<int> hits(poly.size(), 0);
  for (const LineFeature& l : f.lines) {
    for (size_t i = 0; i < poly.size(); ++i) {
      const Eigen::Vector2d a = poly[i], b = poly[(i + 1) % poly.size()];
      if (SegDist(l.Midpoint(), a, b) < 0.02 && std::abs(l.Direction().dot((b - a).normalized())) > 0.999) {
        ++hits[i];
        const Eigen::Vector2d t = (b - a).normalized();
        EXPECT_GT(l.normal.dot(Eigen::Vector2d(t.y(), -t.x())), 0.999);  // outward of CCW
        EXPECT_GT(l.Length(), (b - a).norm() - 0.2);
      }
    }
  }
  EXPECT_EQ(hits, (std::vector<int>{1, 1, 1, 0, 1, 1, 1, 0}));
}

TEST_F(ContourLinesTest, EdgesAtUnknownAndOccluderCellsAreArtificial) {
  // A wide bar cut by the field of view (unknown cells) on one end and by a car on the other.
  Fill(Rect({4.0, 0.0}, 3.0, 0.6, 0.0), Label::kWhitePaint);
  Fill(Rect({5.6, 0.0}, 1.0, 3.0, 0.0), Label::kInvalid);  // covers x > 5.1
  Fill(Rect({2.4, 0.0}, 1.0, 3.0, 0.0), Label::kOther);    // covers x < 2.9
  const FrameFeatures f = Run();
  // Only the two long sides remain; no line along the cuts (normals along +-x).
  ASSERT_EQ(f.lines.size(), 2u);
  for (const LineFeature& l : f.lines) EXPECT_GT(std::abs(l.normal.y()), 0.999);
  for (const ContourPoint& p : f.points) {
    EXPECT_GT(p.position.x(), 2.9 + 0.04);
    EXPECT_LT(p.position.x(), 5.1 - 0.04);
  }
}

TEST_F(ContourLinesTest, SmallAndUnconfidentContoursDropped) {
  Fill(Rect({3.0, 3.0}, 0.08, 0.08, 0.0), Label::kWhitePaint);  // 64 cm^2 < 100 cm^2
  Fill(Rect({6.0, 3.0}, 2.0, 0.5, 0.0), Label::kWhitePaint);
  conf_(cv::Rect(0, 0, grid_.cols() / 2, grid_.rows() / 2)).setTo(0.1f);  // front left
  EXPECT_TRUE(Run().lines.empty());
}

}  // namespace
}  // namespace lessmap
