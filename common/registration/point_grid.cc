#include "common/registration/point_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lessmap {
namespace {
constexpr double kMaxCells = 4e6;
}  // namespace

void PointGrid::Build(const std::vector<Eigen::Vector2d>& points, double cell_m,
                      const std::vector<int32_t>* labels) {
  pts_.clear();
  original_.clear();
  cell_begin_.clear();
  labels_.clear();
  cell_label_.clear();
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
  if (labels != nullptr && labels->size() == points.size()) BuildLabelTable(*labels);
}

void PointGrid::BuildLabelTable(const std::vector<int32_t>& labels) {
  labels_.resize(pts_.size());
  for (size_t k = 0; k < pts_.size(); ++k) labels_[k] = labels[original_[k]];
  const size_t cells = static_cast<size_t>(nx_) * ny_;
  cell_label_.assign(cells, kEmpty);
  std::vector<uint8_t> near(cells, 0);
  auto combine = [](int32_t a, int32_t b) { return a == kEmpty ? b : (a == b ? a : kMixed); };
  // Stamp each occupied cell's own label (or kMixed) onto its 7x7 neighbourhood, and its
  // occupancy onto its 3x3 neighbourhood. Only occupied cells cost anything.
  for (int cy = 0; cy < ny_; ++cy) {
    for (int cx = 0; cx < nx_; ++cx) {
      const size_t c = static_cast<size_t>(cy) * nx_ + cx;
      if (cell_begin_[c] == cell_begin_[c + 1]) continue;
      int32_t own = kEmpty;
      for (int32_t k = cell_begin_[c]; k < cell_begin_[c + 1]; ++k) own = combine(own, labels_[k]);
      for (int y = std::max(0, cy - 3); y <= std::min(ny_ - 1, cy + 3); ++y) {
        int32_t* row = cell_label_.data() + static_cast<size_t>(y) * nx_;
        for (int x = std::max(0, cx - 3); x <= std::min(nx_ - 1, cx + 3); ++x)
          row[x] = combine(row[x], own);
      }
      for (int y = std::max(0, cy - 1); y <= std::min(ny_ - 1, cy + 1); ++y)
        for (int x = std::max(0, cx - 1); x <= std::min(nx_ - 1, cx + 1); ++x)
          near[static_cast<size_t>(y) * nx_ + x] = 1;
    }
  }
  for (size_t c = 0; c < cells; ++c)
    if (!near[c] || cell_label_[c] == kEmpty) cell_label_[c] = kMixed;
}

int32_t PointGrid::NearestLabel(const Eigen::Vector2d& p, double max_distance_m) const {
  if (labels_.empty()) return kNoPoint;
  // The table's answer holds for any radius that reaches 2 sqrt(2) cells.
  if (max_distance_m >= 2.8285 * cell_) {
    const double fx = (p.x() - origin_.x()) * inv_cell_, fy = (p.y() - origin_.y()) * inv_cell_;
    if (fx >= 0.0 && fy >= 0.0 && fx < nx_ && fy < ny_) {
      const int32_t l =
          cell_label_[static_cast<size_t>(static_cast<int>(fy)) * nx_ + static_cast<int>(fx)];
      if (l != kMixed) return l;
    }
  }
  const int k = NearestSorted(p, max_distance_m);
  return k >= 0 ? labels_[k] : kNoPoint;
}

int PointGrid::NearestSorted(const Eigen::Vector2d& p, double max_distance_m) const {
  if (nx_ == 0) return -1;
  const double fx = (p.x() - origin_.x()) * inv_cell_, fy = (p.y() - origin_.y()) * inv_cell_;
  const double max_cells = max_distance_m * inv_cell_;
  // Give up early when the query is further than the radius from the grid.
  if (fx < -max_cells - 1 || fy < -max_cells - 1 || fx > nx_ + max_cells || fy > ny_ + max_cells)
    return -1;
  const int cx = static_cast<int>(std::floor(fx)), cy = static_cast<int>(std::floor(fy));
  double best_sq = max_distance_m * max_distance_m;
  int best = -1;
  const Eigen::Vector2d* pts = pts_.data();
  const int32_t* begin = cell_begin_.data();
  auto scan_row = [&](int x0, int x1, int y) {  // cells x0..x1 of row y, clipped
    if (y < 0 || y >= ny_) return;
    x0 = std::max(x0, 0);
    x1 = std::min(x1, nx_ - 1);
    if (x0 > x1) return;
    const size_t row = static_cast<size_t>(y) * nx_;
    // Cells of one row are contiguous in the sorted order: one run of points.
    const int32_t k1 = begin[row + x1 + 1];
    for (int32_t k = begin[row + x0]; k < k1; ++k) {
      const double d = (pts[k] - p).squaredNorm();
      if (d < best_sq) {
        best_sq = d;
        best = k;
      }
    }
  };
  // First the 2x2 block of cells around the query's quadrant: every point within half a cell
  // (or more, up to the block border) of the query lies in it, which answers almost every
  // query next to a contour with four cells instead of nine.
  const int qx = fx - cx < 0.5 ? cx - 1 : cx, qy = fy - cy < 0.5 ? cy - 1 : cy;
  scan_row(qx, qx + 1, qy);
  scan_row(qx, qx + 1, qy + 1);
  const double block_reach =
      std::min(std::min(fx - qx, qx + 2 - fx), std::min(fy - qy, qy + 2 - fy)) * cell_;
  if (best >= 0 && best_sq <= block_reach * block_reach) return best;
  if (block_reach > max_distance_m) return best;
  // Otherwise rings around the query's cell. Ring r + 1 lies at least r + border cells away
  // (border: distance from p to its own cell's border), the exact stopping rule.
  const double border =
      std::max(0.0, std::min(std::min(fx - cx, cx + 1 - fx), std::min(fy - cy, cy + 1 - fy)));
  const int max_ring = static_cast<int>(std::ceil(max_cells)) + 1;
  for (int r = 1; r <= max_ring; ++r) {
    if (r == 1) {
      // Ring 0 and 1 together (the 3x3 block); re-scanning block cells is harmless.
      for (int y = cy - 1; y <= cy + 1; ++y) scan_row(cx - 1, cx + 1, y);
    } else {
      scan_row(cx - r, cx + r, cy - r);
      scan_row(cx - r, cx + r, cy + r);
      for (int y = cy - r + 1; y <= cy + r - 1; ++y) {
        scan_row(cx - r, cx - r, y);
        scan_row(cx + r, cx + r, y);
      }
    }
    const double reach = (r + border) * cell_;
    if (best >= 0 && best_sq <= reach * reach) break;
    if (reach > max_distance_m) break;
  }
  return best;
}

}  // namespace lessmap
