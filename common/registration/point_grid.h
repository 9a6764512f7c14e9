// Exact nearest-neighbour search over 2D points with a uniform grid (CSR cells, ring search).
// For dense contour points (a few per 10 cm cell) a query touches ~9 cells and is several
// times cheaper than a kd-tree query; building it is a counting sort. Frame: that of the
// points. Units: metres. Thread safety: immutable after Build(); const queries are safe.
#pragma once

#include <climits>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace lessmap {

class PointGrid {
 public:
  // Labels returned by NearestLabel() when no point lies within the radius.
  static constexpr int32_t kNoPoint = INT32_MIN;

  // Indexes `points` (copied). `cell_m` ~ a few point spacings. `labels` (optional, one per
  // point, any value above kNoPoint + 2) enables NearestLabel().
  void Build(const std::vector<Eigen::Vector2d>& points, double cell_m = 0.1,
             const std::vector<int32_t>* labels = nullptr);

  // Index (into the Build() input) of the nearest point within `max_distance_m`, or -1.
  // Ties go to the first point scanned; the distance is exact.
  int Nearest(const Eigen::Vector2d& p, double max_distance_m) const {
    const int k = NearestSorted(p, max_distance_m);
    return k >= 0 ? original_[k] : -1;
  }

  // The label of the nearest point within `max_distance_m` (kNoPoint if none), exactly as
  // labels[Nearest(p, r)], but O(1) where it can be: a cell whose 7x7 neighbourhood holds
  // points of one label only, and some of them in its 3x3 neighbourhood, answers that label
  // for any query inside it (the nearest point is then at most 2 sqrt(2) cells away, every
  // other point at least 3 cells). Needs labels at Build(), else answers kNoPoint.
  int32_t NearestLabel(const Eigen::Vector2d& p, double max_distance_m) const;

  size_t size() const { return pts_.size(); }

 private:
  static constexpr int32_t kMixed = INT32_MIN + 1;  // cell label table: search needed
  static constexpr int32_t kEmpty = INT32_MIN + 2;  // (during Build only)
  int NearestSorted(const Eigen::Vector2d& p, double max_distance_m) const;
  void BuildLabelTable(const std::vector<int32_t>& labels);

  double cell_ = 0.1, inv_cell_ = 10.0;
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();
  int nx_ = 0, ny_ = 0;
  std::vector<int32_t> cell_begin_;   // nx*ny + 1
  std::vector<Eigen::Vector2d> pts_;  // sorted by cell
  std::vector<int32_t> original_;     // sorted index -> Build() index
  std::vector<int32_t> labels_;       // sorted order, when labelled
  std::vector<int32_t> cell_label_;   // per cell: the one possible nearest label, or kMixed
};

}  // namespace lessmap
