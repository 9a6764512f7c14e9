// Many vehicles at once, and crash safety: the real lessmap-server on loopback.
#include <atomic>
#include <mutex>
#include <set>

#include <sqlite3.h>

#include "tests/integration/server_test_util.h"

namespace lessmap::testing {
namespace {

struct Fixture {
  std::string dir, db, op;
  std::vector<std::string> vehicle_tokens;
  std::unique_ptr<ServerProcess> server;

  void Start(const std::string& name, int vehicles, std::vector<std::string> extra = {}) {
    dir = TempDir(name);
    db = dir + "/map.db";
    op = MakeToken(db, "operator");
    for (int v = 0; v < vehicles; ++v) vehicle_tokens.push_back(MakeToken(db, "vehicle", "car-" + std::to_string(v)));
    auto [rc, out] = RunCommand(BinDir() + "/lessmap-server --db " + db + " --create-site lot >/dev/null 2>&1");
    ASSERT_EQ(rc, 0);
    server = std::make_unique<ServerProcess>(db, extra);
    server->Start();
  }
  ~Fixture() {
    server.reset();
    std::filesystem::remove_all(dir);
  }
};

// Upload `n`: a few stripes somewhere in a 200 m x 200 m lot (distinct places per vehicle).
v1::UploadKeyframesRequest MakeUpload(int vehicle, int n) {
  v1::UploadKeyframesRequest req;
  req.set_upload_id("car-" + std::to_string(vehicle) + "-" + std::to_string(n));
  req.set_vehicle_id("car-" + std::to_string(vehicle));
  req.set_site("lot");
  const SyntheticLot lot = SyntheticLot::Make(10.0 * (vehicle % 16), 10.0 * n, 3);
  AddKeyframe(lot, SE2(10.0 * (vehicle % 16), 10.0 * n, 0.0), &req);
  return req;
}

TEST(ServerConcurrencyTest, SixteenClientsUploadConcurrently) {
  Fixture f;
  f.Start("concurrent", 16);
  constexpr int kClients = 16, kUploads = 6;
  std::mutex mu;
  std::map<std::string, int64_t> acked;  // upload_id -> version
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int c = 0; c < kClients; ++c) {
    threads.emplace_back([&, c] {
      auto stub = v1::MapService::NewStub(grpc::CreateChannel(f.server->address(),
                                                              grpc::InsecureChannelCredentials()));
      int64_t last = 0;
      for (int n = 0; n < kUploads; ++n) {
        grpc::ClientContext ctx;
        Authorize(&ctx, f.vehicle_tokens[c]);
        v1::UploadKeyframesResponse resp;
        const auto req = MakeUpload(c, n);
        const grpc::Status st = stub->UploadKeyframes(&ctx, req, &resp);
        if (!st.ok() || resp.version() <= last) {
          ++failures;
          continue;
        }
        last = resp.version();  // one client's versions strictly increase
        std::lock_guard<std::mutex> lock(mu);
        acked[req.upload_id()] = resp.version();
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(failures.load(), 0);
  ASSERT_EQ(acked.size(), static_cast<size_t>(kClients * kUploads));
  std::set<int64_t> versions;
  for (const auto& [id, v] : acked) versions.insert(v);
  EXPECT_EQ(versions.size(), acked.size());  // every upload its own version
  EXPECT_EQ(*versions.begin(), 1);
  EXPECT_EQ(*versions.rbegin(), static_cast<int64_t>(acked.size()));
  auto admin = f.server->Admin();
  grpc::ClientContext ctx;
  Authorize(&ctx, f.op);
  v1::ListVersionsRequest lreq;
  lreq.set_site("lot");
  v1::ListVersionsResponse lv;
  ASSERT_TRUE(admin->ListVersions(&ctx, lreq, &lv).ok());
  ASSERT_EQ(lv.versions_size(), static_cast<int>(acked.size()));
  for (const auto& v : lv.versions()) {
    ASSERT_TRUE(acked.count(v.upload_id())) << v.upload_id();
    EXPECT_EQ(acked[v.upload_id()], v.version());
  }
  // Nothing lost: every upload's lines are in the map (tentative after one pass each).
  grpc::ClientContext sctx;
  Authorize(&sctx, f.op);
  v1::GetStatsRequest sreq;
  sreq.set_site("lot");
  v1::GetStatsResponse stats;
  ASSERT_TRUE(admin->GetStats(&sctx, sreq, &stats).ok());
  EXPECT_GE(stats.sites(0).lines(), kClients * kUploads * 7);
  EXPECT_EQ(stats.sites(0).uploads(), kClients * kUploads);
}

TEST(ServerConcurrencyTest, SigkillDuringUploadStormLosesNoAcknowledgedUpload) {
  Fixture f;
  f.Start("crash", 8);
  std::mutex mu;
  std::map<std::string, int64_t> acked;
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  for (int c = 0; c < 8; ++c) {
    threads.emplace_back([&, c] {
      auto stub = v1::MapService::NewStub(grpc::CreateChannel(f.server->address(),
                                                              grpc::InsecureChannelCredentials()));
      for (int n = 0; !stop && n < 1000; ++n) {
        grpc::ClientContext ctx;
        Authorize(&ctx, f.vehicle_tokens[c]);
        ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
        v1::UploadKeyframesResponse resp;
        const auto req = MakeUpload(c, n % 20);
        auto r2 = req;
        r2.set_upload_id(req.upload_id() + "-" + std::to_string(n));
        if (stub->UploadKeyframes(&ctx, r2, &resp).ok()) {
          std::lock_guard<std::mutex> lock(mu);
          acked[r2.upload_id()] = resp.version();
        }
      }
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  f.server->Kill();  // SIGKILL in the middle of the storm
  stop = true;
  for (auto& t : threads) t.join();
  ASSERT_GT(acked.size(), 5u);

  // The database is intact and every acknowledged upload is present with its version.
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(f.db.c_str(), &db), SQLITE_OK);
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(db, "PRAGMA integrity_check;", -1, &st, nullptr);
    ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
    EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)), "ok");
    sqlite3_finalize(st);
    // None half-merged: every version has its upload row and its tile history rows.
    sqlite3_prepare_v2(db,
                       "SELECT COUNT(*) FROM versions v WHERE NOT EXISTS (SELECT 1 FROM uploads u "
                       "WHERE u.version = v.version AND u.site = v.site) OR v.tiles_changed != "
                       "(SELECT COUNT(*) FROM tile_history h WHERE h.site = v.site AND "
                       "h.version = v.version);",
                       -1, &st, nullptr);
    ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
    EXPECT_EQ(sqlite3_column_int(st, 0), 0);
    sqlite3_finalize(st);
    sqlite3_close(db);
  }
  f.server->Start();
  auto admin = f.server->Admin();
  grpc::ClientContext ctx;
  Authorize(&ctx, f.op);
  v1::ListVersionsRequest lreq;
  lreq.set_site("lot");
  v1::ListVersionsResponse lv;
  ASSERT_TRUE(admin->ListVersions(&ctx, lreq, &lv).ok());
  std::map<std::string, int64_t> stored;
  for (const auto& v : lv.versions()) stored[v.upload_id()] = v.version();
  for (const auto& [id, v] : acked) {
    ASSERT_TRUE(stored.count(id)) << "acknowledged upload lost: " << id;
    EXPECT_EQ(stored[id], v);
  }
  // Versions are dense 1..N: nothing half-committed left a gap.
  int64_t expect = static_cast<int64_t>(lv.versions_size());
  for (const auto& v : lv.versions()) EXPECT_EQ(v.version(), expect--);
  // The server still merges after the restart.
  auto map = f.server->Map();
  grpc::ClientContext uctx;
  Authorize(&uctx, f.vehicle_tokens[0]);
  auto req = MakeUpload(0, 0);
  req.set_upload_id("after-restart");
  v1::UploadKeyframesResponse resp;
  ASSERT_TRUE(map->UploadKeyframes(&uctx, req, &resp).ok());
  EXPECT_EQ(resp.version(), lv.versions_size() + 1);
}

}  // namespace
}  // namespace lessmap::testing
