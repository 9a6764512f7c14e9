// Classical paint segmentation in the bird's-eye grid.
//
// Working in the grid rather than on the fisheye images has two reasons: only the pixels
// that land in the grid are processed (the speed budget), and every window has a fixed
// metric size, so one background window fits a 10 cm stripe next to the car and 6 m away.
//
// Steps: brightness g = (R + G) / 2 (white and yellow paint are both bright in it), a small
// box filter against noise, a local background by grey-level opening with a window wider than
// any paint stroke (computed at 1/4 resolution), paint where g exceeds the background both by
// a ratio (gain, vignetting and shadows multiply and cancel) and by an absolute margin (noise
// at night). Colour: the cell's colour is white-balanced by the frame's ground colour; yellow
// paint lacks blue. Occluders (cars in random colours, grey pillars, their shadows on the
// image) are large regions whose colour or brightness departs from the ground's: they become
// kOther.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "common/frontend/segmenter.h"
#include "common/geometry/features.h"

namespace lessmap {
namespace {

int OddCells(double metres, double cell_m, int min_cells = 1) {
  int n = static_cast<int>(std::lround(metres / cell_m));
  n = std::max(n, min_cells);
  return n | 1;
}

class ClassicalSegmenter : public Segmenter {
 public:
  explicit ClassicalSegmenter(const ClassicalSegmenterOptions& o) : o_(o) {}
  Space space() const override { return Space::kBirdsEye; }

  absl::Status Prepare(const SegmenterContext& context) override {
    ctx_ = context;
    if (ctx_.known_mask.empty()) return absl::InvalidArgumentError("classical segmenter: no grid");
    cv::bitwise_not(ctx_.known_mask, unknown_);
    return absl::OkStatus();
  }

  absl::StatusOr<cv::Mat> Segment(const cv::Mat& bgr, int /*camera_index*/) override {
    if (bgr.type() != CV_8UC3) return absl::InvalidArgumentError("classical segmenter: need BGR");
    if (ctx_.known_mask.empty()) {
      // Used without a grid (e.g. on a camera image): everything is known.
      ctx_.known_mask = cv::Mat(bgr.size(), CV_8U, cv::Scalar(255));
      unknown_ = cv::Mat::zeros(bgr.size(), CV_8U);
    }
    if (bgr.size() != ctx_.known_mask.size())
      return absl::InvalidArgumentError("classical segmenter: image does not match the grid");
    const double cell = ctx_.cell_m;

    // Brightness g = (R + G) / 2; a smoothed copy detects paint against noise, the raw one
    // places its edges.
    cv::transform(bgr, raw_, cv::Matx13f(0.f, 0.5f, 0.5f));
    const int k = OddCells(o_.smoothing_m, cell);
    if (k > 1) cv::blur(raw_, grey_, cv::Size(k, k));
    else raw_.copyTo(grey_);
    // Local paint level: the brightest cell within about one stroke width. An edge lies where
    // the brightness is halfway between background and paint, independent of blur.
    const int pk = OddCells(o_.stroke_window_m, cell, 3);
    cv::dilate(grey_, peak_, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(pk, pk)));

