// The map server as a MapSource (DESIGN.md section 14): a TileCache kept fresh by a
// background thread with differential GetTiles requests. The localizer cannot tell it from a
// map file.
//
//   Query(centre, r): answers from the cache. When the cache has not been refreshed around
//     the query since start, it wakes the fetcher and waits at most `query_wait` for it;
//     otherwise it never blocks on the network.
//   Fetcher thread: every `refresh_period` (sooner when woken) one GetTiles around the last
//     query (radius r*sqrt(2) + margin) sending the versions of the cached tiles in range, and,
//     when moving, one more centred `prefetch_ahead_m` ahead along the direction of motion.
//     New or changed tiles are stored, dropped keys removed; while the server is unreachable
//     it retries every `retry_period`.
//   FetchMode::kCallerThread: the same refresh rounds, run inside Query and AdvanceClock on
//     the caller's thread instead (no thread): what the map holds at each frame then depends
//     on the sensor time only, so a replayed log gives the same result on every run and
//     machine. kManual: no automatic fetch at all; callers use Fetch().
//   Clock: periods run on the wall clock until the first AdvanceClock(t); from then on on the
//     caller's sensor time (the session passes every frame's timestamp), so a log replayed
//     faster than real time refreshes, and notices an unreachable server, after the same
//     stretch of drive as on the road.
//   MapView::from_cache_only: true while the latest fetch attempt failed or none has
//     succeeded yet (the view may be stale); false once the server answered.
//
// Thread safety: Query, Fetch and stats may be called from any thread.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "client_sdk/localization/map_source.h"
#include "client_sdk/net/map_client.h"
#include "client_sdk/net/tile_cache.h"

namespace lessmap::net {

enum class FetchMode {
  kBackground,    // a fetcher thread (vehicles)
  kCallerThread,  // refresh rounds on the caller's thread, on sensor time (deterministic replay)
  kManual,        // callers use Fetch() (tests, tools)
};

struct ServerMapSourceOptions {
  MapClientOptions server;
  std::string site;
  int32_t level = 0;
  std::string cache_dir;  // empty: memory only (no offline restart)
  bool fsync = true;
  // Fetch geometry.
  double fetch_margin_m = 16.0;    // beyond the query's square
  double prefetch_ahead_m = 32.0;  // second fetch centre ahead of the vehicle; 0 = off
  // Timing.
  std::chrono::milliseconds query_wait{100};
  std::chrono::milliseconds rpc_deadline{2000};
  std::chrono::milliseconds refresh_period{2000};
  std::chrono::milliseconds retry_period{500};
  FetchMode mode = FetchMode::kBackground;
};

struct FetchStats {
  int64_t requests = 0;
  int64_t failures = 0;
  int64_t tiles_received = 0;  // new or changed tiles applied
  int64_t tiles_dropped = 0;
  int64_t bytes_received = 0;  // tile codec bytes
  int64_t known_sent = 0;      // tile versions sent with requests
  int64_t site_version = -1;   // as of the last answer
  std::string last_error;      // of the latest failed request
};

class ServerMapSource final : public MapSource {
 public:
  static absl::StatusOr<std::unique_ptr<ServerMapSource>> Create(ServerMapSourceOptions options);
  ~ServerMapSource() override;

  absl::StatusOr<MapView> Query(const Eigen::Vector2d& center, double radius_m) override;
  std::string Describe() const override;

  // One differential GetTiles around `center` (disc of `radius_m`), applied to the cache, on
  // the caller's thread.
  absl::Status Fetch(const Eigen::Vector2d& center, double radius_m);

  // Sensor time of the latest frame (ns). Wakes the fetcher when a refresh (or, while the
  // server is unreachable, a retry) is due; see Clock above.
  void AdvanceClock(int64_t t_ns);

  FetchStats stats() const;
  bool server_reachable() const { return reachable_.load(); }
  const TileCache& cache() const { return *cache_; }

 private:
  explicit ServerMapSource(ServerMapSourceOptions options) : options_(std::move(options)) {}
  void Run();
  // One refresh round around the interest (fetch, prefetch ahead), `lock` (on mu_) held on
  // entry and exit, released during the requests.
  void RefreshRound(std::unique_lock<std::mutex>& lock);
  bool Covered(const Eigen::Vector2d& center, double radius_m) const;  // mu_ held

  ServerMapSourceOptions options_;
  std::unique_ptr<MapClient> client_;
  std::unique_ptr<TileCache> cache_;
  std::atomic<bool> reachable_{false};

  mutable std::mutex mu_;
  std::condition_variable wake_, fetched_;
  bool stop_ = false;
  bool want_fetch_ = false;
  bool sensor_clock_ = false;  // AdvanceClock called: no wall-clock periods
  int64_t next_due_ns_ = 0;    // sensor time of the next refresh or retry
  int64_t clock_ns_ = 0;       // latest sensor time
  uint64_t started_ = 0;   // fetch rounds started
  uint64_t finished_ = 0;  // last fetch round finished (success or not)
  // Interest: the last query and the direction of motion.
  std::optional<Eigen::Vector2d> interest_;
  double interest_radius_m_ = 0.0;
  Eigen::Vector2d heading_ = Eigen::Vector2d::Zero();
  // Discs fetched successfully since start (centre, radius), latest few.
  std::vector<std::pair<Eigen::Vector2d, double>> fresh_;
  FetchStats stats_;
  std::thread thread_;
};

}  // namespace lessmap::net
