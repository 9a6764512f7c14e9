// Exact nearest-neighbour search over 2D points with a uniform grid (CSR cells, ring search).
// For dense contour points (a few per 10 cm cell) a query touches ~9 cells and is several
// times cheaper than a kd-tree query; building it is a counting sort. Frame: that of the
// points. Units: metres. Thread safety: immutable after Build(); const queries are safe.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace lessmap {

class PointGrid {
 public:
  // Indexes `points` (copied). `cell_m` ~ a few point spacings.
  void Build(const std::vector<Eigen::Vector2d>& points, double cell_m = 0.1);

  // Index (into the Build() input) of the nearest point within `max_distance_m`, or -1.
  // Ties go to the lower cell order; the distance is exact.
  int Nearest(const Eigen::Vector2d& p, double max_distance_m) const;

  size_t size() const { return pts_.size(); }

 private:
  double cell_ = 0.1, inv_cell_ = 10.0;
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();
  int nx_ = 0, ny_ = 0;
  std::vector<int32_t> cell_begin_;   // nx*ny + 1
  std::vector<Eigen::Vector2d> pts_;  // sorted by cell
  std::vector<int32_t> original_;     // sorted index -> Build() index
};

}  // namespace lessmap
