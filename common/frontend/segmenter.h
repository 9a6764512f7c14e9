// Semantic segmentation behind one interface (DESIGN.md section 5.3), with a factory by name:
//   "classical"  local-contrast paint detector on bird's-eye RGB (default, no model needed)
//   "labels"     reads the label masks a data set ships (camK/<timestamp_ns>_label.png)
//   "dnn"        OpenCV-DNN runs a user-supplied ONNX model on the camera images
// Output: CV_8U images of lessmap::Label values (features.h).
//
// A segmenter works either on camera images or on the stitched bird's-eye image
// (space()). The front end hands a kBirdsEye segmenter the composite grid image of all
// cameras (camera_index = kBirdsEyeComposite) and remaps the label images of a
// kCameraImage segmenter into the grid itself.
//
// Thread safety: one instance per thread; Segment() may keep scratch state.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace lessmap {

inline constexpr int kBirdsEyeComposite = -1;

// What a bird's-eye segmenter learns about the grid at start.
struct SegmenterContext {
  double cell_m = 0.025;  // grid cell size [m]
  cv::Mat known_mask;     // CV_8U, 255 where some camera sees the cell reliably
  cv::Mat owner;          // CV_8S, camera index per cell, -1 where unknown
};

class Segmenter {
 public:
  enum class Space { kCameraImage, kBirdsEye };
  virtual ~Segmenter() = default;

  virtual Space space() const = 0;
  // Called once by the front end before the first frame.
  virtual absl::Status Prepare(const SegmenterContext& /*context*/) { return absl::OkStatus(); }
  // Called once per frame before the Segment() calls of that frame.
  virtual absl::Status BeginFrame(int64_t /*timestamp_ns*/) { return absl::OkStatus(); }
  // `bgr`: CV_8UC3. Returns a CV_8U Label image of the same size.
  virtual absl::StatusOr<cv::Mat> Segment(const cv::Mat& bgr, int camera_index) = 0;
};

// Classical segmenter parameters, metric where they concern the ground.
struct ClassicalSegmenterOptions {
  // Paint is brighter than its local background by this factor (gain and vignetting
  // cancel in a ratio) and by at least `min_contrast` grey levels (noise floor at night).
  double min_ratio = 1.22;
  double min_contrast = 10.0;
  // Background = grey-level opening with a square of this size [m], larger than the widest
  // stroke of a marking (stop lines, arrow heads), so paint is removed from it.
  double background_window_m = 0.8;
  // Noise smoothing before thresholding [m] (box filter).
  double smoothing_m = 0.05;
  // Window of the local paint level [m]: about the widest stripe, so an edge cell sees the
  // stripe's middle. Edges are placed at half contrast between paint and background.
  double stroke_window_m = 0.2;
  // Yellow when the blue ratio to background falls this far below the red/green ratio.
  double max_yellow_blue_fraction = 0.82;
  // Occluders: cells whose colour is far from the ground's local colour and that form
  // regions larger than `min_occluder_area_m2` are kOther.
  double occluder_chroma = 28.0;
  double min_occluder_area_m2 = 0.6;
  // Paint blobs smaller than this are noise [m^2].
  double min_paint_area_m2 = 0.004;
};

// DNN segmenter parameters.
struct DnnSegmenterOptions {
  std::string model_path;  // ONNX file
  int input_width = 640, input_height = 480;
  double scale = 1.0 / 255.0;
  bool swap_rb = true;  // the network takes RGB
  // Network class index -> Label value; classes beyond the map become kInvalid.
  std::vector<uint8_t> class_map = {0, 1, 2, 3, 4};
};

struct SegmenterOptions {
  std::string name = "classical";  // "classical", "labels" or "dnn"
  ClassicalSegmenterOptions classical;
  std::string dataset_dir;  // for "labels"
  DnnSegmenterOptions dnn;
};

absl::StatusOr<std::unique_ptr<Segmenter>> CreateSegmenter(const SegmenterOptions& options);

// The implementations, for direct use and tests.
std::unique_ptr<Segmenter> CreateClassicalSegmenter(const ClassicalSegmenterOptions& options);
std::unique_ptr<Segmenter> CreateLabelMaskSegmenter(const std::string& dataset_dir);
// Fails with a message naming the path when the model is missing or malformed.
absl::StatusOr<std::unique_ptr<Segmenter>> CreateDnnSegmenter(const DnnSegmenterOptions& options);

}  // namespace lessmap
