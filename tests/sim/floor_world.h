// A World from a top-down floor image (a floor plan or another simulator's ground texture):
// paint is found by colour, vectorized into marking polygons, and drivable aisles are found
// in the unpainted space.
//
// Frames: pixel (col, row) of a W x H image covers W-frame x = col * mpp .. (col + 1) * mpp
// and y = (H - row - 1) * mpp .. (H - row) * mpp: the origin is the image's bottom-left
// corner, x grows to the right, y up the image (north).
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "tests/sim/world.h"

namespace lessmap::sim {

// Paint classes by colour: white = bright (V >= 170) and unsaturated (S <= 60); yellow =
// hue 15-40 deg/2 (OpenCV), S >= 80, V >= 100. Regions smaller than 0.01 m^2 are dropped.
// Each region becomes one or more simple polygons (regions with holes are cut into pieces),
// simplified to ~1.5 cm. Types: thin long stripes are lane/slot lines by length, thick bars
// stop lines, anything else kSymbol. The raster is built at `metres_per_pixel` with `seed`.
// Errors: NotFound (no such file), InvalidArgument (not a decodable image, or the metres
// per pixel are not a positive finite number, or the image is over 400 Mpx).
absl::StatusOr<World> WorldFromFloorImage(const std::string& png_path, double metres_per_pixel,
                                          uint64_t seed);

// The same from an image in memory (BGR, CV_8UC3).
absl::StatusOr<World> WorldFromFloorMat(const cv::Mat& bgr, double metres_per_pixel,
                                        uint64_t seed, const std::string& name = "floor");

// Aisle centre lines through the unpainted space of a paint mask (CV_8U, non-zero = paint,
// image orientation as above). Slot rows are found as blocks of closely spaced paint
// (morphological closing at 2.8 m, opening at 1.5 m, blobs under 30 m^2 dropped); cells at
// least `clearance_m` from blocks and the image border are thinned to a skeleton (0.2 m
// grid), spurs shorter than 4 m pruned, and the rest traced to polylines in W. Empty if
// there is no such space. Heuristic: crosswalks next to slot rows can close an aisle end.
std::vector<std::vector<Eigen::Vector2d>> AislesFromFreeSpace(const cv::Mat& paint_mask,
                                                              double metres_per_pixel,
                                                              double clearance_m = 1.2);

}  // namespace lessmap::sim
