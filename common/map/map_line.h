// The map model of DESIGN.md section 10: map lines in the world frame W of one site and
// level, grouped into square tiles. Plain value types; no synchronization (callers own them).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/features.h"

namespace lessmap {

constexpr double kDefaultTileSizeM = 32.0;

// One marking edge of the global map. Positions are world frame W, metres.
struct MapLine {
  uint64_t id = 0;                                    // unique per site, never reused
  Eigen::Vector2d p0 = Eigen::Vector2d::Zero();       // endpoints, W, metres
  Eigen::Vector2d p1 = Eigen::Vector2d::Zero();
  Eigen::Vector2d normal = Eigen::Vector2d::UnitY();  // unit, outward from the marking
  Label label = Label::kWhitePaint;
  double log_odds = 0.0;       // accumulated confidence, eq. (6)
  int32_t observations = 0;    // number of uploaded observations merged into it
  int64_t first_version = 0;   // site version that created it
  int64_t last_version = 0;    // site version that last changed it
  bool tentative = true;       // not yet published (served) to vehicles

  double Length() const { return (p1 - p0).norm(); }
  Eigen::Vector2d Midpoint() const { return 0.5 * (p0 + p1); }
};

// The map line as a feature for association and registration (confidence = probability of
// its log-odds). Frames are unchanged.
LineFeature ToLineFeature(const MapLine& line);
// A new map line from a feature; log_odds and observation count from the arguments.
MapLine FromLineFeature(const LineFeature& feature, uint64_t id, double log_odds,
                        int32_t observations);

// A tile: key (site, level, ix, iy); the square [ix*size, (ix+1)*size) x [iy*size, ...).
struct TileKey {
  std::string site;
  int32_t level = 0;
  int32_t ix = 0;
  int32_t iy = 0;

  auto Tied() const { return std::tie(site, level, ix, iy); }
  bool operator<(const TileKey& o) const { return Tied() < o.Tied(); }
  bool operator==(const TileKey& o) const { return Tied() == o.Tied(); }
  bool operator!=(const TileKey& o) const { return !(*this == o); }
  std::string ToString() const;  // "site/level/ix/iy"
};

struct Tile {
  TileKey key;
  double size_m = kDefaultTileSizeM;
  int64_t version = 0;  // site version that last changed this tile
  std::vector<MapLine> lines;

  Eigen::Vector2d Origin() const { return Eigen::Vector2d(key.ix * size_m, key.iy * size_m); }
};

// ix = floor(x / size), iy = floor(y / size).
TileKey TileKeyForPoint(const std::string& site, int32_t level, const Eigen::Vector2d& p_world,
                        double tile_size_m);

// Splits `line` where it crosses tile borders; every piece keeps the line's attributes
// (including id: callers that need unique ids renumber the extra pieces). Pieces shorter
// than `min_piece_m` are dropped. A line inside one tile comes back unchanged.
std::vector<MapLine> SplitAtTileBorders(const MapLine& line, double tile_size_m,
                                        double min_piece_m = 0.01);

// Splits long lines and groups the pieces by the tile of their midpoint.
std::map<TileKey, std::vector<MapLine>> AssignToTiles(const std::vector<MapLine>& lines,
                                                      const std::string& site, int32_t level,
                                                      double tile_size_m);

}  // namespace lessmap
