#include "common/registration/segment_index.h"

#include <cmath>
#include <limits>

namespace lessmap {
namespace {
constexpr double kMaxCells = 4e6;  // bounds memory for very large maps (cells grow instead)
}  // namespace

void SegmentIndex::Build(const std::vector<LineFeature>& lines, double cell_m, double reach_m,
                         bool build_hash) {
  segs_.clear();
  segs_.reserve(lines.size());
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::max());
  Eigen::Vector2d hi = -lo;
  for (const LineFeature& l : lines) {
    const Eigen::Vector2d d = l.p1 - l.p0;
    const double len = d.norm();
    const Eigen::Vector2d dir = len > 1e-12 ? Eigen::Vector2d(d / len) : Eigen::Vector2d::UnitX();
    segs_.push_back({l.p0, dir, len});
    lo = lo.cwiseMin(l.p0).cwiseMin(l.p1);
    hi = hi.cwiseMax(l.p0).cwiseMax(l.p1);
  }
  reach_ = reach_m;
  cell_ = cell_m;
  nx_ = ny_ = 0;
  cell_begin_.clear();
  cell_items_.clear();
  if (!build_hash || segs_.empty()) return;

  lo.array() -= reach_ + cell_;
  hi.array() += reach_ + cell_;
  while ((hi.x() - lo.x()) / cell_ * (hi.y() - lo.y()) / cell_ > kMaxCells) cell_ *= 2.0;
  origin_ = lo;
  nx_ = static_cast<int>(std::ceil((hi.x() - lo.x()) / cell_));
  ny_ = static_cast<int>(std::ceil((hi.y() - lo.y()) / cell_));
  cell_begin_.assign(static_cast<size_t>(nx_) * ny_ + 1, 0);

  // A cell holds a segment when the segment passes within reach of the cell (centre distance
  // <= reach + half diagonal). Two passes: count, then fill (CSR).
  const double half_diag = cell_ * std::sqrt(0.5);
  const double limit_sq = (reach_ + half_diag) * (reach_ + half_diag);
  auto for_cells = [&](size_t i, auto&& fn) {
    const Seg& s = segs_[i];
    const Eigen::Vector2d e = s.p0 + s.len * s.dir;
    const Eigen::Vector2d a = s.p0.cwiseMin(e).array() - reach_;
    const Eigen::Vector2d b = s.p0.cwiseMax(e).array() + reach_;
    const int x0 = std::max(0, static_cast<int>((a.x() - origin_.x()) / cell_));
    const int y0 = std::max(0, static_cast<int>((a.y() - origin_.y()) / cell_));
    const int x1 = std::min(nx_ - 1, static_cast<int>((b.x() - origin_.x()) / cell_));
    const int y1 = std::min(ny_ - 1, static_cast<int>((b.y() - origin_.y()) / cell_));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d c = origin_ + cell_ * Eigen::Vector2d(x + 0.5, y + 0.5);
        if (SegmentDistanceSq(static_cast<int32_t>(i), c) <= limit_sq)
          fn(static_cast<size_t>(y) * nx_ + x);
      }
    }
  };
  for (size_t i = 0; i < segs_.size(); ++i) for_cells(i, [&](size_t c) { ++cell_begin_[c + 1]; });
  for (size_t c = 1; c < cell_begin_.size(); ++c) cell_begin_[c] += cell_begin_[c - 1];
  cell_items_.resize(cell_begin_.back());
  std::vector<int32_t> fill(cell_begin_.begin(), cell_begin_.end() - 1);
  for (size_t i = 0; i < segs_.size(); ++i)
    for_cells(i, [&](size_t c) { cell_items_[fill[c]++] = static_cast<int32_t>(i); });
}

SegmentIndex::Range SegmentIndex::Candidates(const Eigen::Vector2d& p) const {
  Range r;
  if (nx_ == 0) return r;
  const double fx = (p.x() - origin_.x()) / cell_, fy = (p.y() - origin_.y()) / cell_;
  if (!(fx >= 0.0 && fy >= 0.0 && fx < nx_ && fy < ny_)) return r;
  const size_t c = static_cast<size_t>(static_cast<int>(fy)) * nx_ + static_cast<int>(fx);
  r.begin = cell_items_.data() + cell_begin_[c];
  r.end = cell_items_.data() + cell_begin_[c + 1];
  return r;
}

void SegmentIndex::CandidatesAlong(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                   std::vector<int32_t>* stamp, int32_t stamp_value,
                                   std::vector<int32_t>* out) const {
  const double len = (b - a).norm();
  // Samples at most half a cell apart: every cell the segment crosses is visited.
  const int steps = std::max(1, static_cast<int>(std::ceil(len / (0.5 * cell_))));
  for (int k = 0; k <= steps; ++k) {
    const Range r = Candidates(a + (b - a) * (static_cast<double>(k) / steps));
    for (const int32_t* it = r.begin; it != r.end; ++it) {
      if ((*stamp)[*it] == stamp_value) continue;
      (*stamp)[*it] = stamp_value;
      out->push_back(*it);
    }
  }
}

}  // namespace lessmap
