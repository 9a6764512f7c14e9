// Replays a drive's IMU and wheel samples in time order: FeedUntil(t, sink) hands every
// sample up to `t` to sink.AddImu / sink.AddWheel (a FrontEnd, a MapBuilder, a Localizer, ...).
// The samples (a data set's, or a simulated vehicle's) must outlive the cursor.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "common/io/dataset.h"

namespace lessmap {

class SensorCursor {
 public:
  SensorCursor(const std::vector<ImuSample>& imu, const std::vector<WheelSample>& wheel)
      : imu_(imu), wheel_(wheel) {}
  explicit SensorCursor(const Dataset& dataset) : SensorCursor(dataset.imu(), dataset.wheel()) {}
  template <typename Sink>
  void FeedUntil(int64_t t_ns, Sink& sink) {
    while (imu_i_ < imu_.size() && imu_[imu_i_].timestamp_ns <= t_ns) sink.AddImu(imu_[imu_i_++]);
    while (wheel_i_ < wheel_.size() && wheel_[wheel_i_].timestamp_ns <= t_ns) sink.AddWheel(wheel_[wheel_i_++]);
  }

 private:
  const std::vector<ImuSample>& imu_;
  const std::vector<WheelSample>& wheel_;
  size_t imu_i_ = 0, wheel_i_ = 0;
};

}  // namespace lessmap
