#include "common/map/keyframe.h"

#include <algorithm>
#include <cmath>

namespace lessmap {

bool ObservedMask::Observed(const Eigen::Vector2d& p) const {
  if (empty() || cell_size_m <= 0.0) return false;
  const double cx = std::floor((p.x() - origin.x()) / cell_size_m);
  const double cy = std::floor((p.y() - origin.y()) / cell_size_m);
  if (!(cx >= 0 && cy >= 0 && cx < width && cy < height)) return false;
  const size_t i = static_cast<size_t>(cy) * static_cast<size_t>(width) + static_cast<size_t>(cx);
  if (i / 8 >= bits.size()) return false;
  return (bits[i / 8] >> (i % 8)) & 1u;
}

void ObservedMask::Set(int32_t col, int32_t row, bool seen) {
  if (col < 0 || row < 0 || col >= width || row >= height) return;
  const size_t i = static_cast<size_t>(row) * static_cast<size_t>(width) + static_cast<size_t>(col);
  if (bits.size() <= i / 8) bits.resize(i / 8 + 1, 0);
  if (seen) {
    bits[i / 8] |= static_cast<uint8_t>(1u << (i % 8));
  } else {
    bits[i / 8] &= static_cast<uint8_t>(~(1u << (i % 8)));
  }
}

double ObservedMask::FractionObserved(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1,
                                      double step_m) const {
  const double len = (p1 - p0).norm();
  const int n = std::max(2, static_cast<int>(std::ceil(len / step_m)) + 1);
  int seen = 0;
  for (int i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / (n - 1);
    if (Observed(p0 + t * (p1 - p0))) ++seen;
  }
  return static_cast<double>(seen) / n;
}

ObservedMask ObservedMask::Covering(const Eigen::Vector2d& min, const Eigen::Vector2d& max,
                                    double cell_size_m) {
  ObservedMask m;
  m.origin = min;
  m.cell_size_m = cell_size_m;
  m.width = std::max(1, static_cast<int32_t>(std::ceil((max.x() - min.x()) / cell_size_m)));
  m.height = std::max(1, static_cast<int32_t>(std::ceil((max.y() - min.y()) / cell_size_m)));
  m.bits.assign((static_cast<size_t>(m.width) * m.height + 7) / 8, 0);
  return m;
}

}  // namespace lessmap
