#include "common/frontend/segmenter.h"

#include "absl/strings/str_cat.h"

namespace lessmap {

absl::StatusOr<std::unique_ptr<Segmenter>> CreateSegmenter(const SegmenterOptions& options) {
  if (options.name == "classical") return CreateClassicalSegmenter(options.classical);
  if (options.name == "labels") {
    if (options.dataset_dir.empty())
      return absl::InvalidArgumentError("segmenter 'labels' needs the data set directory");
    return CreateLabelMaskSegmenter(options.dataset_dir);
  }
  if (options.name == "dnn") return CreateDnnSegmenter(options.dnn);
  return absl::InvalidArgumentError(absl::StrCat("unknown segmenter '", options.name,
                                                 "' (expected classical, labels or dnn)"));
}

}  // namespace lessmap