    // Local background: opening at quarter resolution; unknown cells must not pull the
    // minimum down, so they are set to white first (see the opening's support argument).
    grey_.copyTo(work_);
    work_.setTo(255, unknown_);
    constexpr int kDown = 4;
    cv::resize(work_, small_, cv::Size(), 1.0 / kDown, 1.0 / kDown, cv::INTER_AREA);
    const int w = OddCells(o_.background_window_m, cell * kDown, 3);
    const cv::Mat se = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(w, w));
    cv::morphologyEx(small_, small_, cv::MORPH_OPEN, se);
    // The opening keeps a shadow's border as a step, but upsampling ramps it over a coarse
    // cell and the lit side would stand out as paint: take the brightest background within
    // one coarse cell (paint is already gone from the opened image). Not near unknown cells:
    // they were white for the opening, and a stroke along the field of view's border can
    // survive it there.
    cv::resize(ctx_.known_mask, small_known_, small_.size(), 0, 0, cv::INTER_AREA);
    cv::compare(small_known_, 255, small_known_, cv::CMP_EQ);
    cv::erode(small_known_, small_known_, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(w, w)));
    cv::dilate(small_, small_dilated_, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
    small_dilated_.copyTo(small_, small_known_);
    cv::resize(small_, background_, grey_.size(), 0, 0, cv::INTER_LINEAR);

    // Ground colour of this frame for white balance: mean BGR of the known, dark-enough cells.
    cv::resize(bgr, small_bgr_, small_.size(), 0, 0, cv::INTER_AREA);
    cv::resize(ctx_.known_mask, small_known_, small_.size(), 0, 0, cv::INTER_NEAREST);
    const cv::Scalar ground = cv::mean(small_bgr_, small_known_);
    const double wb_b = std::max(ground[0], 1.0), wb_g = std::max(ground[1], 1.0),
                 wb_r = std::max(ground[2], 1.0);

    cv::Mat label(bgr.size(), CV_8U, cv::Scalar(static_cast<uint8_t>(Label::kGround)));
    const float ratio = static_cast<float>(o_.min_ratio);
    const float contrast = static_cast<float>(o_.min_contrast);
    const double yellow = o_.max_yellow_blue_fraction;
    for (int r = 0; r < bgr.rows; ++r) {
      const uint8_t* g = grey_.ptr<uint8_t>(r);
      const uint8_t* raw = raw_.ptr<uint8_t>(r);
      const uint8_t* peak = peak_.ptr<uint8_t>(r);
      const uint8_t* b = background_.ptr<uint8_t>(r);
      const uint8_t* known = ctx_.known_mask.ptr<uint8_t>(r);
      const cv::Vec3b* px = bgr.ptr<cv::Vec3b>(r);
      uint8_t* out = label.ptr<uint8_t>(r);
      for (int c = 0; c < bgr.cols; ++c) {
        if (!known[c]) {
          out[c] = static_cast<uint8_t>(Label::kInvalid);
          continue;
        }
        const float bv = b[c], pv = peak[c];
        // The stroke nearby must be paint (ratio and contrast), and this cell must be on the
        // paint side of the half-contrast level.
        if (pv < ratio * bv || pv - bv < contrast) continue;
        if (2.f * raw[c] < pv + bv || g[c] - bv < 0.5f * contrast) continue;
        const double nb = px[c][0] / wb_b;
        const double nrg = 0.5 * (px[c][1] / wb_g + px[c][2] / wb_r);
        out[c] = static_cast<uint8_t>(nb < yellow * nrg ? Label::kYellowPaint : Label::kWhitePaint);
      }
    }
    MarkOccluders(bgr, ground, &label);
    return label;
  }

 private:
  // Large regions far from the ground colour become kOther.
  void MarkOccluders(const cv::Mat& bgr, const cv::Scalar& ground, cv::Mat* label) {
    const double cell = ctx_.cell_m;
    constexpr int kDown = 2;
    cv::resize(bgr, small_bgr_, cv::Size(), 1.0 / kDown, 1.0 / kDown, cv::INTER_AREA);
    occluder_.create(small_bgr_.size(), CV_8U);
    const double thr2 = o_.occluder_chroma * o_.occluder_chroma;
    for (int r = 0; r < small_bgr_.rows; ++r) {
      const cv::Vec3b* px = small_bgr_.ptr<cv::Vec3b>(r);
      uint8_t* out = occluder_.ptr<uint8_t>(r);
      for (int c = 0; c < small_bgr_.cols; ++c) {
        // Chroma relative to the ground: the colour after removing the brightness.
        const double s = (px[c][0] + px[c][1] + px[c][2]) / 3.0;
        const double gs = (ground[0] + ground[1] + ground[2]) / 3.0;
        const double k = s / std::max(gs, 1.0);
        double d2 = 0.0;
        for (int ch = 0; ch < 3; ++ch) {
          const double dd = px[c][ch] - k * ground[ch];
          d2 += dd * dd;
        }
        out[c] = d2 > thr2 ? 255 : 0;
      }
    }
    // Thin structures (paint strokes) vanish in the opening; large blobs remain.
    const int w = OddCells(std::sqrt(o_.min_occluder_area_m2) * 0.5, cell * kDown, 3);
    cv::morphologyEx(occluder_, occluder_, cv::MORPH_OPEN,
                     cv::getStructuringElement(cv::MORPH_RECT, cv::Size(w, w)));
    cv::dilate(occluder_, occluder_, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
    cv::resize(occluder_, occluder_full_, label->size(), 0, 0, cv::INTER_NEAREST);
    occluder_full_ &= ctx_.known_mask;
    label->setTo(static_cast<uint8_t>(Label::kOther), occluder_full_);
  }

  ClassicalSegmenterOptions o_;
  SegmenterContext ctx_;
  cv::Mat unknown_;
  cv::Mat raw_, peak_, grey_, work_, small_, background_, small_dilated_, small_bgr_, small_known_, occluder_, occluder_full_;
};

}  // namespace

std::unique_ptr<Segmenter> CreateClassicalSegmenter(const ClassicalSegmenterOptions& options) {
  return std::make_unique<ClassicalSegmenter>(options);
}

}  // namespace lessmap
