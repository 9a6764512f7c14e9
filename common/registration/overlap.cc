#include "common/registration/overlap.h"

#include <algorithm>
#include <cmath>

namespace lessmap {
namespace {
constexpr double kCellM = 0.5;
constexpr double kReachM = 0.5;  // >= any sensible max_perpendicular_m

int64_t CellKey(int64_t ix, int64_t iy) {
  return static_cast<int64_t>((static_cast<uint64_t>(ix) << 32) ^ (static_cast<uint64_t>(iy) & 0xffffffffu));
}

}  // namespace

OverlapIndex::OverlapIndex(std::vector<LineFeature> target_lines, double coverage_radius_m)
    : lines_(std::move(target_lines)) {
  index_.Build(lines_, kCellM, kReachM, /*build_hash=*/true);
  if (coverage_radius_m <= 0.0) return;
  // Cells whose centre lies within the radius of a line sample (samples a quarter cell apart).
  const double cell = coverage_cell_m_;
  const int r_cells = static_cast<int>(std::ceil(coverage_radius_m / cell));
  for (const LineFeature& l : lines_) {
    const int n = std::max(1, static_cast<int>(std::ceil(l.Length() / (0.25 * cell))));
    for (int k = 0; k <= n; ++k) {
      const Eigen::Vector2d p = l.p0 + (static_cast<double>(k) / n) * (l.p1 - l.p0);
      const int64_t cx = static_cast<int64_t>(std::floor(p.x() / cell));
      const int64_t cy = static_cast<int64_t>(std::floor(p.y() / cell));
      for (int64_t dx = -r_cells; dx <= r_cells; ++dx)
        for (int64_t dy = -r_cells; dy <= r_cells; ++dy) {
          const Eigen::Vector2d c((cx + dx + 0.5) * cell, (cy + dy + 0.5) * cell);
          if ((c - p).norm() <= coverage_radius_m) covered_.insert(CellKey(cx + dx, cy + dy));
        }
    }
  }
}

bool OverlapIndex::Covered(const Eigen::Vector2d& p) const {
  if (covered_.empty()) return true;
  return covered_.count(CellKey(static_cast<int64_t>(std::floor(p.x() / coverage_cell_m_)),
                                static_cast<int64_t>(std::floor(p.y() / coverage_cell_m_)))) > 0;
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

double OverlapIndex::CoveredRatio(const std::vector<LineFeature>& source, const AssociationOptions& options,
                                  double* covered_fraction) const {
  std::vector<int32_t> stamp(lines_.size(), -1);
  std::vector<int32_t> scratch;
  double all = 0.0, total = 0.0, merged = 0.0;
  for (size_t j = 0; j < source.size(); ++j) {
    const LineFeature& l = source[j];
    const double weight = l.Length() * static_cast<double>(l.confidence);
    if (weight <= 0.0) continue;
    all += weight;
    if (!Covered(0.5 * (l.p0 + l.p1))) continue;
    total += weight;
    if (Matches(l, options, &stamp, static_cast<int32_t>(j), &scratch)) merged += weight;
  }
  if (covered_fraction) *covered_fraction = all > 0.0 ? total / all : 0.0;
  return total > 0.0 ? merged / total : 0.0;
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
