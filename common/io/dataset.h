// The data set directory (DESIGN.md section 15), read and written here only.
//
//   calib/rig.yaml, calib/<camera>_calib_results.txt   rig and OCamCalib intrinsics
//   cam0..cam3/<timestamp_ns>.png                     RGB images (+ <timestamp_ns>_label.png)
//   imu.csv      t_ns,gx,gy,gz,ax,ay,az              body frame, rad/s and m/s^2
//   wheel.csv    t_ns,fl,fr,rl,rr                     wheel rim speeds, m/s
//   groundtruth.tum                                   world_from_body, TUM format
//   world.geojson                                     ground-truth markings
//   meta.yaml                                         seed, preset, route; written last
//
// A data set is complete only once meta.yaml exists: the writer writes it last, and the
// reader refuses a directory without it, so an interrupted write never looks complete.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/camera/rig.h"
#include "common/io/tum.h"
#include "common/sensor/samples.h"

namespace lessmap {

struct DatasetMeta {
  uint64_t seed = 0;
  std::string preset;       // lighting preset
  std::string world;        // "procedural-outdoor", "procedural-indoor", "floor:<file>"
  std::string variant;      // change variant ("none", "removed", ...)
  std::string vehicle_id = "vehicle-0";
  double route_length_m = 0.0;
  int64_t num_frames = 0;
  std::map<std::string, std::string> extra;  // free-form provenance
};

class DatasetWriter {
 public:
  // Prepares `dir` (created if missing; an earlier meta.yaml there is removed first).
  static absl::StatusOr<DatasetWriter> Create(const std::string& dir, const Rig& rig);

  // Writes one synchronized frame: one BGR image per camera, optional label masks (CV_8U).
  // May be called from several threads at once (distinct timestamps), so PNG encoding can
  // use every core; the other methods are not thread-safe.
  absl::Status WriteFrame(int64_t timestamp_ns, const std::vector<cv::Mat>& images,
                          const std::vector<cv::Mat>& labels);
  void AddImu(const ImuSample& s) { imu_.push_back(s); }
  void AddWheel(const WheelSample& s) { wheel_.push_back(s); }
  void AddGroundTruth(const StampedPose& p) { gt_.push_back(p); }
  // Copies or writes the ground-truth world GeoJSON (text of a FeatureCollection).
  absl::Status WriteWorldGeoJson(const std::string& geojson_text);
  // Writes imu.csv, wheel.csv, groundtruth.tum and finally meta.yaml.
  absl::Status Finish(DatasetMeta meta);

  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
  size_t num_cameras_ = 0;
  // Shared so the writer stays copyable; atomic for concurrent WriteFrame calls.
  std::shared_ptr<std::atomic<int64_t>> frames_ = std::make_shared<std::atomic<int64_t>>(0);
  std::vector<ImuSample> imu_;
  std::vector<WheelSample> wheel_;
  std::vector<StampedPose> gt_;
};

class Dataset {
 public:
  // Opens and validates a data set: meta.yaml, calibration, image folders, CSV files.
  static absl::StatusOr<Dataset> Open(const std::string& dir);

  const std::string& dir() const { return dir_; }
  const Rig& rig() const { return rig_; }
  const DatasetMeta& meta() const { return meta_; }
  const std::vector<int64_t>& frame_timestamps() const { return frames_; }
  size_t num_frames() const { return frames_.size(); }
  const std::vector<ImuSample>& imu() const { return imu_; }
  const std::vector<WheelSample>& wheel() const { return wheel_; }
  // Ground truth, for evaluation and oracle tests only: the vehicle pipeline never reads it.
  const std::vector<StampedPose>& ground_truth() const { return gt_; }
  bool has_labels() const { return has_labels_; }
  std::string world_geojson_path() const;

  // BGR image of camera `cam` at frame index `frame`.
  absl::StatusOr<cv::Mat> LoadImage(size_t frame, size_t cam) const;
  // BGR images of every camera at frame `frame`, in the rig's camera order.
  absl::StatusOr<std::vector<cv::Mat>> LoadImages(size_t frame) const;
  // Label mask (values of lessmap::Label) of camera `cam` at frame `frame`.
  absl::StatusOr<cv::Mat> LoadLabel(size_t frame, size_t cam) const;

 private:
  std::string FramePath(size_t frame, size_t cam, bool label) const;

  std::string dir_;
  Rig rig_;
  DatasetMeta meta_;
  std::vector<int64_t> frames_;
  std::vector<ImuSample> imu_;
  std::vector<WheelSample> wheel_;
  std::vector<StampedPose> gt_;
  bool has_labels_ = false;
};

}  // namespace lessmap
