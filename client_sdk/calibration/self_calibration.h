// The self-calibration recipe of a drive, shared by every caller (`lessmap calib` and the
// tools' --self-calibrate, the fleet's vehicles): select the drive's frames, run the front end
// built for the written rig on them, and refine the camera rotations and heights from their
// contour points (extrinsic_refinement.h).
//
// The front end is fed the drive's IMU and wheel samples up to each frame, so it projects
// with the body attitude it estimates when its options compensate attitude
// (FrontEndOptions::compensate_attitude): the body's pitch and roll wobble would otherwise
// bend the cameras (tests/bench/RESULTS.md, extrinsic self-calibration).
//
// Thread safety: uses only its arguments; `front_end` is used by this call alone.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "client_sdk/calibration/extrinsic_refinement.h"
#include "common/frontend/front_end.h"
#include "common/sensor/samples.h"

namespace lessmap {

// The four camera images of frame `i` of the drive.
using FrameImagesFn = std::function<absl::StatusOr<std::vector<cv::Mat>>(size_t i)>;
// Called after each processed calibration frame: (done, total).
using CalibrationProgressFn = std::function<void(size_t done, size_t total)>;

// `front_end` must be built for `written_rig` and not yet fed any sample. `frame_times_ns`
// are the drive's frame times (sorted); `imu` and `wheel` its samples in time order. Errors:
// those of `images`, of the front end and of RefineExtrinsics.
absl::StatusOr<ExtrinsicRefinementResult> SelfCalibrateDrive(
    const Rig& written_rig, FrontEnd& front_end, const std::vector<int64_t>& frame_times_ns,
    const std::vector<ImuSample>& imu, const std::vector<WheelSample>& wheel,
    const FrameImagesFn& images, const ExtrinsicRefinementOptions& options = {},
    const CalibrationProgressFn& progress = {});

}  // namespace lessmap
