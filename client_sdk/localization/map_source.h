// Where the localizer reads the prior map: a local map file or the server through the tile
// cache. One interface, so the localizer cannot tell a remote map from a local one.
// Frames: world W of the site, metres.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "common/map/map_file.h"
#include "common/map/map_line.h"

namespace lessmap {

// The published map lines of the tiles around a point, with a signature that changes
// whenever the set of tiles or any tile's version changes (callers cache derived indices).
struct MapView {
  std::vector<MapLine> lines;
  uint64_t signature = 0;
  bool from_cache_only = false;  // served without reaching the server (offline)
};

class MapSource {
 public:
  virtual ~MapSource() = default;
  // Tiles intersecting the square of half-size `radius_m` around `center`.
  virtual absl::StatusOr<MapView> Query(const Eigen::Vector2d& center, double radius_m) = 0;
  virtual std::string Describe() const = 0;
};

// A map file held in memory. Tentative lines are not served.
std::unique_ptr<MapSource> CreateFileMapSource(MapFile map);
absl::StatusOr<std::unique_ptr<MapSource>> OpenFileMapSource(const std::string& lmap_path);

// Signature of a tile set: order-independent hash of (key, version).
uint64_t TileSetSignature(const std::vector<const Tile*>& tiles);
// The view of a tile set: its published (non-tentative) lines and its signature.
MapView MapViewFromTiles(const std::vector<const Tile*>& tiles);

}  // namespace lessmap
