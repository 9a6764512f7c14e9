// The tile store seam (DESIGN.md sections 13 and 18): everything the server persists — sites,
// versions, current tiles, tile history, uploads and tokens — behind one interface, so a
// second backend (PostgreSQL behind stateless replicas) can replace SQLite without touching
// the merge logic. Tile contents are tile-codec bytes (common/map/tile_codec.h).
//
// Thread safety: implementations are safe to call from any thread.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/map/map_line.h"

namespace lessmap::server {

struct SiteInfo {
  std::string site;
  double tile_size_m = kDefaultTileSizeM;
  int64_t version = 0;        // latest committed site version (0 = empty site)
  uint64_t next_line_id = 1;  // line ids are never reused
};

// One tile row. `codec` holds every line (tentative included); `served` only the published
// lines, which GetTiles serves. `served_version` is the version that last changed `served`.
struct StoredTile {
  TileKey key;
  int64_t version = 0;
  int64_t served_version = 0;
  int32_t line_count = 0;
  int32_t served_count = 0;
  std::string codec;
  std::string served;
};

struct VersionRecord {
  int64_t version = 0;
  int64_t time_unix_ns = 0;
  std::string kind;  // "upload", "rollback"
  std::string upload_id;
  std::string vehicle_id;
  std::string summary;  // JSON
  int32_t tiles_changed = 0;
};

struct UploadRecord {
  std::string upload_id;
  std::string vehicle_id;
  std::string site;
  int64_t version = 0;
  int64_t time_unix_ns = 0;
  std::string summary;   // JSON
  std::string response;  // serialized reply, returned again for a repeated upload_id
};

// One atomic change of a site: a new version with its tiles (and, for uploads, the upload
// record). Commit fails with ABORTED when the site's version is no longer `base_version`.
struct CommitRequest {
  std::string site;
  int64_t base_version = 0;  // the site version the change was computed from
  VersionRecord version;     // version.version must be base_version + 1
  std::vector<StoredTile> tiles;
  uint64_t next_line_id = 1;
  std::optional<UploadRecord> upload;
};

struct TokenRecord {
  std::string token_id;  // public handle: first 16 hex digits of the hash
  std::string hash;      // SHA-256 hex of the token
  std::string role;      // "operator" or "vehicle"
  std::string vehicle_id;
  int64_t created_unix_ns = 0;
  bool revoked = false;
};

class TileStore {
 public:
  virtual ~TileStore() = default;

  virtual absl::Status CreateSite(const std::string& site, double tile_size_m) = 0;
  // NOT_FOUND for an unknown site.
  virtual absl::StatusOr<SiteInfo> GetSite(const std::string& site) = 0;
  virtual absl::StatusOr<std::vector<SiteInfo>> ListSites() = 0;

  // Current tiles of `site` (all levels); empty tiles included.
  virtual absl::StatusOr<std::vector<StoredTile>> CurrentTiles(const std::string& site) = 0;
  // Current tile or nullopt.
  virtual absl::StatusOr<std::optional<StoredTile>> CurrentTile(const TileKey& key) = 0;
  // The tile as it was at `version` (its latest history row <= version), or nullopt.
  // Only `key`, `version`, `line_count` and `codec` are filled.
  virtual absl::StatusOr<std::optional<StoredTile>> TileAt(const TileKey& key,
                                                           int64_t version) = 0;
  // Every tile of the site as of `version`.
  virtual absl::StatusOr<std::vector<StoredTile>> TilesAt(const std::string& site,
                                                          int64_t version) = 0;

  virtual absl::Status Commit(const CommitRequest& request) = 0;

  virtual absl::StatusOr<std::optional<UploadRecord>> FindUpload(const std::string& upload_id) = 0;
  virtual absl::StatusOr<int64_t> CountUploads(const std::string& site) = 0;
  // Newest first; limit 0 = all.
  virtual absl::StatusOr<std::vector<VersionRecord>> ListVersions(const std::string& site,
                                                                  int limit) = 0;

  virtual absl::Status AddToken(const TokenRecord& token) = 0;
  virtual absl::StatusOr<std::optional<TokenRecord>> FindTokenByHash(const std::string& hash) = 0;
  virtual absl::Status RevokeToken(const std::string& token_id) = 0;  // NOT_FOUND if unknown
  virtual absl::StatusOr<std::vector<TokenRecord>> ListTokens() = 0;
};

struct SqliteOptions {
  // "full" survives power loss; "normal" (WAL) survives process crashes only.
  std::string synchronous = "full";
  int busy_timeout_ms = 5000;
};

// Opens (creating or migrating) the SQLite store at `path`.
absl::StatusOr<std::unique_ptr<TileStore>> OpenSqliteTileStore(const std::string& path,
                                                               const SqliteOptions& options = {});

}  // namespace lessmap::server
