// Replays a data set's IMU and wheel samples in time order: FeedUntil(t, sink) hands every
// sample up to `t` to sink.AddImu / sink.AddWheel (a FrontEnd, a MapBuilder, a Localizer, ...).
#pragma once

#include <cstddef>
#include <cstdint>

#include "common/io/dataset.h"

namespace lessmap {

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

}  // namespace lessmap
