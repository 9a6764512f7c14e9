#include "common/map/map_line.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/fusion/log_odds.h"

namespace lessmap {

LineFeature ToLineFeature(const MapLine& line) {
  LineFeature f;
  f.p0 = line.p0;
  f.p1 = line.p1;
  f.normal = line.normal;
  f.label = line.label;
  f.confidence = static_cast<float>(ProbabilityFromLogOdds(line.log_odds));
  f.point_count = line.observations;
  return f;
}

MapLine FromLineFeature(const LineFeature& feature, uint64_t id, double log_odds,
                        int32_t observations) {
  MapLine m;
  m.id = id;
  m.p0 = feature.p0;
  m.p1 = feature.p1;
  m.normal = feature.normal;
  m.label = feature.label;
  m.log_odds = log_odds;
  m.observations = observations;
  return m;
}

std::string TileKey::ToString() const { return absl::StrCat(site, "/", level, "/", ix, "/", iy); }

TileKey TileKeyForPoint(const std::string& site, int32_t level, const Eigen::Vector2d& p,
                        double tile_size_m) {
  TileKey k;
  k.site = site;
  k.level = level;
  k.ix = static_cast<int32_t>(std::floor(p.x() / tile_size_m));
  k.iy = static_cast<int32_t>(std::floor(p.y() / tile_size_m));
  return k;
}

std::vector<MapLine> SplitAtTileBorders(const MapLine& line, double tile_size_m,
                                        double min_piece_m) {
  const Eigen::Vector2d d = line.p1 - line.p0;
  // Parameters t in (0, 1) where the segment crosses x = k*size or y = k*size.
  std::vector<double> ts = {0.0, 1.0};
  for (int axis = 0; axis < 2; ++axis) {
    if (std::abs(d[axis]) < 1e-12) continue;
    const double a = std::min(line.p0[axis], line.p1[axis]);
    const double b = std::max(line.p0[axis], line.p1[axis]);
    for (double k = std::floor(a / tile_size_m) + 1; k * tile_size_m < b; k += 1.0) {
      const double t = (k * tile_size_m - line.p0[axis]) / d[axis];
      if (t > 0.0 && t < 1.0) ts.push_back(t);
    }
  }
  if (ts.size() == 2) return {line};
  std::sort(ts.begin(), ts.end());
  std::vector<MapLine> pieces;
  for (size_t i = 0; i + 1 < ts.size(); ++i) {
    MapLine piece = line;
    piece.p0 = line.p0 + ts[i] * d;
    piece.p1 = line.p0 + ts[i + 1] * d;
    if (piece.Length() < min_piece_m) continue;
    pieces.push_back(piece);
  }
  return pieces;
}

std::map<TileKey, std::vector<MapLine>> AssignToTiles(const std::vector<MapLine>& lines,
                                                      const std::string& site, int32_t level,
                                                      double tile_size_m) {
  std::map<TileKey, std::vector<MapLine>> out;
  for (const MapLine& line : lines) {
    for (const MapLine& piece : SplitAtTileBorders(line, tile_size_m)) {
      out[TileKeyForPoint(site, level, piece.Midpoint(), tile_size_m)].push_back(piece);
    }
  }
  return out;
}

}  // namespace lessmap
