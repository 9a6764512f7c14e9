// The map server's core behind the gRPC handlers (DESIGN.md section 13): one object owning
// the store, the merge engine, the served-tile cache, the authenticator and the merge
// worker. Handlers call it with already-parsed messages; it never touches gRPC types, so
// it is testable without a network.
//
// Threads: GetTiles and the admin reads run on the caller's (gRPC) thread against the
// cache and store. Uploads and rollbacks are queued to ONE worker thread, which merges and
// commits them in arrival order (determinism) and then calls the completion callback.
// All methods are thread safe.
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <shared_mutex>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "lessmap/v1/admin_service.pb.h"
#include "lessmap/v1/map_service.pb.h"
#include "server/config.h"
#include "server/merge/merge_engine.h"
#include "server/service/auth.h"
#include "server/store/tile_store.h"

namespace lessmap::server {

// Token-bucket rate limit per token id.
class RateLimiter {
 public:
  RateLimiter(double rps, double burst) : rps_(rps), burst_(burst > 0 ? burst : 2 * rps) {}
  bool Allow(const std::string& key);

 private:
  struct Bucket {
    double tokens;
    std::chrono::steady_clock::time_point last;
  };
  double rps_, burst_;
  std::mutex mu_;
  std::map<std::string, Bucket> buckets_;
};

class MapCore {
 public:
  using UploadDone = std::function<void(absl::Status, const v1::UploadKeyframesResponse&)>;
  using RollbackDone = std::function<void(absl::Status, const v1::RollbackResponse&)>;

  MapCore(std::unique_ptr<TileStore> store, ServerConfig config);
  ~MapCore();

  // Creates the configured sites and starts the worker.
  absl::Status Start();
  // Finishes queued work, then stops the worker. Idempotent.
  void Stop();

  const ServerConfig& config() const { return config_; }
  TileStore* store() { return store_.get(); }

  // Authentication and authorization of one call. `admin` = AdminService method.
  absl::StatusOr<Principal> Authorize(const std::string& authorization, bool admin);

  absl::Status GetTiles(const v1::GetTilesRequest& request, v1::GetTilesResponse* response);
  // Validates synchronously (errors returned, nothing queued); on OK `done` runs later on
  // the worker thread once the upload is committed (or failed).
  absl::Status EnqueueUpload(const Principal& who, const v1::UploadKeyframesRequest& request,
                             UploadDone done);

  absl::Status CreateSite(const v1::CreateSiteRequest& request);
  absl::Status ListVersions(const v1::ListVersionsRequest& request,
                            v1::ListVersionsResponse* response);
  absl::Status GetTile(const v1::GetTileRequest& request, v1::GetTileResponse* response);
  absl::Status Diff(const v1::DiffRequest& request, v1::DiffResponse* response);
  absl::Status EnqueueRollback(const v1::RollbackRequest& request, RollbackDone done);
  absl::Status GetStats(const v1::GetStatsRequest& request, v1::GetStatsResponse* response);
  absl::Status ExportGeoJson(const v1::ExportGeoJsonRequest& request,
                             v1::ExportGeoJsonResponse* response);
  absl::Status CreateToken(const v1::CreateTokenRequest& request,
                           v1::CreateTokenResponse* response);
  absl::Status RevokeToken(const v1::RevokeTokenRequest& request);
  absl::Status ListTokens(v1::ListTokensResponse* response);

 private:
  struct CachedTile {
    int64_t served_version = 0;
    int32_t served_count = 0;
    std::string served;  // codec bytes of the published lines
  };
  struct SiteCache {
    double tile_size_m = kDefaultTileSizeM;
    int64_t version = 0;
    std::map<std::tuple<int32_t, int32_t, int32_t>, CachedTile> tiles;  // (level, ix, iy)
  };

  void WorkerLoop();
  void Enqueue(std::function<void()> job);
  absl::StatusOr<v1::UploadKeyframesResponse> RunUpload(const Principal& who,
                                                        const v1::UploadKeyframesRequest& r);
  absl::StatusOr<v1::RollbackResponse> RunRollback(const v1::RollbackRequest& r);
  // Turns full tiles into store rows (served bytes, served_version) against the current rows.
  absl::StatusOr<std::vector<StoredTile>> ToStoredTiles(const std::map<TileKey, Tile>& tiles,
                                                        int64_t version);
  absl::Status LoadSiteCache(const std::string& site);
  void UpdateCache(const std::string& site, int64_t version, const std::vector<StoredTile>& rows);
  absl::StatusOr<std::map<uint64_t, std::pair<TileKey, MapLine>>> LinesAt(const std::string& site,
                                                                          int64_t version);

  std::unique_ptr<TileStore> store_;
  ServerConfig config_;
  MergeEngine engine_;
  Authenticator auth_;
  RateLimiter limiter_;

  std::shared_mutex cache_mu_;
  std::map<std::string, SiteCache> cache_;

  std::mutex queue_mu_;
  std::condition_variable queue_cv_;
  std::deque<std::function<void()>> queue_;
  bool stopping_ = false;
  std::thread worker_;
};

}  // namespace lessmap::server
