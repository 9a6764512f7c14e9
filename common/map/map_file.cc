#include "common/map/map_file.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "common/fusion/log_odds.h"
#include "common/map/tile_codec.h"
#include "common/util/status_macros.h"

namespace lessmap {
namespace {

constexpr char kMagic[4] = {'L', 'M', 'A', 'P'};
constexpr uint32_t kFormatVersion = 1;

template <typename T>
void Put(std::string* out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out->append(b, sizeof(T));
}

class Cursor {
 public:
  explicit Cursor(std::string_view d) : d_(d) {}
  template <typename T>
  bool Get(T* v) {
    if (d_.size() - pos_ < sizeof(T)) return false;
    std::memcpy(v, d_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool Bytes(size_t n, std::string_view* v) {
    if (d_.size() - pos_ < n) return false;
    *v = d_.substr(pos_, n);
    pos_ += n;
    return true;
  }
  size_t pos() const { return pos_; }

 private:
  std::string_view d_;
  size_t pos_ = 0;
};

absl::Status Bad(const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("map file: corrupt or truncated ", what));
}

}  // namespace

uint32_t Crc32(std::string_view data) {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  uint32_t c = 0xFFFFFFFFu;
  for (unsigned char ch : data) c = table[(c ^ ch) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::string SerializeMapFile(const MapFile& map) {
  std::string out(kMagic, sizeof(kMagic));
  Put<uint32_t>(&out, kFormatVersion);
  Put<uint32_t>(&out, static_cast<uint32_t>(map.site.size()));
  out += map.site;
  Put<double>(&out, map.tile_size_m);
  Put<uint32_t>(&out, static_cast<uint32_t>(map.tiles.size()));
  for (const Tile& t : map.tiles) {
    Put<int32_t>(&out, t.key.level);
    Put<int32_t>(&out, t.key.ix);
    Put<int32_t>(&out, t.key.iy);
    const std::string bytes = EncodeTile(t);
    Put<uint32_t>(&out, static_cast<uint32_t>(bytes.size()));
    out += bytes;
  }
  Put<uint32_t>(&out, Crc32(out));
  return out;
}

absl::StatusOr<MapFile> ParseMapFile(std::string_view bytes) {
  if (bytes.size() < sizeof(kMagic) + 4 || std::memcmp(bytes.data(), kMagic, 4) != 0) {
    return Bad("header (not an .lmap file)");
  }
  uint32_t stored_crc;
  std::memcpy(&stored_crc, bytes.data() + bytes.size() - 4, 4);
  const std::string_view body = bytes.substr(0, bytes.size() - 4);
  if (Crc32(body) != stored_crc) return absl::DataLossError("map file: checksum mismatch");
  Cursor c(body);
  std::string_view magic, site;
  uint32_t version, site_len, count;
  MapFile map;
  if (!c.Bytes(4, &magic) || !c.Get(&version)) return Bad("header");
  if (version != kFormatVersion) {
    return absl::InvalidArgumentError(absl::StrCat("map file: unsupported format version ", version));
  }
  if (!c.Get(&site_len) || site_len > 1024 || !c.Bytes(site_len, &site)) return Bad("site");
  map.site = std::string(site);
  if (!c.Get(&map.tile_size_m) || !std::isfinite(map.tile_size_m) || map.tile_size_m <= 0) {
    return Bad("tile size");
  }
  if (!c.Get(&count) || count > body.size() / 16) return Bad("tile count");
  for (uint32_t i = 0; i < count; ++i) {
    int32_t level, ix, iy;
    uint32_t len;
    std::string_view tb;
    if (!c.Get(&level) || !c.Get(&ix) || !c.Get(&iy) || !c.Get(&len) || !c.Bytes(len, &tb)) {
      return Bad(absl::StrCat("tile record ", i));
    }
    ASSIGN_OR_RETURN(Tile tile, DecodeTile(tb));
    if (tile.key.level != level || tile.key.ix != ix || tile.key.iy != iy ||
        tile.key.site != map.site) {
      return Bad(absl::StrCat("tile record ", i, " (key mismatch)"));
    }
    map.tiles.push_back(std::move(tile));
  }
  if (c.pos() != body.size()) return Bad("file (trailing bytes)");
  return map;
}

absl::Status WriteMapFile(const MapFile& map, const std::string& path) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return absl::PermissionDeniedError(absl::StrCat("cannot write ", tmp));
    const std::string bytes = SerializeMapFile(map);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!f) return absl::InternalError(absl::StrCat("write failed: ", tmp));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    return absl::InternalError(absl::StrCat("cannot rename ", tmp, " to ", path));
  }
  return absl::OkStatus();
}

absl::StatusOr<MapFile> ReadMapFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return absl::NotFoundError(absl::StrCat("cannot open map file ", path));
  std::stringstream ss;
  ss << f.rdbuf();
  return ParseMapFile(ss.str());
}

std::vector<GeoFeature> MapLinesToGeoFeatures(const std::vector<Tile>& tiles,
                                              bool include_tentative) {
  std::vector<GeoFeature> out;
  for (const Tile& t : tiles) {
    for (const MapLine& l : t.lines) {
      if (l.tentative && !include_tentative) continue;
      GeoFeature f;
      f.type = GeoFeature::Type::kLineString;
      f.rings = {{l.p0, l.p1}};
      f.properties = {{"id", l.id},
                      {"class", l.label == Label::kYellowPaint ? "yellow" : "white"},
                      {"confidence", ProbabilityFromLogOdds(l.log_odds)},
                      {"log_odds", l.log_odds},
                      {"observations", l.observations},
                      {"tentative", l.tentative},
                      {"level", t.key.level},
                      {"first_version", l.first_version},
                      {"last_version", l.last_version}};
      out.push_back(std::move(f));
    }
  }
  return out;
}

MapFile MapFileFromLines(const std::vector<MapLine>& lines, const std::string& site, int32_t level,
                         double tile_size_m, int64_t version, size_t* tile_bytes) {
  MapFile map;
  map.site = site;
  map.tile_size_m = tile_size_m;
  size_t bytes = 0;
  for (auto& [key, tile_lines] : AssignToTiles(lines, site, level, tile_size_m)) {
    Tile tile;
    tile.key = key;
    tile.size_m = tile_size_m;
    tile.version = version;
    tile.lines = tile_lines;
    bytes += EncodeTile(tile).size();
    map.tiles.push_back(std::move(tile));
  }
  if (tile_bytes) *tile_bytes = bytes;
  return map;
}

}  // namespace lessmap
