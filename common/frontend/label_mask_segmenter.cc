// Reads the label masks shipped with a data set: <dir>/cam<K>/<timestamp_ns>_label.png.
#include <filesystem>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "common/frontend/segmenter.h"

namespace lessmap {
namespace {

class LabelMaskSegmenter : public Segmenter {
 public:
  explicit LabelMaskSegmenter(std::string dir) : dir_(std::move(dir)) {}
  Space space() const override { return Space::kCameraImage; }
  absl::Status BeginFrame(int64_t timestamp_ns) override {
    timestamp_ns_ = timestamp_ns;
    return absl::OkStatus();
  }
  absl::StatusOr<cv::Mat> Segment(const cv::Mat& bgr, int camera_index) override {
    const std::string path =
        (std::filesystem::path(dir_) / absl::StrCat("cam", camera_index) /
         absl::StrCat(timestamp_ns_, "_label.png"))
            .string();
    cv::Mat label = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (label.empty()) return absl::NotFoundError(absl::StrCat("no label mask ", path));
    if (label.size() != bgr.size())
      return absl::DataLossError(absl::StrCat(path, " is ", label.cols, "x", label.rows,
                                              " but the image is ", bgr.cols, "x", bgr.rows));
    return label;
  }

 private:
  std::string dir_;
  int64_t timestamp_ns_ = 0;
};

}  // namespace

std::unique_ptr<Segmenter> CreateLabelMaskSegmenter(const std::string& dataset_dir) {
  return std::make_unique<LabelMaskSegmenter>(dataset_dir);
}

}  // namespace lessmap
