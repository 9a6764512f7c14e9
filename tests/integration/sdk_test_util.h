// Helpers for SDK-against-server tests: a fixed free loopback port (so a restarted server
// is reachable at the same address), a server with a site and tokens, and the synthetic lot
// of server_test_util.h as MapKeyframe uploads.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include "common/map/keyframe.h"
#include "tests/integration/server_test_util.h"

namespace lessmap::testing {

inline int FreeLoopbackPort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof(a);
  int port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0) {
    port = ntohs(a.sin_port);
  }
  ::close(fd);
  return port;
}

// A server on a fixed port with site "lot" (16 m tiles), an operator and a car-1 token.
struct SdkServer {
  std::string dir, db, operator_token, car_token, address;
  std::unique_ptr<ServerProcess> server;

  void Start(const std::string& name) {
    dir = TempDir(name);
    db = dir + "/map.db";
    operator_token = MakeToken(db, "operator");
    car_token = MakeToken(db, "vehicle", "car-1");
    address = "127.0.0.1:" + std::to_string(FreeLoopbackPort());
    server = std::make_unique<ServerProcess>(db);
    server->set_listen(address);
    server->Start();
    auto admin = server->Admin();
    grpc::ClientContext ctx;
    Authorize(&ctx, operator_token);
    v1::CreateSiteRequest req;
    req.set_site("lot");
    req.set_tile_size_m(16.0);
    v1::CreateSiteResponse resp;
    ASSERT_TRUE(admin->CreateSite(&ctx, req, &resp).ok());
  }
  ~SdkServer() {
    server.reset();
    if (!dir.empty()) std::filesystem::remove_all(dir);
  }
  v1::GetStatsResponse::SiteStats Stats() const {
    auto admin = server->Admin();
    grpc::ClientContext ctx;
    Authorize(&ctx, operator_token);
    v1::GetStatsRequest req;
    req.set_site("lot");
    v1::GetStatsResponse resp;
    EXPECT_TRUE(admin->GetStats(&ctx, req, &resp).ok());
    return resp.sites_size() ? resp.sites(0) : v1::GetStatsResponse::SiteStats();
  }
  std::vector<v1::VersionInfo> Versions() const {
    auto admin = server->Admin();
    grpc::ClientContext ctx;
    Authorize(&ctx, operator_token);
    v1::ListVersionsRequest req;
    req.set_site("lot");
    v1::ListVersionsResponse resp;
    EXPECT_TRUE(admin->ListVersions(&ctx, req, &resp).ok());
    return {resp.versions().begin(), resp.versions().end()};
  }
  // Uploads `lot` seen from `pose` with the raw stub (as another vehicle would).
  v1::UploadKeyframesResponse Upload(const std::string& id, const SyntheticLot& lot, const SE2& pose) {
    v1::UploadKeyframesRequest req;
    req.set_upload_id(id);
    req.set_vehicle_id("car-1");
    req.set_site("lot");
    AddKeyframe(lot, pose, &req);
    grpc::ClientContext ctx;
    Authorize(&ctx, car_token);
    v1::UploadKeyframesResponse resp;
    const grpc::Status st = server->Map()->UploadKeyframes(&ctx, req, &resp);
    EXPECT_TRUE(st.ok()) << st.error_message();
    return resp;
  }
};

// The synthetic lot as one MapKeyframe seen from `world_from_kf` (domain types, as the
// SDK's local mapper produces them).
inline MapKeyframe LotKeyframe(const SyntheticLot& lot, const SE2& world_from_kf, uint64_t id) {
  MapKeyframe kf;
  kf.id = id;
  kf.timestamp_ns = static_cast<int64_t>(id) * 100'000'000;
  kf.world_from_keyframe = world_from_kf;
  const SE2 kf_from_world = world_from_kf.inverse();
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (const auto& l : lot.lines) {
    KeyframeLine kl;
    kl.line.p0 = kf_from_world * l.p0;
    kl.line.p1 = kf_from_world * l.p1;
    kl.line.normal = kf_from_world.Rotate(l.n);
    kl.line.label = Label::kWhitePaint;
    kl.log_odds = 5 * LogOdds(0.85);
    kl.observations = 5;
    kf.lines.push_back(kl);
    lo = lo.cwiseMin(l.p0.cwiseMin(l.p1));
    hi = hi.cwiseMax(l.p0.cwiseMax(l.p1));
  }
  kf.observed = ObservedMask::Covering(lo - Eigen::Vector2d(1, 1), hi + Eigen::Vector2d(1, 1), 0.5);
  for (int r = 0; r < kf.observed.height; ++r)
    for (int c = 0; c < kf.observed.width; ++c) kf.observed.Set(c, r, true);
  return kf;
}

}  // namespace lessmap::testing
