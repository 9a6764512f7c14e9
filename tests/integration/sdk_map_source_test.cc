// The SDK's ServerMapSource + TileCache against the real lessmap-server on loopback:
// differential fetch, offline restart from the disk cache, background refresh, prefetch
// ahead along the motion, bearer-token auth.
#include <algorithm>
#include <cstdio>

#include "client_sdk/net/server_map_source.h"
#include "tests/integration/sdk_test_util.h"

namespace lessmap::testing {
namespace {

using std::chrono::milliseconds;
using net::FetchMode;
using net::ServerMapSource;
using net::ServerMapSourceOptions;

class SdkMapSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    srv_.Start(::testing::UnitTest::GetInstance()->current_test_info()->name());
    cache_dir_ = srv_.dir + "/tiles";
  }
  ServerMapSourceOptions Options(FetchMode mode) const {
    ServerMapSourceOptions o;
    o.server = {srv_.address, srv_.car_token};
    o.site = "lot";
    o.cache_dir = cache_dir_;
    o.mode = mode;
    o.refresh_period = milliseconds(100);
    o.retry_period = milliseconds(50);
    o.rpc_deadline = milliseconds(1000);
    return o;
  }
  // Two uploads publish the lot (x 2..27, y 1..8: tiles ix 0..1 at 16 m).
  void PublishLot() {
    lot_ = SyntheticLot::Make(2.0, 1.0, 10);
    srv_.Upload("a1", lot_, SE2(5, 2, 0.1));
    const auto r = srv_.Upload("a2", lot_, SE2(12, 3, -0.1));
    ASSERT_GE(r.changed_size(), 2);
    published_tiles_ = r.changed_size();
  }

  SdkServer srv_;
  std::string cache_dir_;
  SyntheticLot lot_;
  int published_tiles_ = 0;
};

TEST_F(SdkMapSourceTest, DifferentialFetchSendsKnownVersionsAndGetsOnlyChanges) {
  PublishLot();
  auto src = ServerMapSource::Create(Options(FetchMode::kManual));
  ASSERT_TRUE(src.ok()) << src.status();
  const Eigen::Vector2d c(10, 5);
  ASSERT_TRUE((*src)->Fetch(c, 100.0).ok());
  net::FetchStats s = (*src)->stats();
  EXPECT_EQ(s.tiles_received, published_tiles_);
  EXPECT_EQ(s.known_sent, 0);
  auto view = (*src)->Query(c, 30.0);
  ASSERT_TRUE(view.ok());
  EXPECT_FALSE(view->from_cache_only);
  EXPECT_GE(view->lines.size(), lot_.lines.size());

  // Knows every version: nothing is sent back.
  ASSERT_TRUE((*src)->Fetch(c, 100.0).ok());
  net::FetchStats s2 = (*src)->stats();
  EXPECT_EQ(s2.tiles_received, s.tiles_received);
  EXPECT_EQ(s2.bytes_received, s.bytes_received);
  EXPECT_EQ(s2.known_sent, published_tiles_);
  EXPECT_EQ(s2.tiles_dropped, 0);

  // After an upload that changes one far tile, exactly that tile comes.
  SyntheticLot extra;
  extra.lines.push_back({{40.0, 3.0}, {44.0, 3.0}, {0, 1}});
  srv_.Upload("b1", extra, SE2(40, 2, 0));
  const auto r = srv_.Upload("b2", extra, SE2(41, 2, 0));
  ASSERT_EQ(r.changed_size(), 1);
  ASSERT_TRUE((*src)->Fetch(c, 100.0).ok());
  net::FetchStats s3 = (*src)->stats();
  EXPECT_EQ(s3.tiles_received - s2.tiles_received, 1);
  EXPECT_EQ((*src)->cache().version_of(r.changed(0).key().ix(), r.changed(0).key().iy()),
            r.changed(0).version());
  EXPECT_EQ(s3.site_version, r.version());
  const auto wide = (*src)->Query(c, 40.0);
  EXPECT_NE(wide->signature, view->signature);
}

