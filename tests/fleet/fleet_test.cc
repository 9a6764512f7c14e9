// A tiny fleet against the real lessmap-server: vehicle 0 maps the empty site (first visit
// through the SDK session), then both vehicles localize on the merged map from rendered
// pixels while the server is stopped and restarted under vehicle 0: the map keeps coming
// from the tile cache (status says so) and every queued upload lands exactly once.
#include <gtest/gtest.h>

#include "tests/fleet/fleet.h"
#include "tests/integration/sdk_test_util.h"

namespace lessmap::testing {
namespace {

// Two vehicles against a fresh lessmap-server in its own directory, two rounds, an outage in
// round 2 that stops and restarts that server; removed with its directory at the end.
struct TinyFleet {
  explicit TinyFleet(const std::string& name) : dir(TempDir(name)), db(dir + "/map.db"), server(db) {
    o.operator_token = MakeToken(db, "operator");
    o.vehicles = {{"car-0", MakeToken(db, "vehicle", "car-0")}, {"car-1", MakeToken(db, "vehicle", "car-1")}};
    o.server = "127.0.0.1:" + std::to_string(FreeLoopbackPort());
    server.set_listen(o.server);
    server.Start();
    o.rounds = 2;
    o.repaint_round = 0;
    o.work_dir = dir + "/work";
    o.outage_round = 2;
    o.stop_server = [this] { server.Stop(); };
    o.start_server = [this] { server.Start(); };
  }
  TinyFleet(const TinyFleet&) = delete;  // the fault-injection callbacks hold `this`
  ~TinyFleet() {
    server.Stop();
    std::filesystem::remove_all(dir);
  }
  const std::string dir, db;
  ServerProcess server;
  fleet::FleetOptions o;
};

TEST(Fleet, FirstVisitThenLocalizesThroughAnOutage) {
  TinyFleet f("fleet");
  fleet::FleetOptions& o = f.o;
  // Self-calibrated rigs, as the vehicles run (the default). With the written rigs the first
  // visit's map is 25 cm off and car-1's start-up on it never confirms (session 10).
  // 40 m of one aisle: its markings across the aisle (an arrow, slot ends) come into view
  // after 25-30 m, and until then the start-up cannot know where along the aisle it is.
  o.max_frames = 160;
  o.png = f.dir + "/map.png";
  o.outage_from = 0.6;  // while vehicle 0 is localized (frames 96-136)
  o.outage_to = 0.85;

  auto report = fleet::RunFleet(o);
  ASSERT_TRUE(report.ok()) << report.status();
  std::printf("%s", fleet::FormatReport(*report, o).c_str());
  ASSERT_EQ(report->rounds.size(), 2u);
  const fleet::RoundReport& r1 = report->rounds[0];
  const fleet::RoundReport& r2 = report->rounds[1];
  ASSERT_EQ(r1.drives.size(), 1u);
  EXPECT_TRUE(r1.drives[0].first_visit);
  EXPECT_GT(r1.version, 0);
  EXPECT_GT(r1.published_lines, 15);  // lines two uploads agreed on
  ASSERT_EQ(r2.drives.size(), 2u);
  EXPECT_GT(r2.version, r1.version);  // the localizing vehicles' updates merged
  EXPECT_TRUE(report->aligned);

  // The second vehicle (no outage) localizes on most frames once it found the map (its start
  // is where the short first visit's lines are still tentative), within a bound.
  const fleet::DriveReport& car1 = r2.drives[1];
  EXPECT_FALSE(car1.first_visit);
  EXPECT_GT(car1.status[1], 20) << "LOCALIZED frames";
  EXPECT_GE(car1.status[1], (car1.frames - car1.status[0]) * 6 / 10) << "LOCALIZED of the initialized frames";
  EXPECT_EQ(car1.status[3], 0) << "LOST frames";
  EXPECT_LE(car1.all.rmse_m, 0.2);

  // The outage: vehicle 0 drove on the cached map and said so, and still localized there.
  const fleet::DriveReport& car0 = r2.drives[0];
  EXPECT_GT(car0.from_cache_frames, 10);
  EXPECT_GT(car0.from_cache_localized, 0);
  // Every upload of the round landed once: acked = enqueued = uploads the server counted.
  int64_t enqueued = 0;
  for (const auto& d : r2.drives) {
    EXPECT_EQ(d.uploads_acked, d.uploads_enqueued) << d.vehicle_id;
    EXPECT_EQ(d.uploads_pending, 0) << d.vehicle_id;
    enqueued += d.uploads_enqueued;
  }
  EXPECT_GT(enqueued, 0);
  EXPECT_EQ(r2.uploads_landed, enqueued);
  EXPECT_TRUE(std::filesystem::exists(o.png));
}

// Two deterministic runs of the same fleet (fresh server, fresh work directory each), with an
// outage: every per-drive figure is the same to the last bit, and so is the served map.
TEST(Fleet, DeterministicRunsRepeatExactly) {
  auto run = [](const std::string& name) -> absl::StatusOr<fleet::FleetReport> {
    TinyFleet f(name);
    f.o.deterministic = true;
    f.o.max_frames = 120;
    f.o.outage_from = 0.5;
    f.o.outage_to = 0.75;
    return fleet::RunFleet(f.o);
  };
  auto a = run("fleet_det_a");
  ASSERT_TRUE(a.ok()) << a.status();
  auto b = run("fleet_det_b");
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ(a->rounds.size(), 2u);
  ASSERT_EQ(b->rounds.size(), 2u);
  EXPECT_GT(a->rounds[1].drives[0].from_cache_frames, 0);  // the outage happened
  for (size_t r = 0; r < a->rounds.size(); ++r) {
    const fleet::RoundReport& ra = a->rounds[r];
    const fleet::RoundReport& rb = b->rounds[r];
    EXPECT_EQ(ra.version, rb.version) << "round " << r + 1;
    EXPECT_EQ(ra.published_lines, rb.published_lines) << "round " << r + 1;
    EXPECT_EQ(ra.tile_bytes, rb.tile_bytes) << "round " << r + 1;
    EXPECT_EQ(ra.lines_added, rb.lines_added) << "round " << r + 1;
    ASSERT_EQ(ra.drives.size(), rb.drives.size());
    for (size_t v = 0; v < ra.drives.size(); ++v) {
      const fleet::DriveReport& da = ra.drives[v];
      const fleet::DriveReport& db = rb.drives[v];
      EXPECT_EQ(da.status, db.status) << da.vehicle_id << " round " << r + 1;
      EXPECT_EQ(da.from_cache_frames, db.from_cache_frames) << da.vehicle_id;
      EXPECT_EQ(da.all.n, db.all.n) << da.vehicle_id;
      EXPECT_EQ(da.all.rmse_m, db.all.rmse_m) << da.vehicle_id << " round " << r + 1;
      EXPECT_EQ(da.all.max_m, db.all.max_m) << da.vehicle_id << " round " << r + 1;
      EXPECT_EQ(da.uploads_enqueued, db.uploads_enqueued) << da.vehicle_id;
      EXPECT_EQ(da.uploads_acked, da.uploads_enqueued) << da.vehicle_id;
    }
  }
}

TEST(Fleet, BadOptionsAreNamed) {
  fleet::FleetOptions o;
  auto r = fleet::RunFleet(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("--server"), std::string::npos) << r.status();
  o.server = "127.0.0.1:1";
  o.operator_token = "x";
  o.vehicles = {{"a", "t"}, {"a", "u"}};
  r = fleet::RunFleet(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("twice"), std::string::npos) << r.status();
}

}  // namespace
}  // namespace lessmap::testing
