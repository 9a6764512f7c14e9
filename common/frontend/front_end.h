// The perception front end (DESIGN.md sections 5.2-5.5): four fisheye BGR frames in, contour
// points and line features in the body frame B out.
//
//   Create():  per camera the IPM ground points and eq. (4) confidences, the bird's-eye grid,
//              the owner camera of every cell and the remap tables (computed once);
//   Process(): remap -> segment -> stitch -> border following -> normals -> region growing
//              -> PCA line fit.
// Body attitude: the projection to the ground follows the body's pitch and roll (braking,
// turns, bumps) instead of the nominal level body. Process() takes the attitude explicitly,
// or from the front end's own AttitudeEstimator when the caller feeds it the vehicle's IMU and
// wheel samples (AddImu / AddWheel, in time order up to the frame). A caller without IMU data
// gets the nominal level body, as before.
//
// With the classical segmenter the RGB is remapped into the grid first and segmented there,
// so only pixels that land in the grid are processed; camera-space segmenters (label masks,
// DNN) segment the camera images and their labels are remapped.
//
// Thread safety: not thread-safe (scratch buffers); use one FrontEnd per thread.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/camera/rig.h"
#include "common/frontend/bev.h"
#include "common/frontend/contour_lines.h"
#include "common/frontend/ipm.h"
#include "common/frontend/segmenter.h"
#include "common/geometry/features.h"
#include "common/sensor/attitude_estimator.h"
#include "common/sensor/samples.h"

namespace lessmap {

struct FrontEndOptions {
  // IPM and eq. (4).
  IpmOptions ipm;
  // Bird's-eye grid: cell size and extent around the body.
  BevGridOptions grid;
  // Stitching: minimum confidence of a known cell, vehicle footprint.
  StitchOptions stitch;
  // Contour parameterization.
  ContourOptions contours;
  // Attitude from the IMU and wheels fed through AddImu / AddWheel; false keeps the level
  // body even when samples are fed.
  bool compensate_attitude = true;
  AttitudeEstimatorOptions attitude;
};

class FrontEnd {
 public:
  // `segmenter` must not be null; the front end owns it.
  static absl::StatusOr<FrontEnd> Create(const Rig& rig, const FrontEndOptions& options,
                                         std::unique_ptr<Segmenter> segmenter);

  // The vehicle's IMU and wheel samples, in time order, up to each frame's timestamp: the
  // front end estimates the body attitude from them (common/sensor/attitude_estimator.h).
  // These make FrontEnd a sensor sink like MapBuilder (tools::SensorCursor::FeedUntil).
  void AddImu(const ImuSample& s);
  void AddWheel(const WheelSample& s);

  // `bgr_images[i]`: camera i's CV_8UC3 image, in rig order. Features in B, metres (the level
  // planar frame of the body origin). The attitude is the estimator's at `timestamp_ns` when
  // IMU samples were fed (and compensate_attitude), else level.
  absl::StatusOr<FrameFeatures> Process(const std::vector<cv::Mat>& bgr_images,
                                        int64_t timestamp_ns);
  // The same with an explicit attitude of the body relative to the nominal (level) one.
  absl::StatusOr<FrameFeatures> Process(const std::vector<cv::Mat>& bgr_images,
                                        int64_t timestamp_ns, const BodyAttitude& attitude);
  // The attitude the estimator reports at `timestamp_ns` (level without IMU samples).
  BodyAttitude EstimatedAttitude(int64_t timestamp_ns);
  // The attitude the last Process() used.
  const BodyAttitude& last_attitude() const { return last_attitude_; }
  const AttitudeEstimator& attitude_estimator() const { return *attitude_; }

  const BevStitcher& stitcher() const { return *stitcher_; }
  const BevGrid& grid() const { return stitcher_->grid(); }
  const FrontEndOptions& options() const { return options_; }
  // Of the last Process(): the bird's-eye BGR image (classical segmenter only, else empty)
  // and the stitched Label image. The static per-cell confidence is stitcher().confidence().
  const cv::Mat& last_bev_bgr() const { return bev_bgr_; }
  const cv::Mat& last_bev_label() const { return bev_label_; }

 private:
  FrontEndOptions options_;
  std::unique_ptr<BevStitcher> stitcher_;
  std::unique_ptr<Segmenter> segmenter_;
  std::unique_ptr<ContourLineExtractor> extractor_;
  std::unique_ptr<AttitudeEstimator> attitude_;
  bool have_imu_ = false;
  BodyAttitude last_attitude_;
  cv::Mat bev_bgr_, bev_label_;
  std::vector<cv::Mat> camera_labels_;
};

// Draws the bird's-eye image (BGR if present, else labels in colour), contour normals and
// lines: for overlays and debugging.
cv::Mat DrawFrontEndOverlay(const FrontEnd& front_end, const FrameFeatures& features);

}  // namespace lessmap
