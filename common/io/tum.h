// TUM trajectory files: one pose per line, `t tx ty tz qx qy qz qw`, t in seconds.
// Lines starting with '#' are comments. Poses are world_from_body.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "common/geometry/se2.h"

namespace lessmap {

struct StampedPose {
  int64_t timestamp_ns = 0;
  Eigen::Isometry3d world_from_body = Eigen::Isometry3d::Identity();
  SE2 Planar() const { return SE2::FromIsometry3(world_from_body); }
};

absl::StatusOr<std::vector<StampedPose>> ReadTum(const std::string& path);
absl::Status WriteTum(const std::vector<StampedPose>& poses, const std::string& path);

// The pose of `poses` (sorted by time) nearest in time to `t`, or nullptr when none lies
// within `max_gap_ns` of it.
const StampedPose* NearestPose(const std::vector<StampedPose>& poses, int64_t t, int64_t max_gap_ns);

}  // namespace lessmap
