// The vehicle's tile cache (DESIGN.md section 14): the tiles of one site level as last served,
// in memory and (optionally) on disk so a restart without network still localizes.
//
// On disk, under `dir`: `meta` (site, level, tile size) and one file per tile,
// `L<level>_<ix>_<iy>.tile` = "LMTC" + int64 version (little-endian) + the tile codec bytes
// exactly as served (common/map/tile_codec.h). Each file is written atomically (temporary,
// fsync, rename). Unreadable or corrupt files are removed at Open and counted.
//
// Frames: world W of the site, metres. Thread safety: all methods are thread safe (one
// internal mutex); Lines() copies out, so readers never see a tile half-replaced.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "client_sdk/localization/map_source.h"
#include "common/map/map_line.h"

namespace lessmap::net {

struct TileVersion {
  int32_t ix = 0;
  int32_t iy = 0;
  int64_t version = 0;
};

class TileCache {
 public:
  // `dir` empty: memory only. Otherwise created if missing; tiles of a different site,
  // level or tile size found there are discarded.
  static absl::StatusOr<std::unique_ptr<TileCache>> Open(const std::string& dir,
                                                         const std::string& site, int32_t level,
                                                         double default_tile_size_m = kDefaultTileSizeM,
                                                         bool fsync = true);

  // Tile size as last told by the server (persisted), else the default.
  double tile_size_m() const;
  // A changed tile size discards every cached tile (their keys mean other squares now).
  absl::Status SetTileSize(double tile_size_m);

  // Cached tiles whose square intersects the disc (the server's range test).
  std::vector<TileVersion> KnownInDisc(const Eigen::Vector2d& center, double radius_m) const;
  // Decodes and stores a served tile (replacing any older one). INVALID_ARGUMENT / DATA_LOSS
  // for a corrupt codec; the cache is unchanged then.
  absl::Status Put(int32_t ix, int32_t iy, int64_t version, const std::string& codec);
  absl::Status Drop(int32_t ix, int32_t iy);

  // Published lines of the cached tiles intersecting the square of half-size `radius_m`
  // around `center`, with the tile-set signature (map_source.h). from_cache_only is false;
  // the map source sets it.
  MapView Query(const Eigen::Vector2d& center, double radius_m) const;

  size_t size() const;
  int64_t version_of(int32_t ix, int32_t iy) const;  // -1 when not cached
  int corrupt_files_removed() const { return corrupt_removed_; }
  const std::string& site() const { return site_; }

 private:
  TileCache(std::string dir, std::string site, int32_t level, double tile_size_m, bool fsync)
      : dir_(std::move(dir)), site_(std::move(site)), level_(level), tile_size_m_(tile_size_m),
        fsync_(fsync) {}
  absl::Status Load();
  absl::Status WriteMeta() const;
  std::string TilePath(int32_t ix, int32_t iy) const;

  const std::string dir_;
  const std::string site_;
  const int32_t level_;
  double tile_size_m_;
  const bool fsync_;
  int corrupt_removed_ = 0;
  mutable std::mutex mu_;
  std::map<std::pair<int32_t, int32_t>, Tile> tiles_;
};

}  // namespace lessmap::net
