// The tile codec (DESIGN.md section 10): the map's storage AND wire format, one per project.
//
// Layout before compression (all integers zig-zag varints unless noted):
//   magic "LMT" + format byte (2), site (length + bytes), level, ix, iy, tile size (mm),
//   tile version, line count, then ten columns, each one field over all lines in canonical
//   order (sorted by quantized p0): p0 - previous p0 (x column, then y; mm, relative to the
//   tile origin for the first line), p1 - p0 (x, y; mm), flags (label << 2 | tentative << 1 |
//   normal-side bit, unsigned), log-odds (1/64 units), observations (unsigned),
//   id - previous id, version - last_version, last_version - first_version.
//   Format 1 (the same fields line by line) still decodes.
// The whole is one zstd frame with a content checksum.
//
// The normal is stored as one bit: which side of p0->p1 it points to; decoding restores the
// exact unit perpendicular. Coordinates are quantized to 1 mm, log-odds to 1/64.
// Thread safety: pure functions.
#pragma once

#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "common/map/map_line.h"

namespace lessmap {

constexpr double kTileCoordQuantumM = 0.001;
constexpr double kTileLogOddsQuantum = 1.0 / 64.0;
// Decoding refuses tiles larger than this (uncompressed bytes) or with more lines.
constexpr size_t kMaxDecodedTileBytes = 64u << 20;
constexpr size_t kMaxLinesPerTile = 1u << 20;

// Encodes `tile`. Non-finite values are written as 0; callers validate inputs first.
std::string EncodeTile(const Tile& tile);
// Decodes bytes from EncodeTile. Truncated, corrupt or out-of-range input gives
// INVALID_ARGUMENT (DATA_LOSS for a failed checksum); it never crashes. The lines come back
// in the codec's canonical order.
absl::StatusOr<Tile> DecodeTile(std::string_view bytes);

// The values a line has after one encode/decode (quantized coordinates, normal, log-odds).
// Merge code applies this so the map in memory equals the map in the store.
MapLine QuantizeLine(const MapLine& line, const Eigen::Vector2d& tile_origin);

}  // namespace lessmap
