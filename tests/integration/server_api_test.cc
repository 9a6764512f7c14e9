// End-to-end tests of lessmap-server over gRPC on loopback: differential tile fetch,
// idempotent uploads, versions, diff, rollback, the evolving map, auth and validation.
#include <map>
#include <set>

#include "common/map/tile_codec.h"
#include "tests/integration/server_test_util.h"

namespace lessmap::testing {
namespace {

class ServerApiTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = TempDir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    db_ = dir_ + "/map.db";
    operator_ = MakeToken(db_, "operator");
    car1_ = MakeToken(db_, "vehicle", "car-1");
    server_ = std::make_unique<ServerProcess>(db_);
    server_->Start();
    map_ = server_->Map();
    admin_ = server_->Admin();
    grpc::ClientContext ctx;
    Authorize(&ctx, operator_);
    v1::CreateSiteRequest req;
    req.set_site("lot");
    req.set_tile_size_m(16.0);
    v1::CreateSiteResponse resp;
    ASSERT_TRUE(admin_->CreateSite(&ctx, req, &resp).ok());
  }
  void TearDown() override {
    server_.reset();
    std::filesystem::remove_all(dir_);
  }

  grpc::Status Upload(const std::string& id, const SyntheticLot& lot, const SE2& pose,
                      v1::UploadKeyframesResponse* resp, const std::string& token = "",
                      const std::string& vehicle = "car-1") {
    v1::UploadKeyframesRequest req;
    req.set_upload_id(id);
    req.set_vehicle_id(vehicle);
    req.set_site("lot");
    AddKeyframe(lot, pose, &req);
    grpc::ClientContext ctx;
    Authorize(&ctx, token.empty() ? car1_ : token);
    return map_->UploadKeyframes(&ctx, req, resp);
  }
  v1::GetTilesResponse Fetch(const std::map<std::tuple<int, int>, int64_t>& known,
                             double radius = 100.0) {
    v1::GetTilesRequest req;
    req.set_site("lot");
    req.set_center_x(10);
    req.set_center_y(5);
    req.set_radius_m(radius);
    for (const auto& [k, v] : known) {
      auto* kt = req.add_known();
      kt->mutable_key()->set_site("lot");
      kt->mutable_key()->set_ix(std::get<0>(k));
      kt->mutable_key()->set_iy(std::get<1>(k));
      kt->set_version(v);
    }
    grpc::ClientContext ctx;
    Authorize(&ctx, car1_);
    v1::GetTilesResponse resp;
    const grpc::Status st = map_->GetTiles(&ctx, req, &resp);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return resp;
  }
  static std::map<std::tuple<int, int>, int64_t> Known(const v1::GetTilesResponse& r) {
    std::map<std::tuple<int, int>, int64_t> k;
    for (const auto& t : r.tiles()) k[{t.key().ix(), t.key().iy()}] = t.version();
    return k;
  }
  grpc::Status Admin(const std::function<grpc::Status(grpc::ClientContext*)>& call,
                     const std::string& token = "") {
    grpc::ClientContext ctx;
    Authorize(&ctx, token.empty() ? operator_ : token);
    return call(&ctx);
  }

  std::string dir_, db_, operator_, car1_;
  std::unique_ptr<ServerProcess> server_;
  std::unique_ptr<v1::MapService::Stub> map_;
  std::unique_ptr<v1::AdminService::Stub> admin_;
};

