#include "server/service/map_core.h"

#include <chrono>
#include <cmath>
#include <set>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/io/geojson.h"
#include "common/map/map_file.h"
#include "common/map/tile_codec.h"
#include "common/util/status_macros.h"
#include "server/service/convert.h"

namespace lessmap::server {
namespace {

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// The merge reads current tiles straight from the store.
class StoreTileSource : public TileSource {
 public:
  explicit StoreTileSource(TileStore* store) : store_(store) {}
  absl::StatusOr<std::optional<Tile>> LoadTile(const TileKey& key) override {
    ASSIGN_OR_RETURN(std::optional<StoredTile> row, store_->CurrentTile(key));
    if (!row) return std::optional<Tile>();
    ASSIGN_OR_RETURN(Tile t, DecodeTile(row->codec));
    return std::optional<Tile>(std::move(t));
  }

 private:
  TileStore* store_;
};

Tile EmptyTile(const TileKey& key, double size_m, int64_t version) {
  Tile t;
  t.key = key;
  t.size_m = size_m;
  t.version = version;
  return t;
}

bool SameLine(const MapLine& a, const MapLine& b) {
  return a.p0 == b.p0 && a.p1 == b.p1 && a.label == b.label && a.log_odds == b.log_odds &&
         a.observations == b.observations && a.tentative == b.tentative &&
         a.normal.dot(b.normal) > 0;
}

}  // namespace

bool RateLimiter::Allow(const std::string& key) {
  if (rps_ <= 0.0) return true;
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> lock(mu_);
  auto [it, inserted] = buckets_.try_emplace(key, Bucket{burst_, now});
  Bucket& b = it->second;
  b.tokens = std::min(burst_, b.tokens + rps_ * std::chrono::duration<double>(now - b.last).count());
  b.last = now;
  if (b.tokens < 1.0) return false;
  b.tokens -= 1.0;
  return true;
}

MapCore::MapCore(std::unique_ptr<TileStore> store, ServerConfig config)
    : store_(std::move(store)),
      config_(std::move(config)),
      engine_(config_.merge),
      auth_(store_.get()),
      limiter_(config_.limits.rate_limit_rps, config_.limits.rate_limit_burst) {}

MapCore::~MapCore() { Stop(); }

absl::Status MapCore::Start() {
  for (const SiteConfig& s : config_.sites) {
    if (store_->GetSite(s.name).ok()) continue;
    RETURN_IF_ERROR(store_->CreateSite(s.name, s.tile_size_m));
  }
  ASSIGN_OR_RETURN(std::vector<SiteInfo> sites, store_->ListSites());
  for (const SiteInfo& s : sites) RETURN_IF_ERROR(LoadSiteCache(s.site));
  worker_ = std::thread([this] { WorkerLoop(); });
  return absl::OkStatus();
}

void MapCore::Stop() {
  {
    std::lock_guard<std::mutex> lock(queue_mu_);
    if (stopping_ && !worker_.joinable()) return;
    stopping_ = true;
  }
  queue_cv_.notify_all();
  if (worker_.joinable()) worker_.join();
}

void MapCore::WorkerLoop() {
  while (true) {
    std::function<void()> job;
    {
      std::unique_lock<std::mutex> lock(queue_mu_);
      queue_cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping and drained
      job = std::move(queue_.front());
      queue_.pop_front();
    }
    job();
  }
}

void MapCore::Enqueue(std::function<void()> job) {
  {
    std::lock_guard<std::mutex> lock(queue_mu_);
    queue_.push_back(std::move(job));
  }
  queue_cv_.notify_one();
}

absl::StatusOr<Principal> MapCore::Authorize(const std::string& authorization, bool admin) {
  ASSIGN_OR_RETURN(Principal who, auth_.Authenticate(authorization));
  if (admin && !who.is_operator()) {
    return absl::PermissionDeniedError("admin calls need an operator token");
  }
  if (!limiter_.Allow(who.token_id)) {
    return absl::ResourceExhaustedError(
        absl::StrCat("rate limit of ", config_.limits.rate_limit_rps, " requests/s exceeded"));
  }
  return who;
}

absl::Status MapCore::LoadSiteCache(const std::string& site) {
  ASSIGN_OR_RETURN(SiteInfo info, store_->GetSite(site));
  ASSIGN_OR_RETURN(std::vector<StoredTile> rows, store_->CurrentTiles(site));
  SiteCache c;
  c.tile_size_m = info.tile_size_m;
  c.version = info.version;
  for (StoredTile& r : rows) {
    c.tiles[{r.key.level, r.key.ix, r.key.iy}] = {r.served_version, r.served_count,
                                                  std::move(r.served)};
  }
  std::unique_lock<std::shared_mutex> lock(cache_mu_);
  cache_[site] = std::move(c);
  return absl::OkStatus();
}

void MapCore::UpdateCache(const std::string& site, int64_t version,
                          const std::vector<StoredTile>& rows) {
  std::unique_lock<std::shared_mutex> lock(cache_mu_);
  SiteCache& c = cache_[site];
  c.version = version;
  for (const StoredTile& r : rows) {
    c.tiles[{r.key.level, r.key.ix, r.key.iy}] = {r.served_version, r.served_count, r.served};
  }
}

absl::Status MapCore::GetTiles(const v1::GetTilesRequest& r, v1::GetTilesResponse* out) {
  const ServerLimits& lim = config_.limits;
  RETURN_IF_ERROR(ValidateName(r.site(), "site", lim));
  for (double v : {r.center_x(), r.center_y()}) {
    if (!std::isfinite(v) || std::abs(v) > lim.max_coordinate_m) {
      return absl::InvalidArgumentError(absl::StrCat("center (", r.center_x(), ", ", r.center_y(),
                                                     ") is not finite or out of bounds"));
    }
  }
  if (!std::isfinite(r.radius_m()) || r.radius_m() <= 0.0 || r.radius_m() > lim.max_radius_m) {
    return absl::InvalidArgumentError(
        absl::StrCat("radius_m must be in (0, ", lim.max_radius_m, "], got ", r.radius_m()));
  }
  if (r.known_size() > lim.max_known_tiles) {
    return absl::ResourceExhaustedError(
        absl::StrCat("known: ", r.known_size(), " tiles > limit ", lim.max_known_tiles));
  }
  bool have = false;
  {
    std::shared_lock<std::shared_mutex> lock(cache_mu_);
    have = cache_.count(r.site()) > 0;
  }
  if (!have) {  // created by another process since start?
    absl::Status st = LoadSiteCache(r.site());
    if (absl::IsNotFound(st)) return absl::NotFoundError(absl::StrCat("site '", r.site(), "' not found"));
    RETURN_IF_ERROR(st);
  }
  std::map<std::tuple<int32_t, int32_t, int32_t>, int64_t> known;
  for (const v1::KnownTile& k : r.known()) {
    if (k.key().site() != r.site() || k.key().level() != r.level()) {
      TileKeyToProto(TileKeyFromProto(k.key()), out->add_drop());
      continue;
    }
    known[{k.key().level(), k.key().ix(), k.key().iy()}] = k.version();
  }
  std::shared_lock<std::shared_mutex> lock(cache_mu_);
  const SiteCache& c = cache_.at(r.site());
  const double s = c.tile_size_m, cx = r.center_x(), cy = r.center_y(), rad = r.radius_m();
  const int32_t ix0 = static_cast<int32_t>(std::floor((cx - rad) / s));
  const int32_t ix1 = static_cast<int32_t>(std::floor((cx + rad) / s));
  const int32_t iy0 = static_cast<int32_t>(std::floor((cy - rad) / s));
  const int32_t iy1 = static_cast<int32_t>(std::floor((cy + rad) / s));
  std::set<std::tuple<int32_t, int32_t, int32_t>> in_range;
  for (int32_t ix = ix0; ix <= ix1; ++ix) {
    for (int32_t iy = iy0; iy <= iy1; ++iy) {
      // The tile intersects the disc?
      const double dx = std::max({ix * s - cx, 0.0, cx - (ix + 1) * s});
      const double dy = std::max({iy * s - cy, 0.0, cy - (iy + 1) * s});
      if (dx * dx + dy * dy > rad * rad) continue;
      auto it = c.tiles.find({r.level(), ix, iy});
      if (it == c.tiles.end() || it->second.served_count == 0) continue;
      in_range.insert(it->first);
      auto k = known.find(it->first);
      if (k != known.end() && k->second == it->second.served_version) continue;
      v1::Tile* t = out->add_tiles();
      TileKeyToProto({r.site(), r.level(), ix, iy}, t->mutable_key());
      t->set_version(it->second.served_version);
      t->set_codec(it->second.served);
    }
  }
  for (const auto& [k, v] : known) {
    if (!in_range.count(k)) {
      TileKeyToProto({r.site(), std::get<0>(k), std::get<1>(k), std::get<2>(k)}, out->add_drop());
    }
  }
  out->set_site_version(c.version);
  out->set_tile_size_m(s);
  return absl::OkStatus();
}

absl::Status MapCore::EnqueueUpload(const Principal& who, const v1::UploadKeyframesRequest& r,
                                    UploadDone done) {
  if (!who.is_operator() && who.vehicle_id != r.vehicle_id()) {
    return absl::PermissionDeniedError(absl::StrCat("token of vehicle '", who.vehicle_id,
                                                    "' cannot upload as vehicle_id '",
                                                    r.vehicle_id(), "'"));
  }
  ASSIGN_OR_RETURN(std::vector<MapKeyframe> keyframes, KeyframesFromProto(r, config_.limits));
  (void)keyframes;  // validated here on the caller's thread; converted again by the worker
  {
    std::shared_lock<std::shared_mutex> lock(cache_mu_);
    if (!cache_.count(r.site()) && !store_->GetSite(r.site()).ok()) {
      return absl::NotFoundError(absl::StrCat("site '", r.site(), "' not found"));
    }
  }
  {
    std::lock_guard<std::mutex> lock(queue_mu_);
    if (stopping_) return absl::UnavailableError("server is shutting down");
    if (static_cast<int>(queue_.size()) >= config_.limits.max_upload_queue) {
      return absl::ResourceExhaustedError(absl::StrCat(
          "upload queue full (", config_.limits.max_upload_queue, "); retry with backoff"));
    }
  }
  Enqueue([this, who, &r, done = std::move(done)] {
    auto result = RunUpload(who, r);
    if (result.ok()) {
      done(absl::OkStatus(), *result);
    } else {
      done(result.status(), v1::UploadKeyframesResponse());
    }
  });
  return absl::OkStatus();
}

absl::StatusOr<std::vector<StoredTile>> MapCore::ToStoredTiles(
    const std::map<TileKey, Tile>& tiles, int64_t version) {
  std::vector<StoredTile> rows;
  for (const auto& [key, tile] : tiles) {
    ASSIGN_OR_RETURN(std::optional<StoredTile> prev, store_->CurrentTile(key));
    StoredTile row;
    row.key = key;
    row.version = version;
    Tile full = tile;
    full.version = version;
    row.codec = EncodeTile(full);
    row.line_count = static_cast<int32_t>(full.lines.size());
    Tile served = EmptyTile(key, tile.size_m, prev ? prev->served_version : 0);
    for (const MapLine& l : full.lines) {
      if (!l.tentative) served.lines.push_back(l);
    }
    row.served_count = static_cast<int32_t>(served.lines.size());
    std::string bytes = EncodeTile(served);
    const std::string prev_bytes =
        prev ? prev->served : EncodeTile(EmptyTile(key, tile.size_m, 0));
    if (bytes == prev_bytes) {
      row.served_version = served.version;
    } else {
      served.version = version;
      bytes = EncodeTile(served);
      row.served_version = version;
    }
    row.served = std::move(bytes);
    rows.push_back(std::move(row));
  }
  return rows;
}

absl::StatusOr<v1::UploadKeyframesResponse> MapCore::RunUpload(
    const Principal& who, const v1::UploadKeyframesRequest& r) {
  ASSIGN_OR_RETURN(std::optional<UploadRecord> seen, store_->FindUpload(r.upload_id()));
  if (seen) {
    if (seen->vehicle_id != r.vehicle_id() || seen->site != r.site()) {
      return absl::AlreadyExistsError(absl::StrCat(
          "upload_id '", r.upload_id(), "' was used by another vehicle or site"));
    }
    v1::UploadKeyframesResponse resp;
    if (!resp.ParseFromString(seen->response)) return absl::DataLossError("stored upload reply");
    resp.set_duplicate(true);
    return resp;
  }
  (void)who;
  ASSIGN_OR_RETURN(SiteInfo site, store_->GetSite(r.site()));
  MergeRequest req;
  req.site = r.site();
  req.level = r.level();
  req.tile_size_m = site.tile_size_m;
  req.new_version = site.version + 1;
  req.next_line_id = site.next_line_id;
  ASSIGN_OR_RETURN(req.keyframes, KeyframesFromProto(r, config_.limits));
  StoreTileSource source(store_.get());
  ASSIGN_OR_RETURN(MergeResult merged, engine_.Merge(req, source));
  ASSIGN_OR_RETURN(std::vector<StoredTile> rows, ToStoredTiles(merged.changed_tiles, req.new_version));

  v1::UploadKeyframesResponse resp;
  resp.set_version(req.new_version);
  for (const StoredTile& row : rows) {
    if (row.served_version != req.new_version) continue;
    v1::KnownTile* k = resp.add_changed();
    TileKeyToProto(row.key, k->mutable_key());
    k->set_version(row.served_version);
  }
  resp.set_lines_matched(merged.stats.matched);
  resp.set_lines_added(merged.stats.added);
  resp.set_lines_removed(merged.stats.removed);
  const nlohmann::json summary = {{"keyframes", merged.stats.keyframes},
                                  {"registered", merged.stats.keyframes_registered},
                                  {"lines_in", merged.stats.lines_in},
                                  {"matched", merged.stats.matched},
                                  {"added", merged.stats.added},
                                  {"removed", merged.stats.removed},
                                  {"penalized", merged.stats.penalized},
                                  {"published", merged.stats.published}};
  CommitRequest commit;
  commit.site = r.site();
  commit.base_version = site.version;
  commit.version = {req.new_version, NowNs(), "upload", r.upload_id(), r.vehicle_id(),
                    summary.dump(), static_cast<int32_t>(rows.size())};
  commit.tiles = rows;
  commit.next_line_id = merged.next_line_id;
  commit.upload = UploadRecord{r.upload_id(), r.vehicle_id(), r.site(), req.new_version,
                               commit.version.time_unix_ns, summary.dump(),
                               resp.SerializeAsString()};
  RETURN_IF_ERROR(store_->Commit(commit));
  UpdateCache(r.site(), req.new_version, rows);
  return resp;
}

absl::Status MapCore::CreateSite(const v1::CreateSiteRequest& r) {
  RETURN_IF_ERROR(ValidateName(r.site(), "site", config_.limits));
  const double size = r.tile_size_m() == 0.0 ? config_.tile_size_m : r.tile_size_m();
  if (!std::isfinite(size) || size < 1.0 || size > 1024.0) {
    return absl::InvalidArgumentError("tile_size_m must be in [1, 1024]");
  }
  RETURN_IF_ERROR(store_->CreateSite(r.site(), size));
  return LoadSiteCache(r.site());
}

absl::Status MapCore::ListVersions(const v1::ListVersionsRequest& r, v1::ListVersionsResponse* out) {
  ASSIGN_OR_RETURN(SiteInfo site, store_->GetSite(r.site()));
  (void)site;
  ASSIGN_OR_RETURN(std::vector<VersionRecord> versions, store_->ListVersions(r.site(), r.limit()));
  for (const VersionRecord& v : versions) {
    v1::VersionInfo* p = out->add_versions();
    p->set_version(v.version);
    p->set_time_unix_ns(v.time_unix_ns);
    p->set_kind(v.kind);
    p->set_upload_id(v.upload_id);
    p->set_vehicle_id(v.vehicle_id);
    p->set_summary(v.summary);
    p->set_tiles_changed(v.tiles_changed);
  }
  return absl::OkStatus();
}

absl::Status MapCore::GetTile(const v1::GetTileRequest& r, v1::GetTileResponse* out) {
  const TileKey key = TileKeyFromProto(r.key());
  ASSIGN_OR_RETURN(SiteInfo site, store_->GetSite(key.site));
  if (r.version() < 0 || r.version() > site.version) {
    return absl::InvalidArgumentError(
        absl::StrCat("version must be in [0, ", site.version, "], got ", r.version()));
  }
  std::optional<StoredTile> row;
  if (r.version() == 0) {
    ASSIGN_OR_RETURN(row, store_->CurrentTile(key));
  } else {
    ASSIGN_OR_RETURN(row, store_->TileAt(key, r.version()));
  }
  if (!row) return absl::NotFoundError(absl::StrCat("tile ", key.ToString(), " not found"));
  ASSIGN_OR_RETURN(Tile tile, DecodeTile(row->codec));
  TileKeyToProto(key, out->mutable_tile()->mutable_key());
  out->mutable_tile()->set_version(row->version);
  out->mutable_tile()->set_codec(row->codec);
  for (const MapLine& l : tile.lines) LineToProto(l, out->add_lines());
  return absl::OkStatus();
}

absl::StatusOr<std::map<uint64_t, std::pair<TileKey, MapLine>>> MapCore::LinesAt(
    const std::string& site, int64_t version) {
  ASSIGN_OR_RETURN(std::vector<StoredTile> rows, store_->TilesAt(site, version));
  std::map<uint64_t, std::pair<TileKey, MapLine>> out;
  for (const StoredTile& row : rows) {
    ASSIGN_OR_RETURN(Tile t, DecodeTile(row.codec));
    for (const MapLine& l : t.lines) out[l.id] = {row.key, l};
  }
  return out;
}

absl::Status MapCore::Diff(const v1::DiffRequest& r, v1::DiffResponse* out) {
  ASSIGN_OR_RETURN(SiteInfo site, store_->GetSite(r.site()));
  for (int64_t v : {r.from_version(), r.to_version()}) {
    if (v < 0 || v > site.version) {
      return absl::InvalidArgumentError(
          absl::StrCat("versions must be in [0, ", site.version, "], got ", v));
    }
  }
  ASSIGN_OR_RETURN(auto a, LinesAt(r.site(), r.from_version()));
  ASSIGN_OR_RETURN(auto b, LinesAt(r.site(), r.to_version()));
  std::set<TileKey> tiles;
  for (const auto& [id, kl] : b) {
    auto it = a.find(id);
    if (it == a.end()) {
      LineToProto(kl.second, out->add_added());
      tiles.insert(kl.first);
    } else if (!SameLine(it->second.second, kl.second)) {
      LineToProto(kl.second, out->add_changed());
      tiles.insert(kl.first);
    }
  }
  for (const auto& [id, kl] : a) {
    if (!b.count(id)) {
      LineToProto(kl.second, out->add_removed());
      tiles.insert(kl.first);
    }
  }
  for (const TileKey& k : tiles) TileKeyToProto(k, out->add_tiles());
  return absl::OkStatus();
}

absl::Status MapCore::EnqueueRollback(const v1::RollbackRequest& r, RollbackDone done) {
  ASSIGN_OR_RETURN(SiteInfo site, store_->GetSite(r.site()));
  if (r.to_version() < 0 || r.to_version() > site.version) {
    return absl::InvalidArgumentError(
        absl::StrCat("to_version must be in [0, ", site.version, "], got ", r.to_version()));
  }
  Enqueue([this, &r, done = std::move(done)] {
    auto result = RunRollback(r);
    if (result.ok()) {
      done(absl::OkStatus(), *result);
    } else {
      done(result.status(), v1::RollbackResponse());
    }
  });
  return absl::OkStatus();
}

absl::StatusOr<v1::RollbackResponse> MapCore::RunRollback(const v1::RollbackRequest& r) {
  ASSIGN_OR_RETURN(SiteInfo site, store_->GetSite(r.site()));
  if (r.to_version() > site.version) return absl::InvalidArgumentError("to_version is in the future");
  ASSIGN_OR_RETURN(std::vector<StoredTile> then, store_->TilesAt(r.site(), r.to_version()));
  ASSIGN_OR_RETURN(std::vector<StoredTile> now, store_->CurrentTiles(r.site()));
  std::map<TileKey, Tile> target;
  for (const StoredTile& row : now) target[row.key] = EmptyTile(row.key, site.tile_size_m, 0);
  for (const StoredTile& row : then) {
    ASSIGN_OR_RETURN(Tile t, DecodeTile(row.codec));
    target[row.key] = std::move(t);
  }
  std::map<TileKey, StoredTile> current;
  for (StoredTile& row : now) current[row.key] = std::move(row);
  const int64_t v = site.version + 1;
  std::map<TileKey, Tile> changed;
  for (auto& [key, tile] : target) {
    auto it = current.find(key);
    tile.size_m = site.tile_size_m;
    if (it != current.end()) {
      Tile probe = tile;
      probe.version = it->second.version;
      if (EncodeTile(probe) == it->second.codec) continue;  // same content
    } else if (tile.lines.empty()) {
      continue;
    }
    tile.version = v;
    changed[key] = tile;
  }
  ASSIGN_OR_RETURN(std::vector<StoredTile> rows, ToStoredTiles(changed, v));
  CommitRequest commit;
  commit.site = r.site();
  commit.base_version = site.version;
  commit.version = {v, NowNs(), "rollback", "", "",
                    nlohmann::json({{"to_version", r.to_version()}}).dump(),
                    static_cast<int32_t>(rows.size())};
  commit.tiles = rows;
  commit.next_line_id = site.next_line_id;  // ids are never reused
  RETURN_IF_ERROR(store_->Commit(commit));
  UpdateCache(r.site(), v, rows);
  v1::RollbackResponse resp;
  resp.set_version(v);
  resp.set_tiles_changed(static_cast<int32_t>(rows.size()));
  return resp;
}

absl::Status MapCore::GetStats(const v1::GetStatsRequest& r, v1::GetStatsResponse* out) {
  std::vector<SiteInfo> sites;
  if (r.site().empty()) {
    ASSIGN_OR_RETURN(sites, store_->ListSites());
  } else {
    ASSIGN_OR_RETURN(SiteInfo s, store_->GetSite(r.site()));
    sites.push_back(s);
  }
  for (const SiteInfo& s : sites) {
    auto* p = out->add_sites();
    p->set_site(s.site);
    p->set_version(s.version);
    p->set_tile_size_m(s.tile_size_m);
    ASSIGN_OR_RETURN(std::vector<StoredTile> rows, store_->CurrentTiles(s.site));
    int32_t tiles = 0;
    int64_t lines = 0, published = 0, bytes = 0;
    double length = 0.0;
    for (const StoredTile& row : rows) {
      if (row.line_count == 0) continue;
      ++tiles;
      lines += row.line_count;
      published += row.served_count;
      if (row.served_count > 0) bytes += static_cast<int64_t>(row.served.size());
      ASSIGN_OR_RETURN(Tile t, DecodeTile(row.served));
      for (const MapLine& l : t.lines) length += l.Length();
    }
    p->set_tiles(tiles);
    p->set_lines(lines);
    p->set_published_lines(published);
    p->set_tile_bytes(bytes);
    p->set_published_length_m(length);
    ASSIGN_OR_RETURN(int64_t uploads, store_->CountUploads(s.site));
    p->set_uploads(uploads);
  }
  return absl::OkStatus();
}

absl::Status MapCore::ExportGeoJson(const v1::ExportGeoJsonRequest& r,
                                    v1::ExportGeoJsonResponse* out) {
  ASSIGN_OR_RETURN(SiteInfo site, store_->GetSite(r.site()));
  if (r.version() < 0 || r.version() > site.version) {
    return absl::InvalidArgumentError(
        absl::StrCat("version must be in [0, ", site.version, "], got ", r.version()));
  }
  ASSIGN_OR_RETURN(std::vector<StoredTile> rows,
                   store_->TilesAt(r.site(), r.version() == 0 ? site.version : r.version()));
  std::vector<Tile> tiles;
  for (const StoredTile& row : rows) {
    ASSIGN_OR_RETURN(Tile t, DecodeTile(row.codec));
    tiles.push_back(std::move(t));
  }
  out->set_geojson(SerializeGeoJson(MapLinesToGeoFeatures(tiles, r.include_tentative())));
  return absl::OkStatus();
}

absl::Status MapCore::CreateToken(const v1::CreateTokenRequest& r, v1::CreateTokenResponse* out) {
  if (r.role() == "vehicle") RETURN_IF_ERROR(ValidateName(r.vehicle_id(), "vehicle_id", config_.limits));
  ASSIGN_OR_RETURN(NewToken t, server::CreateToken(store_.get(), r.role(), r.vehicle_id()));
  out->set_token(t.token);
  auto* info = out->mutable_info();
  info->set_token_id(t.record.token_id);
  info->set_role(t.record.role);
  info->set_vehicle_id(t.record.vehicle_id);
  info->set_created_unix_ns(t.record.created_unix_ns);
  return absl::OkStatus();
}

absl::Status MapCore::RevokeToken(const v1::RevokeTokenRequest& r) {
  RETURN_IF_ERROR(ValidateName(r.token_id(), "token_id", config_.limits));
  return auth_.Revoke(r.token_id());
}

absl::Status MapCore::ListTokens(v1::ListTokensResponse* out) {
  ASSIGN_OR_RETURN(std::vector<TokenRecord> tokens, store_->ListTokens());
  for (const TokenRecord& t : tokens) {
    auto* p = out->add_tokens();
    p->set_token_id(t.token_id);
    p->set_role(t.role);
    p->set_vehicle_id(t.vehicle_id);
    p->set_created_unix_ns(t.created_unix_ns);
    p->set_revoked(t.revoked);
  }
  return absl::OkStatus();
}

}  // namespace lessmap::server
