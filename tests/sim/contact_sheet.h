// A contact sheet for looking at simulated data: the four camera images of one frame (and,
// if given, their label masks in false colour) beside a top view of the world (albedo
// downscaled, north up, occluders drawn) with the route and the vehicle at that frame.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geometry/se2.h"
#include "tests/sim/world.h"

namespace lessmap::sim {

struct ContactSheetInput {
  std::vector<cv::Mat> images;       // BGR, one per camera
  std::vector<cv::Mat> labels;       // optional, CV_8U Label values, one per camera
  std::vector<std::string> names;    // camera names (captions)
  std::vector<Eigen::Vector2d> route;  // planar route of the body origin, W
  SE2 world_from_body;               // the vehicle at this frame
  double wheelbase_m = 2.7;
  std::string caption;               // e.g. "seed 1, sunny, frame 120"
};

// The label colours used in sheets: invalid black, ground dark grey, white paint white,
// yellow paint yellow, other red.
cv::Vec3b LabelColour(uint8_t label);

// Composes the sheet. Errors: InvalidArgument when images are missing or differ in size, or
// the labels or names do not match the images in number.
absl::StatusOr<cv::Mat> MakeContactSheet(const World& world, const ContactSheetInput& in);
// MakeContactSheet, then writes it as PNG. Errors as above, plus PermissionDenied when the
// file cannot be written.
absl::Status WriteContactSheet(const std::string& png_path, const World& world,
                               const ContactSheetInput& in);

}  // namespace lessmap::sim
