#include "common/registration/point_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lessmap {
namespace {
constexpr double kMaxCells = 4e6;
}  // namespace

void PointGrid::Build(const std::vector<Eigen::Vector2d>& points, double cell_m) {
  pts_.clear();
  original_.clear();
  cell_begin_.clear();
  nx_ = ny_ = 0;
  if (points.empty()) return;
  Eigen::Vector2d lo = points.front(), hi = points.front();
  for (const Eigen::Vector2d& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  cell_ = cell_m;
  while ((hi.x() - lo.x() + cell_) / cell_ * (hi.y() - lo.y() + cell_) / cell_ > kMaxCells)
    cell_ *= 2.0;
  inv_cell_ = 1.0 / cell_;
  origin_ = lo;
  nx_ = static_cast<int>((hi.x() - lo.x()) * inv_cell_) + 1;
  ny_ = static_cast<int>((hi.y() - lo.y()) * inv_cell_) + 1;
  cell_begin_.assign(static_cast<size_t>(nx_) * ny_ + 1, 0);
  std::vector<int32_t> cell_of(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const int cx = std::min(nx_ - 1, static_cast<int>((points[i].x() - origin_.x()) * inv_cell_));
    const int cy = std::min(ny_ - 1, static_cast<int>((points[i].y() - origin_.y()) * inv_cell_));
    cell_of[i] = cy * nx_ + cx;
    ++cell_begin_[cell_of[i] + 1];
  }
  for (size_t c = 1; c < cell_begin_.size(); ++c) cell_begin_[c] += cell_begin_[c - 1];
  pts_.resize(points.size());
  original_.resize(points.size());
  std::vector<int32_t> fill(cell_begin_.begin(), cell_begin_.end() - 1);
  for (size_t i = 0; i < points.size(); ++i) {
    const int32_t k = fill[cell_of[i]]++;
    pts_[k] = points[i];
    original_[k] = static_cast<int32_t>(i);
  }
}

int PointGrid::Nearest(const Eigen::Vector2d& p, double max_distance_m) const {
  if (nx_ == 0) return -1;
  const double fx = (p.x() - origin_.x()) * inv_cell_, fy = (p.y() - origin_.y()) * inv_cell_;
  const double max_cells = max_distance_m * inv_cell_;
  // Give up early when the query is further than the radius from the grid.
  if (fx < -max_cells - 1 || fy < -max_cells - 1 || fx > nx_ + max_cells || fy > ny_ + max_cells)
    return -1;
  const int cx = static_cast<int>(std::floor(fx)), cy = static_cast<int>(std::floor(fy));
  double best_sq = max_distance_m * max_distance_m;
  int best = -1;
  auto scan = [&](int x, int y) {
    if (x < 0 || y < 0 || x >= nx_ || y >= ny_) return;
    const size_t c = static_cast<size_t>(y) * nx_ + x;
    for (int32_t k = cell_begin_[c]; k < cell_begin_[c + 1]; ++k) {
      const double d = (pts_[k] - p).squaredNorm();
      if (d < best_sq) {
        best_sq = d;
        best = k;
      }
    }
  };
  // Distance (in cells) from p to the border of its own cell: ring r + 1 lies at least
  // r + border cells away, which lets most queries stop after their own cell.
  const double border = std::max(0.0, std::min(std::min(fx - cx, cx + 1 - fx), std::min(fy - cy, cy + 1 - fy)));
  const int max_ring = static_cast<int>(std::ceil(max_cells)) + 1;
  for (int r = 0; r <= max_ring; ++r) {
    if (r == 0) {
      scan(cx, cy);
    } else {
      for (int x = cx - r; x <= cx + r; ++x) {
        scan(x, cy - r);
        scan(x, cy + r);
      }
      for (int y = cy - r + 1; y <= cy + r - 1; ++y) {
        scan(cx - r, y);
        scan(cx + r, y);
      }
    }
    const double reach = (r + border) * cell_;
    if (best >= 0 && best_sq <= reach * reach) break;
    if (reach > max_distance_m) break;
  }
  return best >= 0 ? original_[best] : -1;
}

}  // namespace lessmap
