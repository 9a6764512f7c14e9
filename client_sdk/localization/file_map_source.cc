#include <cmath>
#include <functional>
#include <map>

#include "absl/strings/str_cat.h"
#include "client_sdk/localization/map_source.h"

namespace lessmap {
namespace {

class FileMapSource final : public MapSource {
 public:
  explicit FileMapSource(MapFile map) : map_(std::move(map)) {
    for (const Tile& t : map_.tiles) index_[{t.key.level, t.key.ix, t.key.iy}] = &t;
  }

  absl::StatusOr<MapView> Query(const Eigen::Vector2d& c, double r) override {
    if (!c.allFinite() || !(r > 0.0)) return absl::InvalidArgumentError("map query: bad centre or radius");
    const double s = map_.tile_size_m;
    std::vector<const Tile*> tiles;
    for (int ix = static_cast<int>(std::floor((c.x() - r) / s)); ix <= std::floor((c.x() + r) / s); ++ix)
      for (int iy = static_cast<int>(std::floor((c.y() - r) / s)); iy <= std::floor((c.y() + r) / s); ++iy) {
        auto it = index_.find({0, ix, iy});
        if (it != index_.end()) tiles.push_back(it->second);
      }
    return MapViewFromTiles(tiles);
  }

  std::string Describe() const override {
    return absl::StrCat("map file (site ", map_.site, ", ", map_.tiles.size(), " tiles)");
  }

 private:
  MapFile map_;
  std::map<std::tuple<int, int, int>, const Tile*> index_;
};

}  // namespace

uint64_t TileSetSignature(const std::vector<const Tile*>& tiles) {
  uint64_t sig = 0x9e3779b97f4a7c15ULL;
  for (const Tile* t : tiles) {
    uint64_t h = std::hash<std::string>()(t->key.ToString());
    h ^= static_cast<uint64_t>(t->version) * 0xff51afd7ed558ccdULL;
    sig += h * 0xc4ceb9fe1a85ec53ULL;  // sum: independent of order
  }
  return sig ^ tiles.size();
}

MapView MapViewFromTiles(const std::vector<const Tile*>& tiles) {
  MapView view;
  view.signature = TileSetSignature(tiles);
  for (const Tile* t : tiles)
    for (const MapLine& l : t->lines)
      if (!l.tentative) view.lines.push_back(l);
  return view;
}

std::unique_ptr<MapSource> CreateFileMapSource(MapFile map) {
  return std::make_unique<FileMapSource>(std::move(map));
}

absl::StatusOr<std::unique_ptr<MapSource>> OpenFileMapSource(const std::string& path) {
  auto map = ReadMapFile(path);
  if (!map.ok()) return map.status();
  return CreateFileMapSource(std::move(*map));
}

}  // namespace lessmap
