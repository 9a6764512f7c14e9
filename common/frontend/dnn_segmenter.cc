// OpenCV-DNN backend for a user-supplied ONNX segmentation model. The network takes one
// image (N = 1) and answers per-class scores [1, C, H, W]; the argmax class goes through a
// configurable class map to a Label.
#include <filesystem>

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "common/frontend/segmenter.h"

namespace lessmap {
namespace {

class DnnSegmenter : public Segmenter {
 public:
  DnnSegmenter(cv::dnn::Net net, DnnSegmenterOptions options)
      : net_(std::move(net)), options_(std::move(options)) {}
  Space space() const override { return Space::kCameraImage; }

  absl::StatusOr<cv::Mat> Segment(const cv::Mat& bgr, int /*camera_index*/) override {
    cv::Mat blob = cv::dnn::blobFromImage(
        bgr, options_.scale, cv::Size(options_.input_width, options_.input_height),
        cv::Scalar(), options_.swap_rb, false);
    cv::Mat out;
    try {
      net_.setInput(blob);
      out = net_.forward();
    } catch (const cv::Exception& e) {
      return absl::InternalError(
          absl::StrCat("DNN segmenter: inference failed on ", options_.model_path, ": ", e.what()));
    }
    if (out.dims != 4 || out.size[0] != 1 || out.size[1] < 1)
      return absl::InvalidArgumentError(absl::StrCat(
          "DNN segmenter: ", options_.model_path, " must output [1, C, H, W] class scores"));
    const int classes = out.size[1], h = out.size[2], w = out.size[3];
    cv::Mat label(h, w, CV_8U);
    const float* scores = out.ptr<float>();
    const size_t plane = static_cast<size_t>(h) * w;
    for (int i = 0; i < h * w; ++i) {
      int best = 0;
      float best_score = scores[i];
      for (int c = 1; c < classes; ++c) {
        const float s = scores[c * plane + i];
        if (s > best_score) best_score = s, best = c;
      }
      label.data[i] = best < static_cast<int>(options_.class_map.size()) ? options_.class_map[best] : 0;
    }
    if (label.size() != bgr.size()) cv::resize(label, label, bgr.size(), 0, 0, cv::INTER_NEAREST);
    return label;
  }

 private:
  cv::dnn::Net net_;
  DnnSegmenterOptions options_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<Segmenter>> CreateDnnSegmenter(const DnnSegmenterOptions& options) {
  if (options.model_path.empty())
    return absl::InvalidArgumentError("DNN segmenter: no ONNX model path given");
  if (!std::filesystem::is_regular_file(options.model_path))
    return absl::NotFoundError(
        absl::StrCat("DNN segmenter: ONNX model ", options.model_path, " does not exist"));
  if (options.input_width <= 0 || options.input_height <= 0)
    return absl::InvalidArgumentError("DNN segmenter: input size must be positive");
  cv::dnn::Net net;
  try {
    net = cv::dnn::readNetFromONNX(options.model_path);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("DNN segmenter: cannot read ONNX model ",
                                                   options.model_path, ": ", e.what()));
  }
  if (net.empty())
    return absl::InvalidArgumentError(
        absl::StrCat("DNN segmenter: ONNX model ", options.model_path, " is empty"));
  net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  return std::unique_ptr<Segmenter>(new DnnSegmenter(std::move(net), options));
}

}  // namespace lessmap
