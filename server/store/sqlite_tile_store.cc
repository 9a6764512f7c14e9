// SQLite backend of TileStore: one connection, WAL journal, schema versioned by
// PRAGMA user_version, one transaction per Commit (all or nothing).
#include <chrono>
#include <mutex>

#include <sqlite3.h>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "server/store/tile_store.h"

namespace lessmap::server {
namespace {

constexpr int kSchemaVersion = 1;

constexpr const char* kSchemaV1 = R"sql(
CREATE TABLE IF NOT EXISTS sites (
  site TEXT PRIMARY KEY,
  tile_size_m REAL NOT NULL,
  version INTEGER NOT NULL DEFAULT 0,
  next_line_id INTEGER NOT NULL DEFAULT 1,
  created_ns INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS versions (
  site TEXT NOT NULL REFERENCES sites(site),
  version INTEGER NOT NULL,
  time_ns INTEGER NOT NULL,
  kind TEXT NOT NULL,
  upload_id TEXT NOT NULL DEFAULT '',
  vehicle_id TEXT NOT NULL DEFAULT '',
  summary TEXT NOT NULL DEFAULT '',
  tiles_changed INTEGER NOT NULL DEFAULT 0,
  PRIMARY KEY (site, version));
CREATE TABLE IF NOT EXISTS tiles (
  site TEXT NOT NULL, level INTEGER NOT NULL, ix INTEGER NOT NULL, iy INTEGER NOT NULL,
  version INTEGER NOT NULL, served_version INTEGER NOT NULL,
  line_count INTEGER NOT NULL, served_count INTEGER NOT NULL,
  codec BLOB NOT NULL, served BLOB NOT NULL,
  PRIMARY KEY (site, level, ix, iy));
CREATE TABLE IF NOT EXISTS tile_history (
  site TEXT NOT NULL, level INTEGER NOT NULL, ix INTEGER NOT NULL, iy INTEGER NOT NULL,
  version INTEGER NOT NULL, line_count INTEGER NOT NULL, codec BLOB NOT NULL,
  PRIMARY KEY (site, level, ix, iy, version));
CREATE TABLE IF NOT EXISTS uploads (
  upload_id TEXT PRIMARY KEY,
  vehicle_id TEXT NOT NULL,
  site TEXT NOT NULL,
  version INTEGER NOT NULL,
  time_ns INTEGER NOT NULL,
  summary TEXT NOT NULL,
  response BLOB NOT NULL);
CREATE INDEX IF NOT EXISTS uploads_by_site ON uploads(site, version);
CREATE TABLE IF NOT EXISTS tokens (
  token_id TEXT PRIMARY KEY,
  hash TEXT NOT NULL UNIQUE,
  role TEXT NOT NULL,
  vehicle_id TEXT NOT NULL DEFAULT '',
  created_ns INTEGER NOT NULL,
  revoked INTEGER NOT NULL DEFAULT 0);
)sql";

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// A prepared statement with RAII finalize and small typed helpers.
class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql) : db_(db) {
    rc_ = sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr);
  }
  ~Stmt() { sqlite3_finalize(stmt_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  absl::Status status() const {
    if (rc_ == SQLITE_OK) return absl::OkStatus();
    return absl::InternalError(absl::StrCat("sqlite prepare: ", sqlite3_errmsg(db_)));
  }
  Stmt& Bind(int i, int64_t v) {
    sqlite3_bind_int64(stmt_, i, v);
    return *this;
  }
  Stmt& Bind(int i, double v) {
    sqlite3_bind_double(stmt_, i, v);
    return *this;
  }
  Stmt& Bind(int i, const std::string& v) {
    sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Stmt& BindBlob(int i, const std::string& v) {
    sqlite3_bind_blob(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  // SQLITE_ROW -> true, SQLITE_DONE -> false, else error.
  absl::StatusOr<bool> Step() {
    if (rc_ != SQLITE_OK) return status();
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    if (rc == SQLITE_CONSTRAINT) {
      return absl::AlreadyExistsError(absl::StrCat("sqlite: ", sqlite3_errmsg(db_)));
    }
    return absl::InternalError(absl::StrCat("sqlite step: ", sqlite3_errmsg(db_)));
  }
  absl::Status Run() {
    auto r = Step();
    return r.ok() ? absl::OkStatus() : r.status();
  }
  int64_t Int(int c) { return sqlite3_column_int64(stmt_, c); }
  double Double(int c) { return sqlite3_column_double(stmt_, c); }
  std::string Text(int c) {
    const auto* p = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, c));
    return p ? std::string(p, sqlite3_column_bytes(stmt_, c)) : std::string();
  }
  std::string Blob(int c) {
    const auto* p = static_cast<const char*>(sqlite3_column_blob(stmt_, c));
    return p ? std::string(p, sqlite3_column_bytes(stmt_, c)) : std::string();
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
  int rc_;
};

class SqliteTileStore final : public TileStore {
 public:
  explicit SqliteTileStore(sqlite3* db) : db_(db) {}
  ~SqliteTileStore() override { sqlite3_close(db_); }

  absl::Status Init(const SqliteOptions& options) {
    std::lock_guard<std::mutex> lock(mu_);
    sqlite3_busy_timeout(db_, options.busy_timeout_ms);
    if (options.synchronous != "full" && options.synchronous != "normal") {
      return absl::InvalidArgumentError(
          absl::StrCat("sqlite synchronous must be full or normal, got ", options.synchronous));
    }
    RETURN_IF_ERROR(Exec("PRAGMA journal_mode=WAL;"));
    RETURN_IF_ERROR(Exec(absl::StrCat("PRAGMA synchronous=", options.synchronous, ";")));
    RETURN_IF_ERROR(Exec("PRAGMA foreign_keys=ON;"));
    Stmt uv(db_, "PRAGMA user_version;");
    auto row = uv.Step();
    if (!row.ok()) return row.status();
    const int64_t have = *row ? uv.Int(0) : 0;
    if (have > kSchemaVersion) {
      return absl::FailedPreconditionError(absl::StrCat(
          "database schema version ", have, " is newer than this server (", kSchemaVersion, ")"));
    }
    if (have < 1) {
      RETURN_IF_ERROR(Exec("BEGIN IMMEDIATE;"));
      absl::Status st = Exec(kSchemaV1);
      if (st.ok()) st = Exec("PRAGMA user_version=1;");
      if (!st.ok()) {
        Exec("ROLLBACK;").IgnoreError();
        return st;
      }
      RETURN_IF_ERROR(Exec("COMMIT;"));
    }
    return absl::OkStatus();
  }

  absl::Status CreateSite(const std::string& site, double tile_size_m) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_, "INSERT INTO sites(site, tile_size_m, created_ns) VALUES (?, ?, ?);");
    s.Bind(1, site).Bind(2, tile_size_m).Bind(3, NowNs());
    absl::Status st = s.Run();
    if (absl::IsAlreadyExists(st)) return absl::AlreadyExistsError(absl::StrCat("site '", site, "' exists"));
    return st;
  }

  absl::StatusOr<SiteInfo> GetSite(const std::string& site) override {
    std::lock_guard<std::mutex> lock(mu_);
    return GetSiteLocked(site);
  }

  absl::StatusOr<std::vector<SiteInfo>> ListSites() override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_, "SELECT site, tile_size_m, version, next_line_id FROM sites ORDER BY site;");
    std::vector<SiteInfo> out;
    while (true) {
      auto row = s.Step();
      if (!row.ok()) return row.status();
      if (!*row) break;
      out.push_back({s.Text(0), s.Double(1), s.Int(2), static_cast<uint64_t>(s.Int(3))});
    }
    return out;
  }

  absl::StatusOr<std::vector<StoredTile>> CurrentTiles(const std::string& site) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_,
           "SELECT site, level, ix, iy, version, served_version, line_count, served_count, codec, "
           "served FROM tiles WHERE site = ? ORDER BY level, ix, iy;");
    s.Bind(1, site);
    return ReadTiles(s, /*full=*/true);
  }

  absl::StatusOr<std::optional<StoredTile>> CurrentTile(const TileKey& key) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_,
           "SELECT site, level, ix, iy, version, served_version, line_count, served_count, codec, "
           "served FROM tiles WHERE site = ? AND level = ? AND ix = ? AND iy = ?;");
    s.Bind(1, key.site).Bind(2, int64_t{key.level}).Bind(3, int64_t{key.ix}).Bind(4, int64_t{key.iy});
    auto tiles = ReadTiles(s, true);
    if (!tiles.ok()) return tiles.status();
    if (tiles->empty()) return std::optional<StoredTile>();
    return std::optional<StoredTile>(std::move(tiles->front()));
  }

  absl::StatusOr<std::optional<StoredTile>> TileAt(const TileKey& key, int64_t version) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_,
           "SELECT site, level, ix, iy, version, line_count, codec FROM tile_history "
           "WHERE site = ? AND level = ? AND ix = ? AND iy = ? AND version <= ? "
           "ORDER BY version DESC LIMIT 1;");
    s.Bind(1, key.site).Bind(2, int64_t{key.level}).Bind(3, int64_t{key.ix}).Bind(4, int64_t{key.iy});
    s.Bind(5, version);
    auto tiles = ReadTiles(s, false);
    if (!tiles.ok()) return tiles.status();
    if (tiles->empty()) return std::optional<StoredTile>();
    return std::optional<StoredTile>(std::move(tiles->front()));
  }

  absl::StatusOr<std::vector<StoredTile>> TilesAt(const std::string& site,
                                                  int64_t version) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_,
           "SELECT h.site, h.level, h.ix, h.iy, h.version, h.line_count, h.codec "
           "FROM tile_history h JOIN (SELECT level, ix, iy, MAX(version) AS v FROM tile_history "
           "WHERE site = ?1 AND version <= ?2 GROUP BY level, ix, iy) m "
           "ON h.level = m.level AND h.ix = m.ix AND h.iy = m.iy AND h.version = m.v "
           "WHERE h.site = ?1 ORDER BY h.level, h.ix, h.iy;");
    s.Bind(1, site).Bind(2, version);
    return ReadTiles(s, false);
  }

  absl::Status Commit(const CommitRequest& req) override {
    std::lock_guard<std::mutex> lock(mu_);
    RETURN_IF_ERROR(Exec("BEGIN IMMEDIATE;"));
    absl::Status st = CommitLocked(req);
    if (!st.ok()) {
      Exec("ROLLBACK;").IgnoreError();
      return st;
    }
    st = Exec("COMMIT;");
    if (!st.ok()) Exec("ROLLBACK;").IgnoreError();
    return st;
  }

  absl::StatusOr<std::optional<UploadRecord>> FindUpload(const std::string& upload_id) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_,
           "SELECT upload_id, vehicle_id, site, version, time_ns, summary, response FROM uploads "
           "WHERE upload_id = ?;");
    s.Bind(1, upload_id);
    auto row = s.Step();
    if (!row.ok()) return row.status();
    if (!*row) return std::optional<UploadRecord>();
    return std::optional<UploadRecord>(
        UploadRecord{s.Text(0), s.Text(1), s.Text(2), s.Int(3), s.Int(4), s.Text(5), s.Blob(6)});
  }

  absl::StatusOr<int64_t> CountUploads(const std::string& site) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_, "SELECT COUNT(*) FROM uploads WHERE site = ?;");
    s.Bind(1, site);
    auto row = s.Step();
    if (!row.ok()) return row.status();
    return s.Int(0);
  }

  absl::StatusOr<std::vector<VersionRecord>> ListVersions(const std::string& site,
                                                          int limit) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_,
           "SELECT version, time_ns, kind, upload_id, vehicle_id, summary, tiles_changed "
           "FROM versions WHERE site = ? ORDER BY version DESC LIMIT ?;");
    s.Bind(1, site).Bind(2, int64_t{limit > 0 ? limit : -1});
    std::vector<VersionRecord> out;
    while (true) {
      auto row = s.Step();
      if (!row.ok()) return row.status();
      if (!*row) break;
      out.push_back({s.Int(0), s.Int(1), s.Text(2), s.Text(3), s.Text(4), s.Text(5),
                     static_cast<int32_t>(s.Int(6))});
    }
    return out;
  }

  absl::Status AddToken(const TokenRecord& t) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_,
           "INSERT INTO tokens(token_id, hash, role, vehicle_id, created_ns, revoked) "
           "VALUES (?, ?, ?, ?, ?, ?);");
    s.Bind(1, t.token_id).Bind(2, t.hash).Bind(3, t.role).Bind(4, t.vehicle_id);
    s.Bind(5, t.created_unix_ns).Bind(6, int64_t{t.revoked ? 1 : 0});
    return s.Run();
  }

  absl::StatusOr<std::optional<TokenRecord>> FindTokenByHash(const std::string& hash) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_,
           "SELECT token_id, hash, role, vehicle_id, created_ns, revoked FROM tokens "
           "WHERE hash = ?;");
    s.Bind(1, hash);
    auto row = s.Step();
    if (!row.ok()) return row.status();
    if (!*row) return std::optional<TokenRecord>();
    return std::optional<TokenRecord>(
        TokenRecord{s.Text(0), s.Text(1), s.Text(2), s.Text(3), s.Int(4), s.Int(5) != 0});
  }

  absl::Status RevokeToken(const std::string& token_id) override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_, "UPDATE tokens SET revoked = 1 WHERE token_id = ?;");
    s.Bind(1, token_id);
    RETURN_IF_ERROR(s.Run());
    if (sqlite3_changes(db_) == 0) {
      return absl::NotFoundError(absl::StrCat("token_id '", token_id, "' not found"));
    }
    return absl::OkStatus();
  }

  absl::StatusOr<std::vector<TokenRecord>> ListTokens() override {
    std::lock_guard<std::mutex> lock(mu_);
    Stmt s(db_,
           "SELECT token_id, hash, role, vehicle_id, created_ns, revoked FROM tokens "
           "ORDER BY created_ns, token_id;");
    std::vector<TokenRecord> out;
    while (true) {
      auto row = s.Step();
      if (!row.ok()) return row.status();
      if (!*row) break;
      out.push_back({s.Text(0), s.Text(1), s.Text(2), s.Text(3), s.Int(4), s.Int(5) != 0});
    }
    return out;
  }

 private:
  absl::Status Exec(const std::string& sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
      const std::string msg = err ? err : "unknown";
      sqlite3_free(err);
      return absl::InternalError(absl::StrCat("sqlite: ", msg));
    }
    return absl::OkStatus();
  }

  absl::StatusOr<SiteInfo> GetSiteLocked(const std::string& site) {
    Stmt s(db_, "SELECT site, tile_size_m, version, next_line_id FROM sites WHERE site = ?;");
    s.Bind(1, site);
    auto row = s.Step();
    if (!row.ok()) return row.status();
    if (!*row) return absl::NotFoundError(absl::StrCat("site '", site, "' not found"));
    return SiteInfo{s.Text(0), s.Double(1), s.Int(2), static_cast<uint64_t>(s.Int(3))};
  }

  absl::StatusOr<std::vector<StoredTile>> ReadTiles(Stmt& s, bool full) {
    std::vector<StoredTile> out;
    while (true) {
      auto row = s.Step();
      if (!row.ok()) return row.status();
      if (!*row) break;
      StoredTile t;
      t.key = {s.Text(0), static_cast<int32_t>(s.Int(1)), static_cast<int32_t>(s.Int(2)),
               static_cast<int32_t>(s.Int(3))};
      t.version = s.Int(4);
      if (full) {
        t.served_version = s.Int(5);
        t.line_count = static_cast<int32_t>(s.Int(6));
        t.served_count = static_cast<int32_t>(s.Int(7));
        t.codec = s.Blob(8);
        t.served = s.Blob(9);
      } else {
        t.line_count = static_cast<int32_t>(s.Int(5));
        t.codec = s.Blob(6);
      }
      out.push_back(std::move(t));
    }
    return out;
  }

  absl::Status CommitLocked(const CommitRequest& req) {
    auto site = GetSiteLocked(req.site);
    if (!site.ok()) return site.status();
    if (site->version != req.base_version || req.version.version != req.base_version + 1) {
      return absl::AbortedError(absl::StrCat("site '", req.site, "' is at version ",
                                             site->version, ", commit expected ",
                                             req.base_version));
    }
    const int64_t v = req.version.version;
    {
      Stmt s(db_, "UPDATE sites SET version = ?, next_line_id = ? WHERE site = ?;");
      s.Bind(1, v).Bind(2, static_cast<int64_t>(req.next_line_id)).Bind(3, req.site);
      RETURN_IF_ERROR(s.Run());
    }
    {
      Stmt s(db_,
             "INSERT INTO versions(site, version, time_ns, kind, upload_id, vehicle_id, summary, "
             "tiles_changed) VALUES (?, ?, ?, ?, ?, ?, ?, ?);");
      s.Bind(1, req.site).Bind(2, v).Bind(3, req.version.time_unix_ns).Bind(4, req.version.kind);
      s.Bind(5, req.version.upload_id).Bind(6, req.version.vehicle_id).Bind(7, req.version.summary);
      s.Bind(8, int64_t{static_cast<int64_t>(req.tiles.size())});
      RETURN_IF_ERROR(s.Run());
    }
    for (const StoredTile& t : req.tiles) {
      if (t.key.site != req.site) return absl::InvalidArgumentError("commit: tile of another site");
      Stmt s(db_,
             "INSERT OR REPLACE INTO tiles(site, level, ix, iy, version, served_version, "
             "line_count, served_count, codec, served) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?);");
      s.Bind(1, t.key.site).Bind(2, int64_t{t.key.level}).Bind(3, int64_t{t.key.ix});
      s.Bind(4, int64_t{t.key.iy}).Bind(5, v).Bind(6, t.served_version);
      s.Bind(7, int64_t{t.line_count}).Bind(8, int64_t{t.served_count});
      s.BindBlob(9, t.codec).BindBlob(10, t.served);
      RETURN_IF_ERROR(s.Run());
      Stmt h(db_,
             "INSERT INTO tile_history(site, level, ix, iy, version, line_count, codec) "
             "VALUES (?, ?, ?, ?, ?, ?, ?);");
      h.Bind(1, t.key.site).Bind(2, int64_t{t.key.level}).Bind(3, int64_t{t.key.ix});
      h.Bind(4, int64_t{t.key.iy}).Bind(5, v).Bind(6, int64_t{t.line_count}).BindBlob(7, t.codec);
      RETURN_IF_ERROR(h.Run());
    }
    if (req.upload) {
      const UploadRecord& u = *req.upload;
      Stmt s(db_,
             "INSERT INTO uploads(upload_id, vehicle_id, site, version, time_ns, summary, "
             "response) VALUES (?, ?, ?, ?, ?, ?, ?);");
      s.Bind(1, u.upload_id).Bind(2, u.vehicle_id).Bind(3, u.site).Bind(4, v);
      s.Bind(5, u.time_unix_ns).Bind(6, u.summary).BindBlob(7, u.response);
      RETURN_IF_ERROR(s.Run());
    }
    return absl::OkStatus();
  }

  std::mutex mu_;
  sqlite3* db_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<TileStore>> OpenSqliteTileStore(const std::string& path,
                                                               const SqliteOptions& options) {
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &db,
                                 SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                                 nullptr);
  if (rc != SQLITE_OK) {
    const std::string msg = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    return absl::UnavailableError(absl::StrCat("cannot open database ", path, ": ", msg));
  }
  auto store = std::make_unique<SqliteTileStore>(db);
  absl::Status st = store->Init(options);
  if (!st.ok()) return absl::Status(st.code(), absl::StrCat(path, ": ", st.message()));
  return std::unique_ptr<TileStore>(std::move(store));
}

}  // namespace lessmap::server
