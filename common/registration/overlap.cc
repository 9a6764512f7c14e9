#include "common/registration/overlap.h"

namespace lessmap {
namespace {
constexpr double kCellM = 0.5;
constexpr double kReachM = 0.5;  // >= any sensible max_perpendicular_m
}  // namespace

OverlapIndex::OverlapIndex(std::vector<LineFeature> target_lines)
    : lines_(std::move(target_lines)) {
  index_.Build(lines_, kCellM, kReachM, /*build_hash=*/true);
}

bool OverlapIndex::Matches(const LineFeature& line, const AssociationOptions& options,
                           std::vector<int32_t>* stamp, int32_t stamp_value,
                           std::vector<int32_t>* scratch) const {
  scratch->clear();
  index_.CandidatesAlong(line.p0, line.p1, stamp, stamp_value, scratch);
  for (int32_t i : *scratch)
    if (CanMerge(line, lines_[i], options)) return true;
  return false;
}

double OverlapIndex::Ratio(const std::vector<LineFeature>& source,
                           const AssociationOptions& options) const {
  std::vector<int32_t> stamp(lines_.size(), -1);
  std::vector<int32_t> scratch;
  double total = 0.0, merged = 0.0;
  for (size_t j = 0; j < source.size(); ++j) {
    const LineFeature& l = source[j];
    const double weight = l.Length() * static_cast<double>(l.confidence);  // len_j x c_j
    if (weight <= 0.0) continue;
    total += weight;
    if (Matches(l, options, &stamp, static_cast<int32_t>(j), &scratch)) merged += weight;  // s_j
  }
  return total > 0.0 ? merged / total : 0.0;  // eq. (7)
}

double OverlapRatio(const std::vector<LineFeature>& source_lines_in_target_frame,
                    const std::vector<LineFeature>& target_lines,
                    const AssociationOptions& options) {
  return OverlapIndex(target_lines).Ratio(source_lines_in_target_frame, options);
}

std::vector<LineFeature> TransformLines(const std::vector<LineFeature>& lines,
                                        const SE2& target_from_source) {
  std::vector<LineFeature> out = lines;
  for (LineFeature& l : out) {
    l.p0 = target_from_source * l.p0;
    l.p1 = target_from_source * l.p1;
    l.normal = target_from_source.Rotate(l.normal);
  }
  return out;
}

}  // namespace lessmap
