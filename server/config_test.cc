// The server's YAML configuration: a good file loads over the defaults; a bad value, a bad
// type or an unknown key is a named InvalidArgument error, never a crash.
#include "server/config.h"

#include <cstdio>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

namespace lessmap::server {
namespace {

std::string Write(const std::string& name, const std::string& text) {
  const std::string path = testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

absl::Status Load(const std::string& text, ServerConfig* c = nullptr) {
  ServerConfig local;
  return LoadServerConfig(Write("server_config_test.yaml", text), c ? c : &local);
}

TEST(ServerConfig, GoodFileLoadsOverTheDefaults) {
  ServerConfig c;
  ASSERT_TRUE(Load("listen: 0.0.0.0:6000\ndb: /tmp/x.db\ntile_size_m: 16\n"
                   "sites:\n  - {name: lot-a, tile_size_m: 32}\n"
                   "limits: {max_radius_m: 200, rate_limit_rps: 50}\n"
                   "merge: {miss_log_odds: 2.5, min_observed_fraction: 0.6, min_observed_length_m: 6}\n",
                   &c)
                  .ok());
  EXPECT_EQ(c.listen, "0.0.0.0:6000");
  EXPECT_EQ(c.tile_size_m, 16.0);
  ASSERT_EQ(c.sites.size(), 1u);
  EXPECT_EQ(c.sites[0].tile_size_m, 32.0);
  EXPECT_EQ(c.limits.max_radius_m, 200.0);
  EXPECT_EQ(c.merge.miss_log_odds, 2.5);
  EXPECT_EQ(c.merge.min_observed_length_m, 6.0);
  EXPECT_EQ(c.limits.max_upload_queue, ServerLimits{}.max_upload_queue) << "unset keys keep their default";
  EXPECT_TRUE(Load("").ok()) << "an empty file is the defaults";
}

TEST(ServerConfig, BadValuesAreNamed) {
  const std::pair<const char*, const char*> cases[] = {
      {"tile_size_m: -4\n", "tile_size_m"},
      {"listen: nowhere\n", "listen"},
      {"sites:\n  - {name: '', tile_size_m: 32}\n", "name"},
      {"sites:\n  - {name: a, tile_size_m: 0}\n", "tile_size_m"},
      {"limits: {max_keyframes_per_upload: 0}\n", "max_keyframes_per_upload"},
      {"limits: {max_radius_m: -1}\n", "max_radius_m"},
      {"limits: {rate_limit_rps: -2}\n", "rate_limit_rps"},
      {"merge: {miss_log_odds: 0}\n", "miss_log_odds"},
      {"merge: {min_observed_fraction: 1.5}\n", "min_observed_fraction"},
      {"merge: {min_observed_length_m: -1}\n", "min_observed_length_m"},
      {"merge: {registration_max_chi2: 0}\n", "registration_max_chi2"},
      {"merge: {geometry_memory_uploads: 0}\n", "geometry_memory_uploads"},
      {"merge: {publish_log_odds: 9}\n", "publish_log_odds"},
      {"merge: {typo_key: 1}\n", "typo_key"},
      {"limits: {max_radius_m: far}\n", "server_config_test.yaml"},
  };
  for (const auto& [text, name] : cases) {
    const absl::Status st = Load(text);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << text;
    EXPECT_NE(std::string(st.message()).find(name), std::string::npos) << text << " -> " << st.message();
  }
}

}  // namespace
}  // namespace lessmap::server
