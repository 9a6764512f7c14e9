// Flags and helpers shared by the subcommands that run the perception front end.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "absl/status/statusor.h"
#include "common/frontend/front_end.h"
#include "common/io/dataset.h"

namespace lessmap::tools {

struct FrontEndFlags {
  std::string segmenter = "classical";
  std::string model_path;  // ONNX model for --segmenter dnn
  double cell_m = 0.025;
  double min_confidence = -1.0;  // < 0: the front end's default
};

// Adds --segmenter, --model, --cell and --min-confidence to `cmd`.
void AddFrontEndFlags(CLI::App* cmd, FrontEndFlags* flags);

// Builds the front end for the data set's calibration.
absl::StatusOr<FrontEnd> MakeFrontEnd(const Dataset& dataset, const FrontEndFlags& flags);

// Loads the four images of frame `frame`.
absl::StatusOr<std::vector<cv::Mat>> LoadFrameImages(const Dataset& dataset, size_t frame);

// Ground-truth world_from_body at `timestamp_ns` (nearest recorded pose within 5 ms).
absl::StatusOr<StampedPose> GroundTruthPose(const Dataset& dataset, int64_t timestamp_ns);

// Replays a data set's IMU and wheel samples in time order: FeedUntil(t, sink) hands every
// sample up to `t` to sink.AddImu / sink.AddWheel (a MapBuilder, a Localizer, ...).
class SensorCursor {
 public:
  explicit SensorCursor(const Dataset& dataset) : dataset_(dataset) {}
  template <typename Sink>
  void FeedUntil(int64_t t_ns, Sink& sink) {
    const auto& imu = dataset_.imu();
    const auto& wheel = dataset_.wheel();
    while (imu_i_ < imu.size() && imu[imu_i_].timestamp_ns <= t_ns) sink.AddImu(imu[imu_i_++]);
    while (wheel_i_ < wheel.size() && wheel[wheel_i_].timestamp_ns <= t_ns) sink.AddWheel(wheel[wheel_i_++]);
  }

 private:
  const Dataset& dataset_;
  size_t imu_i_ = 0, wheel_i_ = 0;
};

}  // namespace lessmap::tools
