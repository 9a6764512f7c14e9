// lessmap-admin: operator CLI over gRPC (DESIGN.md sections 13 and 16).
//   lessmap-admin --server HOST:PORT --token T [--json] <command> ...
// Commands: sites, create-site, versions, diff, stats, export, rollback, tile,
//           token create|revoke|list. The token may also come from $LESSMAP_TOKEN.
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "lessmap/v1/admin_service.grpc.pb.h"

namespace {

using nlohmann::json;
namespace v1 = lessmap::v1;

struct Ctx {
  std::string server = "127.0.0.1:50051";
  std::string token;
  std::string ca_cert;
  bool as_json = false;
  double timeout_s = 30.0;
  std::unique_ptr<v1::AdminService::Stub> stub;
};

int Fail(const std::string& msg) {
  std::fprintf(stderr, "lessmap-admin: %s\n", msg.c_str());
  return 1;
}

int RpcFail(const grpc::Status& st) {
  static const char* kNames[] = {"OK", "CANCELLED", "UNKNOWN", "INVALID_ARGUMENT",
                                 "DEADLINE_EXCEEDED", "NOT_FOUND", "ALREADY_EXISTS",
                                 "PERMISSION_DENIED", "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION",
                                 "ABORTED", "OUT_OF_RANGE", "UNIMPLEMENTED", "INTERNAL",
                                 "UNAVAILABLE", "DATA_LOSS", "UNAUTHENTICATED"};
  const int c = static_cast<int>(st.error_code());
  return Fail(std::string(c >= 0 && c <= 16 ? kNames[c] : "ERROR") + ": " + st.error_message());
}

void Prepare(Ctx& c, grpc::ClientContext* ctx) {
  ctx->AddMetadata("authorization", "Bearer " + c.token);
  ctx->set_deadline(std::chrono::system_clock::now() +
                    std::chrono::milliseconds(static_cast<int64_t>(c.timeout_s * 1000)));
}

std::string Time(int64_t ns) {
  const std::time_t t = static_cast<std::time_t>(ns / 1000000000);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%d %H:%M:%S", std::gmtime(&t));
  return buf;
}

json LineJson(const v1::Line& l) {
  return {{"id", l.id()}, {"x0", l.x0()}, {"y0", l.y0()}, {"x1", l.x1()}, {"y1", l.y1()},
          {"class", l.line_class() == v1::LINE_CLASS_YELLOW ? "yellow" : "white"},
          {"log_odds", l.log_odds()}, {"observations", l.observations()},
          {"tentative", l.tentative()}};
}

void PrintLines(const char* what, const google::protobuf::RepeatedPtrField<v1::Line>& lines) {
  for (const auto& l : lines) {
    std::printf("%-8s %10llu  (%9.3f, %9.3f) -> (%9.3f, %9.3f)  %-6s  lo %6.2f  obs %3d%s\n", what,
                static_cast<unsigned long long>(l.id()), l.x0(), l.y0(), l.x1(), l.y1(),
                l.line_class() == v1::LINE_CLASS_YELLOW ? "yellow" : "white", l.log_odds(),
                l.observations(), l.tentative() ? "  tentative" : "");
  }
}

}  // namespace

