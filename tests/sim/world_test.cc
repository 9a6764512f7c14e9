#include "tests/sim/world.h"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "tests/sim/world_gen.h"

namespace lessmap::sim {
namespace {

using Eigen::Vector2d;

Eigen::Vector2d PixelCentre(const World& w, int col, int row) {
  return w.raster_origin + Vector2d(col + 0.5, row + 0.5) * w.raster_mpp;
}

TEST(RasterizeWorldTest, LabelsMatchPolygonMembership) {
  WorldOptions opt;
  opt.seed = 11;
  opt.slot_rows = 2;
  opt.slots_per_row = 8;
  auto world = GenerateWorld(opt);
  ASSERT_TRUE(world.ok()) << world.status();
  const World& w = *world;
  ASSERT_EQ(w.albedo.type(), CV_8UC3);
  ASSERT_EQ(w.labels.type(), CV_8U);
  ASSERT_EQ(w.albedo.size(), w.labels.size());

  // Bounding boxes let the sampler skip most markings per point.
  std::vector<Eigen::AlignedBox2d> boxes;
  for (const auto& m : w.markings) {
    Eigen::AlignedBox2d b;
    for (const auto& p : m.polygon) b.extend(p);
    boxes.push_back(b);
  }
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<int> col(0, w.labels.cols - 1), row(0, w.labels.rows - 1);
  int checked = 0, paint = 0, mismatches = 0;
  double paint_sum = 0, ground_sum = 0;
  int ground_n = 0;
  // Half the samples near markings (random points inside their boxes), half anywhere.
  for (int i = 0; i < 40000; ++i) {
    int c, r;
    if (i % 2 == 0) {
      c = col(rng), r = row(rng);
    } else {
      const auto& b = boxes[rng() % boxes.size()];
      const Vector2d p = b.min() + (b.max() - b.min()).cwiseProduct(
                                       Vector2d::Random().cwiseAbs());
      c = static_cast<int>((p.x() - w.raster_origin.x()) / w.raster_mpp);
      r = static_cast<int>((p.y() - w.raster_origin.y()) / w.raster_mpp);
      if (c < 0 || r < 0 || c >= w.labels.cols || r >= w.labels.rows) continue;
    }
    const Vector2d p = PixelCentre(w, c, r);
    Label expected = Label::kGround;
    bool near_edge = false;
    for (size_t k = 0; k < w.markings.size(); ++k) {
      if (boxes[k].exteriorDistance(p) > 2 * w.raster_mpp) continue;
      if (DistanceToPolygonBoundary(w.markings[k].polygon, p) < 1.0 * w.raster_mpp)
        near_edge = true;
      if (PointInPolygon(w.markings[k].polygon, p)) expected = w.markings[k].colour;
    }
    if (near_edge) continue;
    ++checked;
    const Label got = static_cast<Label>(w.labels.at<uint8_t>(r, c));
    if (got != expected) ++mismatches;
    const cv::Vec3b a = w.albedo.at<cv::Vec3b>(r, c);
    const double grey = (a[0] + a[1] + a[2]) / 3.0;
    if (expected == Label::kWhitePaint) {
      ++paint;
      paint_sum += grey;
    } else if (expected == Label::kGround) {
      ground_sum += grey;
      ++ground_n;
    }
  }
  ASSERT_GT(checked, 15000);
  ASSERT_GT(paint, 500);
  EXPECT_EQ(mismatches, 0);
  // Outdoor asphalt is dark, white paint bright (stains darken some of both).
  EXPECT_GT(paint_sum / paint, 180.0);
  EXPECT_LT(ground_sum / ground_n, 110.0);
}

World OneStripe(float wear) {
  World w;
  w.bounds = Eigen::AlignedBox2d(Vector2d(0, 0), Vector2d(6, 3));
  w.stain_density_per_100m2 = 0.0;
  Marking m;
  m.id = 4;
  m.type = MarkingType::kStopLine;
  m.colour = Label::kWhitePaint;
  m.polygon = {{1, 1}, {5, 1}, {5, 2}, {1, 2}};
  m.wear = wear;
  w.markings.push_back(m);
  return w;
}

TEST(RasterizeWorldTest, WornPaintErasedConsistentlyInLabelsAndAlbedo) {
  for (const float wear : {0.0f, 0.5f}) {
    World w = OneStripe(wear);
    ASSERT_TRUE(RasterizeWorld(&w, 5).ok());
    int inside = 0, painted = 0, bad_bright = 0, bad_dark = 0;
    for (int r = 0; r < w.labels.rows; ++r)
      for (int c = 0; c < w.labels.cols; ++c) {
        const Vector2d p = PixelCentre(w, c, r);
        if (!PointInPolygon(w.markings[0].polygon, p) ||
            DistanceToPolygonBoundary(w.markings[0].polygon, p) < 0.05)
          continue;
        ++inside;
        const bool lab = w.labels.at<uint8_t>(r, c) == static_cast<uint8_t>(Label::kWhitePaint);
        painted += lab;
        const cv::Vec3b a = w.albedo.at<cv::Vec3b>(r, c);
        const double grey = (a[0] + a[1] + a[2]) / 3.0;
        if (lab && grey < 140) ++bad_dark;
        if (!lab && grey > 140) ++bad_bright;
      }
    ASSERT_GT(inside, 5000);
    const double frac = static_cast<double>(painted) / inside;
    EXPECT_NEAR(frac, 1.0 - wear, 0.08) << "wear " << wear;
    EXPECT_EQ(bad_dark, 0);
    EXPECT_EQ(bad_bright, 0);
  }
}

// The paint's edge lies where the polygon says: across a stripe 10.3 px wide, set at a
// quarter-pixel offset and tilted, the paint's coverage integrates to its true width and the
// label covers the pixels whose centres are inside (OpenCV's anti-aliased fill, used before,
// painted this stripe 1.1 px too wide).
TEST(RasterizeWorldTest, PaintCoverageMatchesThePolygonsWidth) {
  World w;
  w.bounds = Eigen::AlignedBox2d(Vector2d(0, 0), Vector2d(6, 3));
  w.raster_mpp = 0.02;
  w.stain_density_per_100m2 = 0.0;
  Marking m;
  m.id = 1;
  m.colour = Label::kWhitePaint;
  const double width = 0.206;  // 10.3 px
  m.polygon = {{1.005, 1.0}, {5.005, 1.03}, {5.005, 1.03 + width}, {1.005, 1.0 + width}};
  w.markings.push_back(m);
  ASSERT_TRUE(RasterizeWorld(&w, 5).ok());
  World bare = w;
  bare.markings.clear();
  ASSERT_TRUE(RasterizeWorld(&bare, 5).ok());
  // Green channel: painted = ground + a * (K - X) with X = ground - 0.3 * mean(ground BGR)
  // (paint takes 30 % of the texture) and K constant per marking; K from the stripe's middle.
  auto x_of = [&](int r, int c) {
    const cv::Vec3b g = bare.albedo.at<cv::Vec3b>(r, c);
    return g[1] - 0.3 * (g[0] + g[1] + g[2]) / 3.0;
  };
  auto diff = [&](int r, int c) {
    return static_cast<double>(w.albedo.at<cv::Vec3b>(r, c)[1]) - bare.albedo.at<cv::Vec3b>(r, c)[1];
  };
  const int c_mid = static_cast<int>(3.0 / w.raster_mpp);
  std::vector<double> widths;
  for (int c = c_mid - 40; c <= c_mid + 40; c += 10) {
    const double y_low = 1.0 + 0.03 * (PixelCentre(w, c, 0).x() - 1.005) / 4.0;
    const int r_in = static_cast<int>((y_low + 0.5 * width) / w.raster_mpp);
    double k = 0.0;
    for (int r = r_in - 3; r <= r_in + 3; ++r) k += (diff(r, c) + x_of(r, c)) / 7.0;
    double covered = 0.0;
    int labelled = 0, centres_inside = 0;
    for (int r = r_in - 12; r <= r_in + 12; ++r) {
      covered += diff(r, c) / (k - x_of(r, c));
      labelled += w.labels.at<uint8_t>(r, c) == static_cast<uint8_t>(Label::kWhitePaint);
      centres_inside += PointInPolygon(w.markings[0].polygon, PixelCentre(w, c, r));
    }
    widths.push_back(covered * w.raster_mpp);
    EXPECT_NEAR(widths.back(), width, 0.006) << "column " << c;  // one textured pixel: 0.2 px
    EXPECT_EQ(labelled, centres_inside) << "column " << c;
  }
  std::nth_element(widths.begin(), widths.begin() + widths.size() / 2, widths.end());
  EXPECT_NEAR(widths[widths.size() / 2], width, 0.002);  // the old fill: 0.228 m
}

TEST(RasterizeWorldTest, StainsDarkenAlbedoButNeverLabels) {
  World w;
  w.bounds = Eigen::AlignedBox2d(Vector2d(0, 0), Vector2d(20, 20));
  w.stain_density_per_100m2 = 20.0;
  ASSERT_TRUE(RasterizeWorld(&w, 9).ok());
  EXPECT_EQ(cv::countNonZero(w.labels != static_cast<uint8_t>(Label::kGround)), 0);
  World clean = w;
  clean.stain_density_per_100m2 = 0.0;
  ASSERT_TRUE(RasterizeWorld(&clean, 9).ok());
  cv::Mat diff;
  cv::absdiff(w.albedo, clean.albedo, diff);
  cv::Mat grey;
  cv::cvtColor(diff, grey, cv::COLOR_BGR2GRAY);
  // Stains only darken, and cover a noticeable but partial area at this density.
  const double stained = cv::countNonZero(grey > 8) / static_cast<double>(grey.total());
  EXPECT_GT(stained, 0.05);
  EXPECT_LT(stained, 0.8);
  cv::Mat brighter = cv::Mat::zeros(grey.size(), CV_8U);
  cv::Mat wg, cg;
  cv::cvtColor(w.albedo, wg, cv::COLOR_BGR2GRAY);
  cv::cvtColor(clean.albedo, cg, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(cv::countNonZero(wg > cg + 1), 0);
}

TEST(RasterizeWorldTest, MoreStainsKeepEarlierOnes) {
  World a = OneStripe(0.f), b = OneStripe(0.f);
  a.stain_density_per_100m2 = 10;
  b.stain_density_per_100m2 = 40;
  ASSERT_TRUE(RasterizeWorld(&a, 2).ok());
  ASSERT_TRUE(RasterizeWorld(&b, 2).ok());
  cv::Mat ag, bg;
  cv::cvtColor(a.albedo, ag, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b.albedo, bg, cv::COLOR_BGR2GRAY);
  // Every pixel of the dirtier raster is at most as bright as the cleaner one.
  EXPECT_EQ(cv::countNonZero(bg > ag + 1), 0);
  EXPECT_GT(cv::countNonZero(bg + 3 < ag), 1000);
}

TEST(RasterizeWorldTest, RejectsBadInput) {
  World w = OneStripe(0.f);
  w.raster_mpp = 0.0;
  EXPECT_EQ(RasterizeWorld(&w, 1).code(), absl::StatusCode::kInvalidArgument);
  w.raster_mpp = 0.02;
  w.bounds = Eigen::AlignedBox2d();
  EXPECT_EQ(RasterizeWorld(&w, 1).code(), absl::StatusCode::kInvalidArgument);
  w.bounds = Eigen::AlignedBox2d(Vector2d(0, 0), Vector2d(1e4, 1e4));
  EXPECT_EQ(RasterizeWorld(&w, 1).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(RasterizeWorld(nullptr, 1).code(), absl::StatusCode::kInvalidArgument);
}

TEST(PolygonHelpersTest, Basics) {
  std::vector<Vector2d> sq = {{0, 0}, {0, 1}, {1, 1}, {1, 0}};  // clockwise
  EXPECT_DOUBLE_EQ(SignedArea(sq), -1.0);
  MakeCounterClockwise(&sq);
  EXPECT_DOUBLE_EQ(SignedArea(sq), 1.0);
  EXPECT_TRUE(PointInPolygon(sq, Vector2d(0.5, 0.5)));
  EXPECT_FALSE(PointInPolygon(sq, Vector2d(1.5, 0.5)));
  EXPECT_NEAR(DistanceToPolygonBoundary(sq, Vector2d(0.5, 0.4)), 0.4, 1e-12);
  std::vector<Vector2d> far = {{2, 2}, {3, 2}, {3, 3}, {2, 3}};
  std::vector<Vector2d> inner = {{0.2, 0.2}, {0.4, 0.2}, {0.4, 0.4}};
  std::vector<Vector2d> cross = {{0.5, -1}, {0.6, -1}, {0.6, 2}, {0.5, 2}};
  EXPECT_FALSE(PolygonsIntersect(sq, far));
  EXPECT_TRUE(PolygonsIntersect(sq, inner));
  EXPECT_TRUE(PolygonsIntersect(sq, cross));
  Occluder o;
  o.center = Vector2d(1, 2);
  o.yaw = M_PI / 2;
  o.half_extent = Vector2d(2, 1);
  const auto fp = OccluderFootprint(o);
  EXPECT_NEAR(SignedArea(fp), 8.0, 1e-9);
  EXPECT_TRUE(PointInPolygon(fp, Vector2d(1, 3.9)));
  EXPECT_FALSE(PointInPolygon(fp, Vector2d(2.1, 2)));
}

TEST(MarkingTypeTest, NamesRoundTrip) {
  for (int i = 0; i <= static_cast<int>(MarkingType::kSymbol); ++i) {
    MarkingType t;
    ASSERT_TRUE(MarkingTypeFromName(MarkingTypeName(static_cast<MarkingType>(i)), &t));
    EXPECT_EQ(static_cast<int>(t), i);
  }
  MarkingType t;
  EXPECT_FALSE(MarkingTypeFromName("banana", &t));
}

}  // namespace
}  // namespace lessmap::sim
