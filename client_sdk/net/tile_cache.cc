#include "client_sdk/net/tile_cache.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "client_sdk/net/durable_file.h"
#include "common/map/tile_codec.h"

namespace lessmap::net {
namespace fs = std::filesystem;
namespace {

constexpr char kMagic[4] = {'L', 'M', 'T', 'C'};

absl::StatusOr<Tile> DecodeServed(const std::string& codec, const TileKey& key, double size_m,
                                  int64_t version) {
  Tile t;
  if (!codec.empty()) {
    auto decoded = DecodeTile(codec);
    if (!decoded.ok()) return decoded.status();
    t = std::move(*decoded);
    if (t.key.ix != key.ix || t.key.iy != key.iy || t.key.level != key.level) {
      return absl::InvalidArgumentError(
          absl::StrCat("tile codec holds ", t.key.ToString(), ", expected ", key.ToString()));
    }
  }
  t.key = key;
  t.size_m = size_m;
  t.version = version;
  return t;
}

}  // namespace

absl::StatusOr<std::unique_ptr<TileCache>> TileCache::Open(const std::string& dir,
                                                           const std::string& site, int32_t level,
                                                           double default_tile_size_m, bool fsync) {
  if (site.empty()) return absl::InvalidArgumentError("tile cache: site is empty");
  if (!(default_tile_size_m > 0.0)) return absl::InvalidArgumentError("tile cache: bad tile size");
  std::unique_ptr<TileCache> c(new TileCache(dir, site, level, default_tile_size_m, fsync));
  if (!dir.empty()) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) return absl::InternalError(absl::StrCat("tile cache: cannot create ", dir, ": ", ec.message()));
    absl::Status st = c->Load();
    if (!st.ok()) return st;
  }
  return c;
}

std::string TileCache::TilePath(int32_t ix, int32_t iy) const {
  return absl::StrCat(dir_, "/L", level_, "_", ix, "_", iy, ".tile");
}

absl::Status TileCache::WriteMeta() const {
  if (dir_.empty()) return absl::OkStatus();
  std::ostringstream m;
  m.precision(17);
  m << site_ << "\n" << level_ << "\n" << tile_size_m_ << "\n";
  return WriteFileAtomic(dir_ + "/meta", m.str(), fsync_);
}

absl::Status TileCache::Load() {
  auto meta = ReadWholeFile(dir_ + "/meta");
  bool match = false;
  if (meta.ok()) {
    std::istringstream m(*meta);
    std::string site;
    int32_t level = 0;
    double size = 0.0;
    if (std::getline(m, site) && (m >> level >> size) && site == site_ && level == level_ && size > 0.0) {
      tile_size_m_ = size;
      match = true;
    }
  }
  for (const auto& entry : fs::directory_iterator(dir_)) {
    const std::string name = entry.path().filename().string();
    if (name.find(".tmp.") != std::string::npos) {  // a write interrupted by a crash
      fs::remove(entry.path());
      continue;
    }
    if (entry.path().extension() != ".tile") continue;
    int32_t level = 0, ix = 0, iy = 0;
    if (!match || std::sscanf(name.c_str(), "L%d_%d_%d.tile", &level, &ix, &iy) != 3 || level != level_) {
      fs::remove(entry.path());
      if (match) ++corrupt_removed_;
      continue;
    }
    auto bytes = ReadWholeFile(entry.path().string());
    absl::StatusOr<Tile> tile = absl::DataLossError("short file");
    if (bytes.ok() && bytes->size() >= 12 && std::memcmp(bytes->data(), kMagic, 4) == 0) {
      int64_t version = 0;
      std::memcpy(&version, bytes->data() + 4, 8);
      tile = DecodeServed(bytes->substr(12), TileKey{site_, level_, ix, iy}, tile_size_m_, version);
    }
    if (!tile.ok()) {
      fs::remove(entry.path());
      ++corrupt_removed_;
      continue;
    }
    tiles_[{ix, iy}] = std::move(*tile);
  }
  return match ? absl::OkStatus() : WriteMeta();
}

double TileCache::tile_size_m() const {
  std::lock_guard<std::mutex> lock(mu_);
  return tile_size_m_;
}

absl::Status TileCache::SetTileSize(double size) {
  if (!(size > 0.0) || !std::isfinite(size)) return absl::InvalidArgumentError("tile size must be > 0");
  std::lock_guard<std::mutex> lock(mu_);
  if (size == tile_size_m_) return absl::OkStatus();
  for (const auto& [k, t] : tiles_) {
    if (!dir_.empty()) RemoveFileDurable(TilePath(k.first, k.second), false).IgnoreError();
  }
  tiles_.clear();
  tile_size_m_ = size;
  return WriteMeta();
}

std::vector<TileVersion> TileCache::KnownInDisc(const Eigen::Vector2d& c, double rad) const {
  std::lock_guard<std::mutex> lock(mu_);
  const double s = tile_size_m_;
  std::vector<TileVersion> out;
  for (const auto& [k, t] : tiles_) {
    const double dx = std::max({k.first * s - c.x(), 0.0, c.x() - (k.first + 1) * s});
    const double dy = std::max({k.second * s - c.y(), 0.0, c.y() - (k.second + 1) * s});
    if (dx * dx + dy * dy <= rad * rad) out.push_back({k.first, k.second, t.version});
  }
  return out;
}

absl::Status TileCache::Put(int32_t ix, int32_t iy, int64_t version, const std::string& codec) {
  const TileKey key{site_, level_, ix, iy};
  double size;
  {
    std::lock_guard<std::mutex> lock(mu_);
    size = tile_size_m_;
  }
  auto tile = DecodeServed(codec, key, size, version);
  if (!tile.ok()) return tile.status();
  if (!dir_.empty()) {
    std::string bytes(kMagic, 4);
    bytes.append(reinterpret_cast<const char*>(&version), 8);
    bytes += codec;
    absl::Status st = WriteFileAtomic(TilePath(ix, iy), bytes, fsync_);
    if (!st.ok()) return st;
  }
  std::lock_guard<std::mutex> lock(mu_);
  tiles_[{ix, iy}] = std::move(*tile);
  return absl::OkStatus();
}

absl::Status TileCache::Drop(int32_t ix, int32_t iy) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!tiles_.erase({ix, iy})) return absl::OkStatus();
  }
  return dir_.empty() ? absl::OkStatus() : RemoveFileDurable(TilePath(ix, iy), fsync_);
}

MapView TileCache::Query(const Eigen::Vector2d& c, double r) const {
  std::lock_guard<std::mutex> lock(mu_);
  const double s = tile_size_m_;
  std::vector<const Tile*> tiles;
  const int32_t ix0 = static_cast<int32_t>(std::floor((c.x() - r) / s));
  const int32_t ix1 = static_cast<int32_t>(std::floor((c.x() + r) / s));
  const int32_t iy0 = static_cast<int32_t>(std::floor((c.y() - r) / s));
  const int32_t iy1 = static_cast<int32_t>(std::floor((c.y() + r) / s));
  for (auto it = tiles_.lower_bound({ix0, iy0}); it != tiles_.end() && it->first.first <= ix1; ++it) {
    if (it->first.second < iy0 || it->first.second > iy1) continue;
    tiles.push_back(&it->second);
  }
  return MapViewFromTiles(tiles);
}

size_t TileCache::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return tiles_.size();
}

int64_t TileCache::version_of(int32_t ix, int32_t iy) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = tiles_.find({ix, iy});
  return it == tiles_.end() ? -1 : it->second.version;
}

}  // namespace lessmap::net
