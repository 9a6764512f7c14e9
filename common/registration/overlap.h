// Overlap ratio, paper eq. (7)-(8) (DESIGN.md section 6): of the source lines' length x
// confidence, the fraction that can be merged (the one association test, CanMerge) into some
// target line. Accepts loop closures and judges localization validity.
//
// Both line sets must be in the same frame (move the source lines by the registration result
// first). Units: metres. Thread safety: OverlapIndex is immutable after construction.
#pragma once

#include <vector>

#include "common/fusion/line_association.h"
#include "common/geometry/features.h"
#include "common/geometry/se2.h"
#include "common/registration/segment_index.h"

namespace lessmap {

// Target lines with a spatial index, for repeated overlap queries against one map or keyframe.
class OverlapIndex {
 public:
  explicit OverlapIndex(std::vector<LineFeature> target_lines);

  // eq. (7): sum(len_j c_j s_j) / sum(len_j c_j), s_j from eq. (8). 0 when the source is empty.
  double Ratio(const std::vector<LineFeature>& source_lines_in_target_frame,
               const AssociationOptions& options = {}) const;
  // s_j of eq. (8) for one line: can it be merged into some target line?
  bool Matches(const LineFeature& line, const AssociationOptions& options,
               std::vector<int32_t>* stamp, int32_t stamp_value,
               std::vector<int32_t>* scratch) const;

  const std::vector<LineFeature>& lines() const { return lines_; }

 private:
  std::vector<LineFeature> lines_;
  SegmentIndex index_;
};

// One-shot form; builds the index each call (use OverlapIndex for a map queried often).
double OverlapRatio(const std::vector<LineFeature>& source_lines_in_target_frame,
                    const std::vector<LineFeature>& target_lines,
                    const AssociationOptions& options = {});

// Moves lines by `target_from_source` (endpoints and normals).
std::vector<LineFeature> TransformLines(const std::vector<LineFeature>& lines,
                                        const SE2& target_from_source);

}  // namespace lessmap