TEST_F(SdkMapSourceTest, OfflineRestartAnswersFromDiskWithFromCacheOnly) {
  PublishLot();
  const Eigen::Vector2d c(10, 5);
  MapView online;
  {
    auto src = ServerMapSource::Create(Options(FetchMode::kBackground));
    ASSERT_TRUE(src.ok());
    auto v = (*src)->Query(c, 16.0);  // waits (briefly) for the first fetch
    ASSERT_TRUE(v.ok());
    online = *v;
    EXPECT_FALSE(online.from_cache_only);
    ASSERT_GE(online.lines.size(), lot_.lines.size());
  }
  srv_.server->Stop();

  // "Vehicle restart" without network: the cache on disk answers.
  auto src = ServerMapSource::Create(Options(FetchMode::kBackground));
  ASSERT_TRUE(src.ok());
  const auto t0 = std::chrono::steady_clock::now();
  auto v = (*src)->Query(c, 16.0);
  const double first_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(v.ok());
  EXPECT_TRUE(v->from_cache_only);
  EXPECT_EQ(v->signature, online.signature);
  EXPECT_EQ(v->lines.size(), online.lines.size());
  EXPECT_LE(first_ms, 150.0);  // bounded by query_wait (100 ms), never the RPC deadline

  // Known offline: later queries of new areas do not wait at all.
  std::vector<double> ms;
  for (int i = 0; i < 2000; ++i) {
    const auto a = std::chrono::steady_clock::now();
    auto q = (*src)->Query(c + Eigen::Vector2d(0.01 * i, 0.0), 16.0);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
    ASSERT_TRUE(q->from_cache_only);
  }
  std::sort(ms.begin(), ms.end());
  std::printf("offline query (%zu lines): first %.2f ms, median %.1f us, p99 %.1f us\n",
              v->lines.size(), first_ms, 1e3 * ms[ms.size() / 2], 1e3 * ms[ms.size() * 99 / 100]);
  std::fflush(stdout);
  EXPECT_LE(ms[ms.size() * 99 / 100], 20.0);

  // Back online at the same address: the source notices and serves fresh again.
  srv_.server->Start();
  bool fresh = false;
  const auto back = std::chrono::steady_clock::now();
  for (int i = 0; i < 100 && !fresh; ++i) {
    std::this_thread::sleep_for(milliseconds(50));
    fresh = !(*src)->Query(c, 16.0)->from_cache_only;
  }
  std::printf("fresh again %.2f s after the server restarted\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - back).count());
  std::fflush(stdout);
  EXPECT_TRUE(fresh) << "requests " << (*src)->stats().requests << ", failures "
                     << (*src)->stats().failures << ": " << (*src)->stats().last_error;
}

TEST_F(SdkMapSourceTest, BackgroundRefreshPicksUpMapChanges) {
  PublishLot();
  auto src = ServerMapSource::Create(Options(FetchMode::kBackground));
  ASSERT_TRUE(src.ok());
  const Eigen::Vector2d c(10, 5);
  const MapView before = *(*src)->Query(c, 16.0);
  ASSERT_FALSE(before.lines.empty());
  SyntheticLot extra;
  extra.lines.push_back({{6.0, 12.0}, {12.0, 12.0}, {0, 1}});
  srv_.Upload("c1", extra, SE2(8, 10, 0));
  srv_.Upload("c2", extra, SE2(9, 10, 0));
  bool changed = false;
  for (int i = 0; i < 60 && !changed; ++i) {
    std::this_thread::sleep_for(milliseconds(50));
    const MapView now = *(*src)->Query(c, 16.0);
    changed = now.signature != before.signature && now.lines.size() > before.lines.size();
  }
  EXPECT_TRUE(changed);
}

TEST_F(SdkMapSourceTest, SensorClockDrivesRefreshAndNoticesAStoppedServer) {
  // Wall-clock periods of an hour: only the sensor clock can make the fetcher run.
  PublishLot();
  auto opts = Options(FetchMode::kBackground);
  opts.refresh_period = std::chrono::hours(1);
  opts.retry_period = std::chrono::hours(1);
  auto src = ServerMapSource::Create(opts);
  ASSERT_TRUE(src.ok());
  const Eigen::Vector2d c(10, 5);
  ASSERT_FALSE((*src)->Query(c, 16.0)->from_cache_only);  // first query: fetched, waited for
  const int64_t hour_ns = 3600LL * 1'000'000'000LL;
  int64_t t = 5'000'000'000LL;
  (*src)->AdvanceClock(t);
  auto wait_requests = [&](int64_t n) {
    for (int i = 0; i < 100 && (*src)->stats().requests < n; ++i) std::this_thread::sleep_for(milliseconds(20));
    return (*src)->stats().requests;
  };
  const int64_t r0 = wait_requests(1);
  (*src)->AdvanceClock(t += hour_ns / 2);  // not due yet
  std::this_thread::sleep_for(milliseconds(200));
  EXPECT_EQ((*src)->stats().requests, r0);
  srv_.server->Stop();
  (*src)->AdvanceClock(t += hour_ns);  // due: the refresh fails, the source says so
  EXPECT_GT(wait_requests(r0 + 1), r0);
  for (int i = 0; i < 100 && (*src)->server_reachable(); ++i) std::this_thread::sleep_for(milliseconds(20));
  EXPECT_FALSE((*src)->server_reachable());
  EXPECT_TRUE((*src)->Query(c, 16.0)->from_cache_only);
  srv_.server->Start();
  bool back = false;  // retries follow the sensor clock too
  for (int i = 0; i < 100 && !back; ++i) {
    (*src)->AdvanceClock(t += hour_ns);
    std::this_thread::sleep_for(milliseconds(50));
    back = (*src)->server_reachable();
  }
  EXPECT_TRUE(back) << (*src)->stats().last_error;
}

TEST_F(SdkMapSourceTest, CallerThreadModeRefreshesOnSensorTimeInsideTheCalls) {
  // No thread: every request happens inside Query or AdvanceClock, so each call's effect is
  // visible as it returns, with no sleeping.
  PublishLot();
  auto opts = Options(FetchMode::kCallerThread);
  // A new channel after UNAVAILABLE: the retry reaches the restarted server at once, without
  // waiting out the old channel's reconnect backoff (as synchronous sessions run).
  opts.server.fresh_channel_after_unavailable = true;
  opts.refresh_period = std::chrono::seconds(2);
  opts.retry_period = std::chrono::milliseconds(500);
  opts.prefetch_ahead_m = 0.0;
  auto src = ServerMapSource::Create(opts);
  ASSERT_TRUE(src.ok());
  const Eigen::Vector2d c(10, 5);
  int64_t t = 1'000'000'000LL;
  (*src)->AdvanceClock(t);  // starts the sensor clock; nothing queried yet
  EXPECT_EQ((*src)->stats().requests, 0);
  const MapView before = *(*src)->Query(c, 16.0);  // not covered: fetched now
  EXPECT_EQ((*src)->stats().requests, 1);
  ASSERT_FALSE(before.lines.empty());
  EXPECT_FALSE(before.from_cache_only);
  (*src)->Query(c, 16.0).IgnoreError();  // covered: no request
  EXPECT_EQ((*src)->stats().requests, 1);
  SyntheticLot extra;
  extra.lines.push_back({{6.0, 12.0}, {12.0, 12.0}, {0, 1}});
  srv_.Upload("c1", extra, SE2(8, 10, 0));
  srv_.Upload("c2", extra, SE2(9, 10, 0));
  (*src)->AdvanceClock(t += 1'000'000'000LL);  // 1 s: not due
  EXPECT_EQ((*src)->stats().requests, 1);
  (*src)->AdvanceClock(t += 1'500'000'000LL);  // 2.5 s after the start: due, fetched in the call
  EXPECT_EQ((*src)->stats().requests, 2);
  const MapView after = *(*src)->Query(c, 16.0);
  EXPECT_NE(after.signature, before.signature);
  EXPECT_GT(after.lines.size(), before.lines.size());
  srv_.server->Stop();
  (*src)->AdvanceClock(t += 2'000'000'000LL);  // due: fails inside the call
  EXPECT_EQ((*src)->stats().requests, 3);
  EXPECT_FALSE((*src)->server_reachable());
  EXPECT_TRUE((*src)->Query({40, 40}, 16.0)->from_cache_only);  // offline: no request per query
  EXPECT_EQ((*src)->stats().requests, 3);
  srv_.server->Start();
  (*src)->AdvanceClock(t += 400'000'000LL);  // retry not due yet
  EXPECT_EQ((*src)->stats().requests, 3);
  (*src)->AdvanceClock(t += 200'000'000LL);  // due: the retry reaches the restarted server
  EXPECT_EQ((*src)->stats().requests, 4);
  EXPECT_TRUE((*src)->server_reachable()) << (*src)->stats().last_error;
}

TEST_F(SdkMapSourceTest, PrefetchesAheadAlongTheMotion) {
  // Tiles along x: a marking in every 16 m tile from x = 0 to 96.
  SyntheticLot row;
  for (int i = 0; i < 6; ++i) row.lines.push_back({{16.0 * i + 4, 8.0}, {16.0 * i + 10, 8.0}, {0, 1}});
  srv_.Upload("r1", row, SE2(40, 6, 0));
  srv_.Upload("r2", row, SE2(41, 6, 0));
  auto opts = Options(FetchMode::kBackground);
  opts.fetch_margin_m = 1.0;
  opts.prefetch_ahead_m = 40.0;
  auto src = ServerMapSource::Create(opts);
  ASSERT_TRUE(src.ok());
  // Query radius 4 m around x = 8, then x = 12: fetch discs reach x ~ 19 only, the prefetch
  // disc is centred at x ~ 52 (tile ix 3).
  ASSERT_TRUE((*src)->Query({8.0, 8.0}, 4.0).ok());
  ASSERT_TRUE((*src)->Query({12.0, 8.0}, 4.0).ok());
  bool ahead = false;
  for (int i = 0; i < 60 && !ahead; ++i) {
    std::this_thread::sleep_for(milliseconds(50));
    ahead = (*src)->cache().version_of(3, 0) > 0;
  }
  EXPECT_TRUE(ahead);
  EXPECT_EQ((*src)->cache().version_of(5, 0), -1);  // not everything: only ahead
}

TEST_F(SdkMapSourceTest, BadTokenIsRefusedAndNotTreatedAsFresh) {
  PublishLot();
  auto opts = Options(FetchMode::kManual);
  opts.server.token = "not-a-token";
  auto src = ServerMapSource::Create(opts);
  ASSERT_TRUE(src.ok());
  const absl::Status st = (*src)->Fetch({10, 5}, 50.0);
  EXPECT_EQ(st.code(), absl::StatusCode::kUnauthenticated) << st;
  EXPECT_EQ((*src)->cache().size(), 0u);
  EXPECT_TRUE((*src)->Query({10, 5}, 16.0)->from_cache_only);
}

}  // namespace
}  // namespace lessmap::testing
