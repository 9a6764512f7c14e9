// lessmap-admin against the real server: tables, --json, errors as one line + non-zero exit.
#include <nlohmann/json.hpp>

#include "tests/integration/server_test_util.h"

namespace lessmap::testing {
namespace {

TEST(ServerAdminCliTest, CommandsTablesJsonAndErrors) {
  const std::string dir = TempDir("admin_cli");
  const std::string db = dir + "/map.db";
  const std::string op = MakeToken(db, "operator");
  const std::string car = MakeToken(db, "vehicle", "car-1");
  ServerProcess server(db);
  server.Start();
  const std::string admin = BinDir() + "/lessmap-admin --server " + server.address() + " --token " + op;
  auto run = [&](const std::string& args) { return RunCommand(admin + " " + args + " 2>&1"); };

  EXPECT_EQ(run("create-site lot --tile-size 16").first, 0);
  // Two uploads so lines are published.
  auto map = server.Map();
  for (int i = 0; i < 2; ++i) {
    v1::UploadKeyframesRequest req;
    req.set_upload_id("u" + std::to_string(i));
    req.set_vehicle_id("car-1");
    req.set_site("lot");
    AddKeyframe(SyntheticLot::Make(2, 1, 4), SE2(3, 2, 0.1 * i), &req);
    grpc::ClientContext ctx;
    Authorize(&ctx, car);
    v1::UploadKeyframesResponse resp;
    ASSERT_TRUE(map->UploadKeyframes(&ctx, req, &resp).ok());
  }
  auto [rc, out] = run("versions lot");
  EXPECT_EQ(rc, 0);
  EXPECT_NE(out.find("VERSION"), std::string::npos);
  EXPECT_NE(out.find("car-1"), std::string::npos);
  std::tie(rc, out) = run("--json stats lot");
  ASSERT_EQ(rc, 0) << out;
  const auto stats = nlohmann::json::parse(out);
  EXPECT_EQ(stats[0]["version"], 2);
  EXPECT_EQ(stats[0]["published_lines"], 9);
  std::tie(rc, out) = run("--json diff lot 0 2");
  ASSERT_EQ(rc, 0) << out;
  EXPECT_EQ(nlohmann::json::parse(out)["added"].size(), 9u);
  std::tie(rc, out) = run("export lot -o " + dir + "/lot.geojson");
  EXPECT_EQ(rc, 0) << out;
  EXPECT_TRUE(std::filesystem::file_size(dir + "/lot.geojson") > 100);
  std::tie(rc, out) = run("rollback lot 1");
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("new version 3"), std::string::npos) << out;
  std::tie(rc, out) = run("tile lot 0 0 0 --version 2");
  EXPECT_EQ(rc, 0) << out;
  std::tie(rc, out) = run("--json token create vehicle --vehicle-id car-7");
  ASSERT_EQ(rc, 0) << out;
  const std::string id = nlohmann::json::parse(out)["token_id"];
  EXPECT_EQ(run("token revoke " + id).first, 0);
  std::tie(rc, out) = run("token list");
  EXPECT_NE(out.find("revoked"), std::string::npos);

  // Errors: one line, non-zero exit.
  for (const char* bad : {"versions nowhere", "diff lot 0 99", "rollback lot -4",
                                 "token create king"}) {
    std::tie(rc, out) = run(std::string(bad));
    EXPECT_NE(rc, 0) << bad;
    EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << bad << ": " << out;
    EXPECT_EQ(out.rfind("lessmap-admin: ", 0), 0u) << out;
  }
  std::tie(rc, out) = RunCommand(BinDir() + "/lessmap-admin --server " + server.address() +
                                 " --token " + car + " stats 2>&1");
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("PERMISSION_DENIED"), std::string::npos);
  server.Stop();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace lessmap::testing