int main(int argc, char** argv) {
  Ctx c;
  CLI::App app("lessmap-admin: operate a lessmap-server (versions, diff, stats, export, rollback, tokens)");
  app.require_subcommand(1);
  app.add_option("--server", c.server, "server address HOST:PORT");
  app.add_option("--token", c.token, "operator token (default: $LESSMAP_TOKEN)");
  app.add_option("--ca-cert", c.ca_cert, "PEM CA certificate: connect with TLS");
  app.add_option("--timeout", c.timeout_s, "RPC deadline in seconds");
  app.add_flag("--json", c.as_json, "machine-readable JSON output");

  std::string site, out_path, role, vehicle_id, token_id;
  int64_t v1_ = 0, v2_ = 0, version = 0;
  int limit = 20, level = 0, ix = 0, iy = 0;
  double tile_size = 0.0;
  bool tentative = false;
  auto* sites = app.add_subcommand("sites", "list sites (same as stats without a site)");
  auto* create_site = app.add_subcommand("create-site", "create a site");
  create_site->add_option("site", site, "site name")->required();
  create_site->add_option("--tile-size", tile_size, "tile size in metres (default: server's)");
  auto* versions = app.add_subcommand("versions", "list a site's versions, newest first");
  versions->add_option("site", site)->required();
  versions->add_option("--limit", limit, "at most this many (0 = all)");
  auto* diff = app.add_subcommand("diff", "lines added, removed and changed between versions");
  diff->add_option("site", site)->required();
  diff->add_option("from", v1_, "from version")->required();
  diff->add_option("to", v2_, "to version")->required();
  auto* stats = app.add_subcommand("stats", "site statistics");
  stats->add_option("site", site);
  auto* exp = app.add_subcommand("export", "export a site as GeoJSON");
  exp->add_option("site", site)->required();
  exp->add_option("--version", version, "version (default: current)");
  exp->add_option("--out,-o", out_path, "output file (default: stdout)");
  exp->add_flag("--tentative", tentative, "include tentative lines");
  auto* rollback = app.add_subcommand("rollback", "restore a version's content as a new version");
  rollback->add_option("site", site)->required();
  rollback->add_option("version", version)->required();
  auto* tile = app.add_subcommand("tile", "show one tile");
  tile->add_option("site", site)->required();
  tile->add_option("level", level)->required();
  tile->add_option("ix", ix)->required();
  tile->add_option("iy", iy)->required();
  tile->add_option("--version", version, "version (default: current)");
  auto* token = app.add_subcommand("token", "manage tokens");
  token->require_subcommand(1);
  auto* tcreate = token->add_subcommand("create", "create a token (printed once)");
  tcreate->add_option("role", role, "operator or vehicle")->required();
  tcreate->add_option("--vehicle-id", vehicle_id, "vehicle the token is bound to");
  auto* trevoke = token->add_subcommand("revoke", "revoke a token by id");
  trevoke->add_option("token_id", token_id)->required();
  auto* tlist = token->add_subcommand("list", "list tokens");
  CLI11_PARSE(app, argc, argv);

  if (c.token.empty()) {
    if (const char* t = std::getenv("LESSMAP_TOKEN")) c.token = t;
  }
  if (c.token.empty()) return Fail("no token: pass --token or set LESSMAP_TOKEN");
  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
  if (!c.ca_cert.empty()) {
    std::ifstream f(c.ca_cert);
    if (!f) return Fail("cannot read --ca-cert " + c.ca_cert);
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs.assign(std::istreambuf_iterator<char>(f), {});
    creds = grpc::SslCredentials(ssl);
  }
  c.stub = v1::AdminService::NewStub(grpc::CreateChannel(c.server, creds));
  grpc::ClientContext ctx;
  Prepare(c, &ctx);

  if (*sites || *stats) {
    v1::GetStatsRequest req;
    if (*stats) req.set_site(site);
    v1::GetStatsResponse resp;
    auto st = c.stub->GetStats(&ctx, req, &resp);
    if (!st.ok()) return RpcFail(st);
    json j = json::array();
    if (!c.as_json) {
      std::printf("%-16s %8s %6s %8s %10s %10s %8s %10s %7s\n", "SITE", "VERSION", "TILES",
                  "LINES", "PUBLISHED", "LENGTH_M", "BYTES", "BYTES/LINE", "UPLOADS");
    }
    for (const auto& s : resp.sites()) {
      const double per_line = s.published_lines() ? double(s.tile_bytes()) / s.published_lines() : 0.0;
      j.push_back({{"site", s.site()}, {"version", s.version()}, {"tiles", s.tiles()},
                   {"lines", s.lines()}, {"published_lines", s.published_lines()},
                   {"published_length_m", s.published_length_m()}, {"tile_bytes", s.tile_bytes()},
                   {"bytes_per_line", per_line}, {"uploads", s.uploads()},
                   {"tile_size_m", s.tile_size_m()}});
      if (!c.as_json) {
        std::printf("%-16s %8lld %6d %8lld %10lld %10.1f %8lld %10.1f %7lld\n", s.site().c_str(),
                    (long long)s.version(), s.tiles(), (long long)s.lines(),
                    (long long)s.published_lines(), s.published_length_m(),
                    (long long)s.tile_bytes(), per_line, (long long)s.uploads());
      }
    }
    if (c.as_json) std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  if (*create_site) {
    v1::CreateSiteRequest req;
    req.set_site(site);
    req.set_tile_size_m(tile_size);
    v1::CreateSiteResponse resp;
    auto st = c.stub->CreateSite(&ctx, req, &resp);
    if (!st.ok()) return RpcFail(st);
    if (c.as_json) std::printf("%s\n", json({{"site", site}, {"created", true}}).dump().c_str());
    else std::printf("created site %s\n", site.c_str());
    return 0;
  }
  if (*versions) {
    v1::ListVersionsRequest req;
    req.set_site(site);
    req.set_limit(limit);
    v1::ListVersionsResponse resp;
    auto st = c.stub->ListVersions(&ctx, req, &resp);
    if (!st.ok()) return RpcFail(st);
    json j = json::array();
    if (!c.as_json) std::printf("%8s  %-19s  %-8s  %-12s  %-24s  %5s  %s\n", "VERSION", "TIME (UTC)", "KIND", "VEHICLE", "UPLOAD", "TILES", "SUMMARY");
    for (const auto& v : resp.versions()) {
      j.push_back({{"version", v.version()}, {"time_unix_ns", v.time_unix_ns()},
                   {"kind", v.kind()}, {"vehicle_id", v.vehicle_id()},
                   {"upload_id", v.upload_id()}, {"tiles_changed", v.tiles_changed()},
                   {"summary", json::parse(v.summary().empty() ? "{}" : v.summary(), nullptr, false)}});
      if (!c.as_json) {
        std::printf("%8lld  %-19s  %-8s  %-12s  %-24s  %5d  %s\n", (long long)v.version(),
                    Time(v.time_unix_ns()).c_str(), v.kind().c_str(), v.vehicle_id().c_str(),
                    v.upload_id().c_str(), v.tiles_changed(), v.summary().c_str());
      }
    }
    if (c.as_json) std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  if (*diff) {
    v1::DiffRequest req;
    req.set_site(site);
    req.set_from_version(v1_);
    req.set_to_version(v2_);
    v1::DiffResponse resp;
    auto st = c.stub->Diff(&ctx, req, &resp);
    if (!st.ok()) return RpcFail(st);
    if (c.as_json) {
      json j = {{"added", json::array()}, {"removed", json::array()}, {"changed", json::array()}};
      for (const auto& l : resp.added()) j["added"].push_back(LineJson(l));
      for (const auto& l : resp.removed()) j["removed"].push_back(LineJson(l));
      for (const auto& l : resp.changed()) j["changed"].push_back(LineJson(l));
      j["tiles"] = resp.tiles_size();
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf("diff %s v%lld -> v%lld: %d added, %d removed, %d changed in %d tiles\n",
                  site.c_str(), (long long)v1_, (long long)v2_, resp.added_size(),
                  resp.removed_size(), resp.changed_size(), resp.tiles_size());
      PrintLines("added", resp.added());
      PrintLines("removed", resp.removed());
      PrintLines("changed", resp.changed());
    }
    return 0;
  }
  if (*exp) {
    v1::ExportGeoJsonRequest req;
    req.set_site(site);
    req.set_version(version);
    req.set_include_tentative(tentative);
    v1::ExportGeoJsonResponse resp;
    auto st = c.stub->ExportGeoJson(&ctx, req, &resp);
    if (!st.ok()) return RpcFail(st);
    if (out_path.empty()) {
      std::printf("%s\n", resp.geojson().c_str());
    } else {
      std::ofstream f(out_path);
      if (!(f << resp.geojson())) return Fail("cannot write " + out_path);
      std::fprintf(stderr, "wrote %s (%zu bytes)\n", out_path.c_str(), resp.geojson().size());
    }
    return 0;
  }
  if (*rollback) {
    v1::RollbackRequest req;
    req.set_site(site);
    req.set_to_version(version);
    v1::RollbackResponse resp;
    auto st = c.stub->Rollback(&ctx, req, &resp);
    if (!st.ok()) return RpcFail(st);
    if (c.as_json) {
      std::printf("%s\n", json({{"version", resp.version()}, {"tiles_changed", resp.tiles_changed()}}).dump().c_str());
    } else {
      std::printf("rolled %s back to v%lld as new version %lld (%d tiles changed)\n", site.c_str(),
                  (long long)version, (long long)resp.version(), resp.tiles_changed());
    }
    return 0;
  }
  if (*tile) {
    v1::GetTileRequest req;
    req.mutable_key()->set_site(site);
    req.mutable_key()->set_level(level);
    req.mutable_key()->set_ix(ix);
    req.mutable_key()->set_iy(iy);
    req.set_version(version);
    v1::GetTileResponse resp;
    auto st = c.stub->GetTile(&ctx, req, &resp);
    if (!st.ok()) return RpcFail(st);
    if (c.as_json) {
      json j = {{"version", resp.tile().version()}, {"codec_bytes", resp.tile().codec().size()},
                {"lines", json::array()}};
      for (const auto& l : resp.lines()) j["lines"].push_back(LineJson(l));
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf("tile %s/%d/%d/%d version %lld: %d lines, %zu codec bytes\n", site.c_str(), level,
                  ix, iy, (long long)resp.tile().version(), resp.lines_size(),
                  resp.tile().codec().size());
      PrintLines("line", resp.lines());
    }
    return 0;
  }
  if (*tcreate) {
    v1::CreateTokenRequest req;
    req.set_role(role);
    req.set_vehicle_id(vehicle_id);
    v1::CreateTokenResponse resp;
    auto st = c.stub->CreateToken(&ctx, req, &resp);
    if (!st.ok()) return RpcFail(st);
    if (c.as_json) {
      std::printf("%s\n", json({{"token", resp.token()}, {"token_id", resp.info().token_id()},
                                {"role", resp.info().role()}, {"vehicle_id", resp.info().vehicle_id()}}).dump().c_str());
    } else {
      std::printf("%s\n", resp.token().c_str());
      std::fprintf(stderr, "token id %s; store it now, it is not shown again\n",
                   resp.info().token_id().c_str());
    }
    return 0;
  }
  if (*trevoke) {
    v1::RevokeTokenRequest req;
    req.set_token_id(token_id);
    v1::RevokeTokenResponse resp;
    auto st = c.stub->RevokeToken(&ctx, req, &resp);
    if (!st.ok()) return RpcFail(st);
    if (c.as_json) std::printf("%s\n", json({{"revoked", token_id}}).dump().c_str());
    else std::printf("revoked %s\n", token_id.c_str());
    return 0;
  }
  if (*tlist) {
    v1::ListTokensRequest req;
    v1::ListTokensResponse resp;
    auto st = c.stub->ListTokens(&ctx, req, &resp);
    if (!st.ok()) return RpcFail(st);
    json j = json::array();
    if (!c.as_json) std::printf("%-16s  %-8s  %-12s  %-19s  %s\n", "TOKEN_ID", "ROLE", "VEHICLE", "CREATED (UTC)", "STATE");
    for (const auto& t : resp.tokens()) {
      j.push_back({{"token_id", t.token_id()}, {"role", t.role()}, {"vehicle_id", t.vehicle_id()},
                   {"created_unix_ns", t.created_unix_ns()}, {"revoked", t.revoked()}});
      if (!c.as_json) {
        std::printf("%-16s  %-8s  %-12s  %-19s  %s\n", t.token_id().c_str(), t.role().c_str(),
                    t.vehicle_id().c_str(), Time(t.created_unix_ns()).c_str(),
                    t.revoked() ? "revoked" : "active");
      }
    }
    if (c.as_json) std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  return Fail("no command");
}
