#include "client_sdk/net/server_map_source.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "client_sdk/net/proto_convert.h"

namespace lessmap::net {

absl::StatusOr<std::unique_ptr<ServerMapSource>> ServerMapSource::Create(ServerMapSourceOptions o) {
  if (o.site.empty()) return absl::InvalidArgumentError("server map source: site is empty");
  if (o.server.address.empty()) return absl::InvalidArgumentError("server map source: address is empty");
  std::unique_ptr<ServerMapSource> s(new ServerMapSource(std::move(o)));
  auto cache = TileCache::Open(s->options_.cache_dir, s->options_.site, s->options_.level,
                               kDefaultTileSizeM, s->options_.fsync);
  if (!cache.ok()) return cache.status();
  s->cache_ = std::move(*cache);
  s->client_ = std::make_unique<MapClient>(s->options_.server);
  if (s->options_.mode == FetchMode::kBackground) s->thread_ = std::thread([p = s.get()] { p->Run(); });
  return s;
}

ServerMapSource::~ServerMapSource() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

std::string ServerMapSource::Describe() const {
  return absl::StrCat("map server ", options_.server.address, " (site ", options_.site, ", level ",
                      options_.level, ", ", cache_->size(), " cached tiles",
                      options_.cache_dir.empty() ? "" : " in " + options_.cache_dir, ")");
}

bool ServerMapSource::Covered(const Eigen::Vector2d& c, double r) const {
  const double need = r * std::sqrt(2.0);
  for (const auto& [fc, fr] : fresh_)
    if ((c - fc).norm() + need <= fr + 1e-9) return true;
  return false;
}

absl::Status ServerMapSource::Fetch(const Eigen::Vector2d& center, double radius_m) {
  v1::GetTilesRequest req;
  req.set_site(options_.site);
  req.set_level(options_.level);
  req.set_center_x(center.x());
  req.set_center_y(center.y());
  req.set_radius_m(radius_m);
  const std::vector<TileVersion> known = cache_->KnownInDisc(center, radius_m);
  for (const TileVersion& k : known) {
    v1::KnownTile* kt = req.add_known();
    TileKeyToProto({options_.site, options_.level, k.ix, k.iy}, kt->mutable_key());
    kt->set_version(k.version);
  }
  auto resp = client_->GetTiles(req, options_.rpc_deadline);
  std::lock_guard<std::mutex> lock(mu_);
  ++stats_.requests;
  stats_.known_sent += static_cast<int64_t>(known.size());
  if (!resp.ok()) {
    ++stats_.failures;
    stats_.last_error = resp.status().ToString();
    reachable_ = false;
    return resp.status();
  }
  reachable_ = true;
  absl::Status first_error;
  if (resp->tile_size_m() > 0.0 && resp->tile_size_m() != cache_->tile_size_m()) {
    first_error.Update(cache_->SetTileSize(resp->tile_size_m()));
  }
  for (const v1::TileKey& k : resp->drop()) {
    if (k.site() != options_.site || k.level() != options_.level) continue;
    first_error.Update(cache_->Drop(k.ix(), k.iy()));
    ++stats_.tiles_dropped;
  }
  for (const v1::Tile& t : resp->tiles()) {
    if (t.key().site() != options_.site || t.key().level() != options_.level) continue;
    absl::Status st = cache_->Put(t.key().ix(), t.key().iy(), t.version(), t.codec());
    if (st.ok()) {
      ++stats_.tiles_received;
      stats_.bytes_received += static_cast<int64_t>(t.codec().size());
    }
    first_error.Update(st);
  }
  stats_.site_version = resp->site_version();
  fresh_.push_back({center, radius_m});
  if (fresh_.size() > 8) fresh_.erase(fresh_.begin());
  return first_error;
}

absl::StatusOr<MapView> ServerMapSource::Query(const Eigen::Vector2d& c, double r) {
  if (!c.allFinite() || !(r > 0.0)) return absl::InvalidArgumentError("map query: bad centre or radius");
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (interest_) {
      const Eigen::Vector2d d = c - *interest_;
      if (d.norm() > 0.5) heading_ = d.normalized();
    }
    interest_ = c;
    interest_radius_m_ = r;
    if (!Covered(c, r) && options_.mode == FetchMode::kCallerThread) {
      // Fetched here and now, unless the server is known unreachable: then the cache at once
      // (AdvanceClock retries when due).
      if (reachable_ || finished_ == 0) RefreshRound(lock);
    } else if (!Covered(c, r) && options_.mode == FetchMode::kBackground) {
      want_fetch_ = true;
      wake_.notify_all();
      // Known offline: answer from the cache at once. Else wait for one fetch round that
      // starts after this request, or the deadline.
      if (reachable_ || finished_ == 0) {
        const uint64_t target = started_ + 1;
        fetched_.wait_for(lock, options_.query_wait,
                          [&] { return stop_ || Covered(c, r) || finished_ >= target; });
      }
    }
  }
  MapView view = cache_->Query(c, r);
  view.from_cache_only = !reachable_.load();
  return view;
}

void ServerMapSource::AdvanceClock(int64_t t_ns) {
  if (options_.mode == FetchMode::kManual) return;
  std::unique_lock<std::mutex> lock(mu_);
  if (!sensor_clock_) {
    sensor_clock_ = true;
    next_due_ns_ = t_ns + std::chrono::nanoseconds(options_.refresh_period).count();
  }
  clock_ns_ = std::max(clock_ns_, t_ns);
  if (clock_ns_ >= next_due_ns_ && started_ == finished_) {
    // The next due time is set when this round finishes (refresh or retry period).
    next_due_ns_ = std::numeric_limits<int64_t>::max();
    if (options_.mode == FetchMode::kCallerThread) {
      RefreshRound(lock);
      return;
    }
    want_fetch_ = true;
    wake_.notify_all();
  }
}

FetchStats ServerMapSource::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

void ServerMapSource::Run() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stop_) {
    const auto period = reachable_ ? options_.refresh_period : options_.retry_period;
    if (sensor_clock_) {
      wake_.wait(lock, [&] { return stop_ || want_fetch_; });
    } else {
      wake_.wait_for(lock, period, [&] { return stop_ || want_fetch_; });
    }
    if (stop_) break;
    RefreshRound(lock);
  }
}

void ServerMapSource::RefreshRound(std::unique_lock<std::mutex>& lock) {
  want_fetch_ = false;
  if (!interest_) {
    if (sensor_clock_) next_due_ns_ = clock_ns_ + std::chrono::nanoseconds(options_.refresh_period).count();
    return;
  }
  const Eigen::Vector2d center = *interest_;
  const Eigen::Vector2d heading = heading_;
  const double radius = interest_radius_m_ * std::sqrt(2.0) + options_.fetch_margin_m;
  const uint64_t round = ++started_;
  lock.unlock();
  absl::Status st = Fetch(center, radius);
  if (st.ok() && options_.prefetch_ahead_m > 0.0 && heading.squaredNorm() > 0.0) {
    Fetch(center + options_.prefetch_ahead_m * heading, radius).IgnoreError();
  }
  lock.lock();
  finished_ = round;
  if (sensor_clock_) {
    next_due_ns_ = clock_ns_ + std::chrono::nanoseconds(st.ok() ? options_.refresh_period : options_.retry_period).count();
  }
  fetched_.notify_all();
}

}  // namespace lessmap::net