TEST_F(ServerApiTest, DifferentialGetTiles) {
  const SyntheticLot lot = SyntheticLot::Make(2.0, 1.0, 10);  // spans tiles ix 0..1
  v1::UploadKeyframesResponse r1, r2, r3;
  ASSERT_TRUE(Upload("u1", lot, SE2(5, 2, 0.1), &r1).ok());
  EXPECT_EQ(r1.changed_size(), 0);  // tentative lines only: nothing served yet
  EXPECT_EQ(Fetch({}).tiles_size(), 0);
  ASSERT_TRUE(Upload("u2", lot, SE2(12, 3, -0.1), &r2).ok());
  ASSERT_GE(r2.changed_size(), 2);
  const v1::GetTilesResponse all = Fetch({});
  ASSERT_EQ(all.tiles_size(), r2.changed_size());
  size_t lines = 0;
  for (const auto& t : all.tiles()) {
    auto tile = DecodeTile(t.codec());
    ASSERT_TRUE(tile.ok()) << tile.status();
    lines += tile->lines.size();
    for (const auto& l : tile->lines) EXPECT_FALSE(l.tentative);
  }
  EXPECT_GE(lines, lot.lines.size());
  // A client that knows every tile's version gets nothing.
  auto known = Known(all);
  const auto none = Fetch(known);
  EXPECT_EQ(none.tiles_size(), 0);
  EXPECT_EQ(none.drop_size(), 0);
  // A new marking far from the first tiles changes exactly its tile(s).
  SyntheticLot extra;
  extra.lines.push_back({{40.0, 3.0}, {44.0, 3.0}, {0, 1}});
  ASSERT_TRUE(Upload("u3", extra, SE2(40, 2, 0), &r3).ok());
  ASSERT_TRUE(Upload("u4", extra, SE2(41, 2, 0), &r3).ok());
  ASSERT_EQ(r3.changed_size(), 1);
  const auto diff = Fetch(known);
  ASSERT_EQ(diff.tiles_size(), 1);
  EXPECT_EQ(diff.tiles(0).key().ix(), 2);
  EXPECT_EQ(diff.tiles(0).version(), r3.version());
  // A stale version is refreshed; an unknown/out-of-range key is dropped.
  known[{0, 0}] = 1;
  known[{50, 50}] = 3;
  const auto stale = Fetch(known);
  std::set<int> ix;
  for (const auto& t : stale.tiles()) ix.insert(t.key().ix());
  EXPECT_EQ(ix, (std::set<int>{0, 2}));
  ASSERT_EQ(stale.drop_size(), 1);
  EXPECT_EQ(stale.drop(0).ix(), 50);
}

TEST_F(ServerApiTest, SameUploadTwiceIsOneVersion) {
  const SyntheticLot lot = SyntheticLot::Make(2.0, 1.0, 4);
  v1::UploadKeyframesResponse a, b;
  ASSERT_TRUE(Upload("same", lot, SE2(5, 2, 0), &a).ok());
  ASSERT_TRUE(Upload("same", lot, SE2(5, 2, 0), &b).ok());
  EXPECT_FALSE(a.duplicate());
  EXPECT_TRUE(b.duplicate());
  EXPECT_EQ(a.version(), b.version());
  EXPECT_EQ(a.lines_added(), b.lines_added());
  v1::ListVersionsRequest req;
  req.set_site("lot");
  v1::ListVersionsResponse resp;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->ListVersions(c, req, &resp); }).ok());
  ASSERT_EQ(resp.versions_size(), 1);
  EXPECT_EQ(resp.versions(0).upload_id(), "same");
}

