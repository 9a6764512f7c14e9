// A spatial hash (dense grid, CSR) over line segments: each cell lists every segment that
// passes within `reach_m` of the cell. Answers "which segments may lie within reach of this
// point" in O(1). Used by lines-only registration targets (map tiles, fused keyframes) and by
// the overlap ratio. Frame: whatever frame the lines are in. Units: metres.
//
// Thread safety: immutable after Build(); concurrent const queries are safe.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/features.h"

namespace lessmap {

class SegmentIndex {
 public:
  struct Range {
    const int32_t* begin = nullptr;
    const int32_t* end = nullptr;
  };

  // Indexes `lines` (not retained: endpoints are copied). `build_hash` false keeps only the
  // per-segment geometry (SegmentDistanceSq) without the grid.
  void Build(const std::vector<LineFeature>& lines, double cell_m, double reach_m,
             bool build_hash = true);

  // Indices of segments that may lie within `reach_m` of `p` (a superset); empty outside.
  Range Candidates(const Eigen::Vector2d& p) const;
  // Appends to `out` the indices of segments that may lie within `reach_m` of any point of
  // the segment a-b, each once. `stamp` is scratch of size() entries owned by the caller,
  // `stamp_value` a value not yet used in it.
  void CandidatesAlong(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                       std::vector<int32_t>* stamp, int32_t stamp_value,
                       std::vector<int32_t>* out) const;

  // Squared distance from `p` to segment `i`.
  double SegmentDistanceSq(int32_t i, const Eigen::Vector2d& p) const {
    const Seg& s = segs_[i];
    const double u = std::clamp(s.dir.dot(p - s.p0), 0.0, s.len);
    return (s.p0 + u * s.dir - p).squaredNorm();
  }
  size_t size() const { return segs_.size(); }
  double cell_m() const { return cell_; }

 private:
  struct Seg {
    Eigen::Vector2d p0, dir;
    double len;
  };
  std::vector<Seg> segs_;
  double cell_ = 0.5, reach_ = 0.5;
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();
  int nx_ = 0, ny_ = 0;
  std::vector<int32_t> cell_begin_;  // nx*ny + 1
  std::vector<int32_t> cell_items_;
};

}  // namespace lessmap
