// lessmap-server: the fleet map server (DESIGN.md sections 13 and 16).
//   lessmap-server --listen HOST:PORT --db FILE [--config FILE]      serve
//   lessmap-server --db FILE --create-token operator|vehicle [--vehicle-id ID]
//   lessmap-server --db FILE --create-site NAME [--tile-size M]
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>

#include "server/config.h"
#include "server/service/auth.h"
#include "server/service/grpc_services.h"
#include "server/service/map_core.h"
#include "server/store/tile_store.h"

namespace {

int Fail(const std::string& message) {
  std::fprintf(stderr, "lessmap-server: %s\n", message.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace lessmap::server;
  CLI::App app("lessmap-server: stores, merges, versions and serves LESS-Map tiles");
  std::string config_path, listen, db, create_token, vehicle_id, create_site, port_file;
  std::string tls_cert, tls_key, sync;
  double tile_size = 0.0, rate_limit = -1.0;
  app.add_option("--config", config_path, "YAML configuration file")->check(CLI::ExistingFile);
  app.add_option("--listen", listen, "HOST:PORT to serve on (port 0 = any free port)");
  app.add_option("--db", db, "SQLite database file (created when missing)");
  app.add_option("--tile-size", tile_size, "tile size in metres for new sites");
  app.add_option("--tls-cert", tls_cert, "PEM certificate chain (enables TLS)");
  app.add_option("--tls-key", tls_key, "PEM private key");
  app.add_option("--sync", sync, "SQLite synchronous mode: full (default) or normal");
  app.add_option("--rate-limit", rate_limit, "requests/s per token (0 = unlimited)");
  app.add_option("--port-file", port_file, "write the bound port to this file once serving");
  app.add_option("--create-token", create_token, "create a token (operator|vehicle), print it, exit");
  app.add_option("--vehicle-id", vehicle_id, "vehicle id a vehicle token is bound to");
  app.add_option("--create-site", create_site, "create a site and exit");
  CLI11_PARSE(app, argc, argv);

  ServerConfig config;
  if (!config_path.empty()) {
    absl::Status st = LoadServerConfig(config_path, &config);
    if (!st.ok()) return Fail(std::string(st.message()));
  }
  if (!listen.empty()) config.listen = listen;
  if (!db.empty()) config.db = db;
  if (tile_size > 0.0) config.tile_size_m = tile_size;
  if (!tls_cert.empty()) config.tls_cert = tls_cert;
  if (!tls_key.empty()) config.tls_key = tls_key;
  if (!sync.empty()) config.sqlite_synchronous = sync;
  if (rate_limit >= 0.0) config.limits.rate_limit_rps = rate_limit;
  if (config.tls_cert.empty() != config.tls_key.empty()) {
    return Fail("TLS needs both --tls-cert and --tls-key");
  }

  SqliteOptions sqlite;
  sqlite.synchronous = config.sqlite_synchronous;
  auto store = OpenSqliteTileStore(config.db, sqlite);
  if (!store.ok()) return Fail(std::string(store.status().message()));

  if (!create_token.empty()) {
    auto t = CreateToken(store->get(), create_token, vehicle_id);
    if (!t.ok()) return Fail(std::string(t.status().message()));
    std::printf("%s\n", t->token.c_str());
    std::fprintf(stderr, "token id %s (role %s%s%s); store it now, it is not shown again\n",
                 t->record.token_id.c_str(), t->record.role.c_str(),
                 t->record.vehicle_id.empty() ? "" : ", vehicle ", t->record.vehicle_id.c_str());
    return 0;
  }
  if (!create_site.empty()) {
    absl::Status st = (*store)->CreateSite(create_site, config.tile_size_m);
    if (!st.ok()) return Fail(std::string(st.message()));
    std::printf("created site %s (tile size %.1f m)\n", create_site.c_str(), config.tile_size_m);
    return 0;
  }

  // Signals are taken synchronously by the main thread (blocked before any thread starts).
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  auto core_owner = std::make_unique<MapCore>(std::move(*store), config);
  MapCore& core = *core_owner;
  absl::Status st = core.Start();
  if (!st.ok()) return Fail(std::string(st.message()));
  auto server = StartGrpcServer(&core, config);
  if (!server.ok()) return Fail(std::string(server.status().message()));
  const std::string host = config.listen.substr(0, config.listen.rfind(':'));
  std::printf("lessmap-server listening on %s:%d (db %s)\n", host.c_str(), (*server)->port(),
              config.db.c_str());
  std::fflush(stdout);
  if (!port_file.empty()) {
    const std::string tmp = port_file + ".tmp";
    std::ofstream(tmp) << (*server)->port() << "\n";
    std::rename(tmp.c_str(), port_file.c_str());
  }
  int sig = 0;
  sigwait(&signals, &sig);
  std::fprintf(stderr, "lessmap-server: signal %d, shutting down\n", sig);
  // Finish queued uploads first (new ones get UNAVAILABLE), then stop gRPC.
  core.Stop();
  (*server)->Shutdown();
  (*server)->Wait();
  server->reset();
  core_owner.reset();  // closes the database
  // Skip gRPC's static teardown (it can block for a second); everything is committed.
  std::fflush(nullptr);
  std::_Exit(0);
}
