#include "common/frontend/front_end.h"

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace lessmap {

absl::StatusOr<FrontEnd> FrontEnd::Create(const Rig& rig, const FrontEndOptions& options,
                                          std::unique_ptr<Segmenter> segmenter) {
  if (!segmenter) return absl::InvalidArgumentError("front end: no segmenter");
  auto stitcher = BevStitcher::Create(rig, options.grid, options.ipm, options.stitch);
  if (!stitcher.ok()) return stitcher.status();
  FrontEnd fe;
  fe.options_ = options;
  fe.stitcher_ = std::make_unique<BevStitcher>(std::move(*stitcher));
  SegmenterContext ctx;
  ctx.cell_m = fe.stitcher_->grid().cell_m();
  ctx.known_mask = fe.stitcher_->known_mask();
  ctx.owner = fe.stitcher_->owner();
  absl::Status st = segmenter->Prepare(ctx);
  if (!st.ok()) return st;
  fe.segmenter_ = std::move(segmenter);
  fe.extractor_ = std::make_unique<ContourLineExtractor>(options.contours);
  fe.attitude_ = std::make_unique<AttitudeEstimator>(options.attitude);
  return fe;
}

void FrontEnd::AddImu(const ImuSample& s) {
  attitude_->AddImu(s);
  have_imu_ = true;
}

void FrontEnd::AddWheel(const WheelSample& s) { attitude_->AddWheel(s); }

BodyAttitude FrontEnd::EstimatedAttitude(int64_t timestamp_ns) {
  if (!have_imu_ || !options_.compensate_attitude) return BodyAttitude();
  attitude_->AdvanceTo(timestamp_ns);
  // Samples that stopped long before the frame say nothing about it.
  if (timestamp_ns - attitude_->last_imu_ns() > 200'000'000) return BodyAttitude();
  return attitude_->AttitudeAt(timestamp_ns);
}

absl::StatusOr<FrameFeatures> FrontEnd::Process(const std::vector<cv::Mat>& bgr_images,
                                                int64_t timestamp_ns) {
  return Process(bgr_images, timestamp_ns, EstimatedAttitude(timestamp_ns));
}

absl::StatusOr<FrameFeatures> FrontEnd::Process(const std::vector<cv::Mat>& bgr_images,
                                                int64_t timestamp_ns,
                                                const BodyAttitude& attitude) {
  last_attitude_ = attitude;
  absl::Status st = segmenter_->BeginFrame(timestamp_ns);
  if (!st.ok()) return st;
  if (segmenter_->space() == Segmenter::Space::kBirdsEye) {
    st = stitcher_->RemapBgr(bgr_images, &bev_bgr_, attitude);
    if (!st.ok()) return st;
    auto label = segmenter_->Segment(bev_bgr_, kBirdsEyeComposite);
    if (!label.ok()) return label.status();
    bev_label_ = std::move(*label);
    if (bev_label_.type() != CV_8U || bev_label_.size() != bev_bgr_.size())
      return absl::InternalError("front end: segmenter returned a wrong-sized label image");
  } else {
    bev_bgr_.release();
    camera_labels_.resize(bgr_images.size());
    for (size_t i = 0; i < bgr_images.size(); ++i) {
      auto label = segmenter_->Segment(bgr_images[i], static_cast<int>(i));
      if (!label.ok()) return label.status();
      camera_labels_[i] = std::move(*label);
    }
    st = stitcher_->RemapLabels(camera_labels_, &bev_label_, attitude);
    if (!st.ok()) return st;
  }
  FrameFeatures f = extractor_->Extract(bev_label_, stitcher_->confidence(), grid());
  f.timestamp_ns = timestamp_ns;
  return f;
}

cv::Mat DrawFrontEndOverlay(const FrontEnd& fe, const FrameFeatures& features) {
  cv::Mat img;
  if (!fe.last_bev_bgr().empty()) {
    img = fe.last_bev_bgr().clone();
  } else {
    const cv::Mat& l = fe.last_bev_label();
    img = cv::Mat(l.size(), CV_8UC3, cv::Scalar(0, 0, 0));
    const cv::Vec3b colours[] = {{0, 0, 0}, {70, 70, 70}, {235, 235, 235}, {0, 200, 230},
                                 {160, 60, 160}};
    for (int r = 0; r < l.rows; ++r)
      for (int c = 0; c < l.cols; ++c) img.at<cv::Vec3b>(r, c) = colours[std::min<int>(l.at<uint8_t>(r, c), 4)];
  }
  // Unknown cells darkened, occluders tinted.
  const cv::Mat& l = fe.last_bev_label();
  for (int r = 0; r < img.rows; ++r)
    for (int c = 0; c < img.cols; ++c) {
      const Label v = static_cast<Label>(l.at<uint8_t>(r, c));
      cv::Vec3b& px = img.at<cv::Vec3b>(r, c);
      if (v == Label::kInvalid) px = px / 3;
      if (v == Label::kOther) px = cv::Vec3b(px[0] / 2 + 100, px[1] / 2, px[2] / 2 + 100);
    }
  const BevGrid& g = fe.grid();
  auto to_px = [&](const Eigen::Vector2d& p) {
    const Eigen::Vector2d c = g.BodyToCell(p);
    return cv::Point(static_cast<int>(std::lround(c.x())), static_cast<int>(std::lround(c.y())));
  };
  for (size_t i = 0; i < features.points.size(); i += 3) {
    const ContourPoint& p = features.points[i];
    cv::line(img, to_px(p.position), to_px(p.position + 0.12 * p.normal), cv::Scalar(0, 200, 0), 1);
  }
  for (const LineFeature& line : features.lines) {
    const cv::Scalar colour = line.label == Label::kYellowPaint ? cv::Scalar(0, 140, 255)
                                                                : cv::Scalar(255, 80, 0);
    cv::line(img, to_px(line.p0), to_px(line.p1), colour, 2);
  }
  // The vehicle's origin.
  cv::circle(img, to_px(Eigen::Vector2d::Zero()), 4, cv::Scalar(0, 0, 255), -1);
  return img;
}

}  // namespace lessmap