TEST_F(ServerApiTest, EvolvingMapDiffAndRollback) {
  SyntheticLot lot = SyntheticLot::Make(2.0, 1.0, 4);
  v1::UploadKeyframesResponse r;
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(Upload("a" + std::to_string(i), lot, SE2(5, 2, 0), &r).ok());
  const int64_t full_version = r.version();
  const auto removed_line = lot.lines[2];
  lot.lines.erase(lot.lines.begin() + 2);  // repainted
  int passes = 0;
  int removed = 0;
  while (removed == 0 && passes < 5) {
    ASSERT_TRUE(Upload("b" + std::to_string(passes), lot, SE2(5, 2, 0), &r).ok());
    removed += r.lines_removed();
    ++passes;
  }
  EXPECT_LE(passes, 3);
  EXPECT_EQ(removed, 1);
  const int64_t after_removal = r.version();

  v1::DiffRequest dreq;
  dreq.set_site("lot");
  dreq.set_from_version(full_version);
  dreq.set_to_version(after_removal);
  v1::DiffResponse diff;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->Diff(c, dreq, &diff); }).ok());
  ASSERT_EQ(diff.removed_size(), 1);
  EXPECT_NEAR(diff.removed(0).x0(), removed_line.p0.x(), 0.01);
  EXPECT_EQ(diff.added_size(), 0);
  EXPECT_GT(diff.changed_size(), 0);  // survivors gained votes / were stamped
  dreq.set_from_version(0);
  dreq.set_to_version(1);
  v1::DiffResponse first;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->Diff(c, dreq, &first); }).ok());
  EXPECT_EQ(first.added_size(), static_cast<int>(lot.lines.size()) + 1);

  // Rollback restores the content of full_version as a NEW version.
  v1::RollbackRequest rb;
  rb.set_site("lot");
  rb.set_to_version(full_version);
  v1::RollbackResponse rbr;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->Rollback(c, rb, &rbr); }).ok());
  EXPECT_EQ(rbr.version(), after_removal + 1);
  EXPECT_GT(rbr.tiles_changed(), 0);
  dreq.set_from_version(full_version);
  dreq.set_to_version(rbr.version());
  v1::DiffResponse same;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->Diff(c, dreq, &same); }).ok());
  EXPECT_EQ(same.added_size() + same.removed_size() + same.changed_size(), 0);
  // And it is served: the removed line is back.
  const auto tiles = Fetch({});
  bool found = false;
  for (const auto& t : tiles.tiles()) {
    const auto tile = DecodeTile(t.codec());
    ASSERT_TRUE(tile.ok());
    for (const auto& l : tile->lines) {
      found |= (l.p0 - removed_line.p0).norm() < 0.01 || (l.p1 - removed_line.p0).norm() < 0.01;
    }
  }
  EXPECT_TRUE(found);
  v1::ListVersionsRequest lreq;
  lreq.set_site("lot");
  lreq.set_limit(1);
  v1::ListVersionsResponse lv;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->ListVersions(c, lreq, &lv); }).ok());
  ASSERT_EQ(lv.versions_size(), 1);
  EXPECT_EQ(lv.versions(0).kind(), "rollback");
  // GetTile at an old version, stats and export.
  v1::GetTileRequest gt;
  gt.mutable_key()->set_site("lot");
  gt.set_version(1);
  v1::GetTileResponse gtr;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->GetTile(c, gt, &gtr); }).ok());
  for (const auto& l : gtr.lines()) EXPECT_TRUE(l.tentative());
  v1::GetStatsRequest sreq;
  sreq.set_site("lot");
  v1::GetStatsResponse stats;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->GetStats(c, sreq, &stats); }).ok());
  ASSERT_EQ(stats.sites_size(), 1);
  EXPECT_EQ(stats.sites(0).version(), rbr.version());
  EXPECT_EQ(stats.sites(0).published_lines(), stats.sites(0).lines());
  v1::ExportGeoJsonRequest ereq;
  ereq.set_site("lot");
  v1::ExportGeoJsonResponse eresp;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->ExportGeoJson(c, ereq, &eresp); }).ok());
  EXPECT_NE(eresp.geojson().find("LineString"), std::string::npos);
}

