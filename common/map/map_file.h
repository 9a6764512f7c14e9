// The `.lmap` map file: one site's tiles in one file (DESIGN.md sections 10 and 16), and
// GeoJSON export of map lines.
//
// Layout (little-endian): magic "LMAP", u32 format version, u32 site length + site bytes,
// f64 tile size (m), u32 tile count, then per tile: i32 level, i32 ix, i32 iy,
// u32 length + EncodeTile bytes; finally u32 CRC-32 of everything before it.
// Thread safety: pure functions; the file is written to a temporary and renamed.
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/io/geojson.h"
#include "common/map/map_line.h"

namespace lessmap {

struct MapFile {
  std::string site;
  double tile_size_m = kDefaultTileSizeM;
  std::vector<Tile> tiles;  // keys must carry `site`
};

// Tiles a site's lines (long lines split at tile borders, each piece in the tile of its
// midpoint) into a map file at `version`. `tile_bytes`, if given, receives the summed size of
// the encoded tiles: the map size as served.
MapFile MapFileFromLines(const std::vector<MapLine>& lines, const std::string& site, int32_t level,
                         double tile_size_m, int64_t version = 1, size_t* tile_bytes = nullptr);

std::string SerializeMapFile(const MapFile& map);
absl::StatusOr<MapFile> ParseMapFile(std::string_view bytes);
absl::Status WriteMapFile(const MapFile& map, const std::string& path);
absl::StatusOr<MapFile> ReadMapFile(const std::string& path);

// One LineString feature per line; properties: id, class ("white"/"yellow"), confidence
// (probability from log-odds), log_odds, observations, tentative, level, first_version,
// last_version. Tentative lines are skipped unless `include_tentative`.
std::vector<GeoFeature> MapLinesToGeoFeatures(const std::vector<Tile>& tiles,
                                              bool include_tentative = false);

// CRC-32 (IEEE), used by the map file and the server's audit records.
uint32_t Crc32(std::string_view data);

}  // namespace lessmap
