#include "client_sdk/calibration/self_calibration.h"

#include "common/io/sensor_cursor.h"

namespace lessmap {

absl::StatusOr<ExtrinsicRefinementResult> SelfCalibrateDrive(
    const Rig& written_rig, FrontEnd& front_end, const std::vector<int64_t>& frame_times_ns,
    const std::vector<ImuSample>& imu, const std::vector<WheelSample>& wheel,
    const FrameImagesFn& images, const ExtrinsicRefinementOptions& options,
    const CalibrationProgressFn& progress) {
  const std::vector<size_t> selected = SelectCalibrationFrames(frame_times_ns, imu, wheel, options);
  std::vector<CalibrationFrame> frames;
  frames.reserve(selected.size());
  SensorCursor sensors(imu, wheel);
  for (size_t i : selected) {
    auto frame_images = images(i);
    if (!frame_images.ok()) return frame_images.status();
    sensors.FeedUntil(frame_times_ns[i], front_end);
    auto features = front_end.Process(*frame_images, frame_times_ns[i]);
    if (!features.ok()) return features.status();
    frames.push_back(MakeCalibrationFrame(*features, front_end.stitcher(), &front_end.last_bev_label()));
    if (progress) progress(frames.size(), selected.size());
  }
  return RefineExtrinsics(written_rig, frames, imu, wheel, options);
}

}  // namespace lessmap
