#include <cstdint>
#include <memory>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "common/frontend/segmenter.h"
#include "common/geometry/features.h"

namespace lessmap {
namespace {

// A bird's-eye grid image (2.5 cm cells) of noisy grey ground with one 12 cm stripe down the
// middle, and the segmenter prepared for it (every cell known).
class ClassicalSegmenterTest : public ::testing::Test {
 protected:
  static constexpr int kRows = 160, kCols = 160, kStripeCol0 = 78, kStripeCols = 5;

  cv::Mat Scene(const cv::Vec3b& ground, const cv::Vec3b& paint) const {
    cv::Mat bgr(kRows, kCols, CV_8UC3, cv::Scalar(ground[0], ground[1], ground[2]));
    bgr.colRange(kStripeCol0, kStripeCol0 + kStripeCols).setTo(cv::Scalar(paint[0], paint[1], paint[2]));
    cv::Mat noise(bgr.size(), CV_16SC3);
    cv::RNG rng(7);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, 4.0);
    cv::Mat out;
    bgr.convertTo(out, CV_16SC3);
    out += noise;
    out.convertTo(out, CV_8UC3);
    return out;
  }
  cv::Mat Segment(const cv::Mat& bgr, const ClassicalSegmenterOptions& options = {}) const {
    std::unique_ptr<Segmenter> s = CreateClassicalSegmenter(options);
    SegmenterContext ctx;
    ctx.cell_m = 0.025;
    ctx.known_mask = cv::Mat(bgr.size(), CV_8U, cv::Scalar(255));
    EXPECT_TRUE(s->Prepare(ctx).ok());
    auto label = s->Segment(bgr, kBirdsEyeComposite);
    EXPECT_TRUE(label.ok());
    return label.ok() ? *label : cv::Mat();
  }
  // Fraction of the stripe's cells (and of the ground's) with `value`, away from the borders.
  static double StripeFraction(const cv::Mat& label, Label value) {
    const cv::Mat inner = label(cv::Rect(kStripeCol0, 20, kStripeCols, kRows - 40));
    return cv::countNonZero(inner == static_cast<uint8_t>(value)) / static_cast<double>(inner.total());
  }
  static double GroundFraction(const cv::Mat& label, Label value) {
    const cv::Mat left = label(cv::Rect(20, 20, kStripeCol0 - 30, kRows - 40));
    return cv::countNonZero(left == static_cast<uint8_t>(value)) / static_cast<double>(left.total());
  }
};

TEST_F(ClassicalSegmenterTest, BrightStripeIsWhitePaint) {
  const cv::Mat label = Segment(Scene({60, 60, 60}, {150, 150, 150}));
  EXPECT_GT(StripeFraction(label, Label::kWhitePaint), 0.95);
  EXPECT_LT(GroundFraction(label, Label::kWhitePaint) + GroundFraction(label, Label::kYellowPaint), 0.01);
}

TEST_F(ClassicalSegmenterTest, YellowStripeAsBrightAsTheGroundIsFoundByItsColour) {
  // Under a garage's light pool: the ground is as bright in (R + G) / 2 as the yellow paint,
  // so only the missing blue tells them apart.
  const cv::Vec3b ground(190, 190, 190), yellow(60, 185, 195);  // BGR; (R + G) / 2 = 190
  const cv::Mat label = Segment(Scene(ground, yellow));
  EXPECT_GT(StripeFraction(label, Label::kYellowPaint), 0.95);
  EXPECT_LT(GroundFraction(label, Label::kYellowPaint) + GroundFraction(label, Label::kWhitePaint), 0.01);
  // Without the colour test the stripe is lost.
  ClassicalSegmenterOptions brightness_only;
  brightness_only.min_yellow_contrast = 0.0;
  const cv::Mat grey_only = Segment(Scene(ground, yellow), brightness_only);
  EXPECT_LT(StripeFraction(grey_only, Label::kYellowPaint) + StripeFraction(grey_only, Label::kWhitePaint), 0.05);
}

TEST_F(ClassicalSegmenterTest, DarkBrownStainIsNotYellowPaint) {
  // Brown lacks blue too, but a stain darkens the ground: not paint.
  const cv::Mat label = Segment(Scene({120, 120, 120}, {15, 60, 90}));  // yellowness 0.5, brightness 0.62
  EXPECT_LT(StripeFraction(label, Label::kYellowPaint) + StripeFraction(label, Label::kWhitePaint), 0.02);
  // It is the brightness floor that rejects it.
  ClassicalSegmenterOptions no_floor;
  no_floor.min_yellow_brightness = 0.0;
  EXPECT_GT(StripeFraction(Segment(Scene({120, 120, 120}, {15, 60, 90}), no_floor), Label::kYellowPaint), 0.9);
}

}  // namespace
}  // namespace lessmap