TEST_F(ServerApiTest, Authentication) {
  const SyntheticLot lot = SyntheticLot::Make(2.0, 1.0, 2);
  v1::UploadKeyframesResponse r;
  v1::GetTilesRequest gt;
  gt.set_site("lot");
  gt.set_radius_m(10);
  v1::GetTilesResponse gtr;
  {
    grpc::ClientContext ctx;  // no token
    EXPECT_EQ(map_->GetTiles(&ctx, gt, &gtr).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext ctx;
    Authorize(&ctx, "lmt_not-a-real-token");
    EXPECT_EQ(map_->GetTiles(&ctx, gt, &gtr).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  EXPECT_EQ(Upload("x1", lot, SE2(), &r, car1_, "car-2").error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
  v1::ListTokensRequest lt;
  v1::ListTokensResponse ltr;
  EXPECT_EQ(Admin([&](auto* c) { return admin_->ListTokens(c, lt, &ltr); }, car1_).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
  // Operator creates a vehicle token, it works, then is revoked and stops working.
  v1::CreateTokenRequest ct;
  ct.set_role("vehicle");
  ct.set_vehicle_id("car-9");
  v1::CreateTokenResponse ctr;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->CreateToken(c, ct, &ctr); }).ok());
  EXPECT_TRUE(Upload("x2", lot, SE2(), &r, ctr.token(), "car-9").ok());
  v1::RevokeTokenRequest rv;
  rv.set_token_id(ctr.info().token_id());
  v1::RevokeTokenResponse rvr;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->RevokeToken(c, rv, &rvr); }).ok());
  EXPECT_EQ(Upload("x3", lot, SE2(), &r, ctr.token(), "car-9").error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->ListTokens(c, lt, &ltr); }).ok());
  EXPECT_EQ(ltr.tokens_size(), 3);
  ct.set_role("king");
  EXPECT_EQ(Admin([&](auto* c) { return admin_->CreateToken(c, ct, &ctr); }).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(ServerApiTest, ValidationRejectsAndChangesNothing) {
  const SyntheticLot lot = SyntheticLot::Make(2.0, 1.0, 2);
  auto expect = [&](v1::UploadKeyframesRequest req, grpc::StatusCode code, const std::string& field) {
    grpc::ClientContext ctx;
    Authorize(&ctx, car1_);
    v1::UploadKeyframesResponse resp;
    const grpc::Status st = map_->UploadKeyframes(&ctx, req, &resp);
    EXPECT_EQ(st.error_code(), code) << st.error_message();
    EXPECT_NE(st.error_message().find(field), std::string::npos) << st.error_message();
  };
  v1::UploadKeyframesRequest good;
  good.set_upload_id("v1");
  good.set_vehicle_id("car-1");
  good.set_site("lot");
  AddKeyframe(lot, SE2(1, 1, 0), &good);
  auto bad = good;
  bad.mutable_keyframes(0)->mutable_lines(1)->set_x0(std::nan(""));
  expect(bad, grpc::StatusCode::INVALID_ARGUMENT, "keyframes[0].lines[1].x0");
  bad = good;
  bad.mutable_keyframes(0)->set_y(1e12);
  expect(bad, grpc::StatusCode::INVALID_ARGUMENT, "keyframes[0].y");
  bad = good;
  bad.mutable_keyframes(0)->mutable_observed()->set_bits("x");
  expect(bad, grpc::StatusCode::INVALID_ARGUMENT, "keyframes[0].observed.bits");
  bad = good;
  bad.mutable_keyframes(0)->clear_covariance();
  for (double v : {-1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-4}) bad.mutable_keyframes(0)->add_covariance(v);
  expect(bad, grpc::StatusCode::INVALID_ARGUMENT, "keyframes[0].covariance must be symmetric positive definite");
  bad = good;
  for (int i = 0; i < 300; ++i) *bad.add_keyframes() = good.keyframes(0);
  expect(bad, grpc::StatusCode::RESOURCE_EXHAUSTED, "keyframes");
  bad = good;
  for (int i = 0; i < 5000; ++i) *bad.mutable_keyframes(0)->add_lines() = good.keyframes(0).lines(0);
  expect(bad, grpc::StatusCode::RESOURCE_EXHAUSTED, "keyframes[0].lines");
  bad = good;
  bad.set_site("nowhere");
  expect(bad, grpc::StatusCode::NOT_FOUND, "nowhere");
  bad = good;
  bad.set_upload_id("");
  expect(bad, grpc::StatusCode::INVALID_ARGUMENT, "upload_id");
  // Oversize message: beyond the server's receive limit.
  bad = good;
  bad.mutable_keyframes(0)->mutable_observed()->set_bits(std::string(20 << 20, 'x'));
  {
    grpc::ClientContext ctx;
    Authorize(&ctx, car1_);
    v1::UploadKeyframesResponse resp;
    EXPECT_EQ(map_->UploadKeyframes(&ctx, bad, &resp).error_code(),
              grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  v1::GetTilesRequest gt;
  gt.set_site("lot");
  gt.set_radius_m(-1);
  v1::GetTilesResponse gtr;
  {
    grpc::ClientContext ctx;
    Authorize(&ctx, car1_);
    const auto st = map_->GetTiles(&ctx, gt, &gtr);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(st.error_message().find("radius_m"), std::string::npos);
  }
  // Nothing changed.
  v1::GetStatsRequest sreq;
  sreq.set_site("lot");
  v1::GetStatsResponse stats;
  ASSERT_TRUE(Admin([&](auto* c) { return admin_->GetStats(c, sreq, &stats); }).ok());
  EXPECT_EQ(stats.sites(0).version(), 0);
  EXPECT_EQ(stats.sites(0).uploads(), 0);
}

}  // namespace
}  // namespace lessmap::testing
