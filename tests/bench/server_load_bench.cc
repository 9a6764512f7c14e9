// Server load benchmark (DESIGN.md sections 17 and 19): starts the real lessmap-server on a
// free loopback port with a fresh database, builds a map, then measures
//   1. tile fetches per second and latency percentiles with N concurrent clients
//      (differential fetch: the client knows most tiles, gets the changed ones; and cold
//      fetch: no known tiles, every tile in the radius comes back),
//   2. uploads merged (committed) per second with M concurrent vehicles.
//   server_load_bench [--clients 32] [--seconds 5] [--radius 48] [--uploaders 8]
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>

#include "lessmap/v1/admin_service.grpc.pb.h"
#include "lessmap/v1/map_service.grpc.pb.h"

namespace {

namespace v1 = lessmap::v1;
using Clock = std::chrono::steady_clock;

std::string Run(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  char buf[512];
  size_t n;
  while (p && (n = fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  if (p) pclose(p);
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

// Slot stripes of a lot around (x0, y0): both edges per stripe, an aisle line.
void AddKeyframe(double x0, double y0, v1::UploadKeyframesRequest* req) {
  v1::Keyframe* kf = req->add_keyframes();
  kf->set_x(x0);
  kf->set_y(y0);
  kf->set_valid(true);
  for (int i = 0; i < 8; ++i) {
    for (int side = 0; side < 2; ++side) {
      v1::Line* l = kf->add_lines();
      const double x = 2.5 * i + 0.15 * side - 9.0;
      l->set_x0(x);
      l->set_y0(-2.5);
      l->set_x1(x);
      l->set_y1(2.5);
      l->set_nx(side ? 1 : -1);
      l->set_ny(0);
      l->set_line_class(v1::LINE_CLASS_WHITE);
      l->set_log_odds(8.0);
      l->set_observations(5);
    }
  }
  v1::Line* a = kf->add_lines();
  a->set_x0(-10);
  a->set_y0(4);
  a->set_x1(10);
  a->set_y1(4);
  a->set_nx(0);
  a->set_ny(-1);
  a->set_line_class(v1::LINE_CLASS_WHITE);
  a->set_log_odds(8.0);
}

double Percentile(std::vector<double>& v, double q) {
  if (v.empty()) return 0.0;
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + i, v.end());
  return v[i];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("server_load_bench: tile fetch and upload throughput of lessmap-server on loopback");
  int clients = 32, uploaders = 8, lot_tiles = 10;
  double seconds = 5.0, radius = 48.0;
  std::string bin_dir;
  if (const char* d = std::getenv("LESSMAP_BIN_DIR")) bin_dir = d;
  if (bin_dir.empty()) bin_dir = std::filesystem::canonical("/proc/self/exe").parent_path().string();
  app.add_option("--clients", clients, "concurrent tile-fetch clients");
  app.add_option("--uploaders", uploaders, "concurrent uploading vehicles");
  app.add_option("--seconds", seconds, "duration of each phase");
  app.add_option("--radius", radius, "GetTiles radius in metres");
  app.add_option("--lot-tiles", lot_tiles, "map extent in tiles per side (32 m tiles)");
  app.add_option("--bin-dir", bin_dir, "directory with lessmap-server");
  CLI11_PARSE(app, argc, argv);

  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("lessmap_load_bench_" + std::to_string(getpid()))).string();
  std::filesystem::create_directories(dir);
  const std::string db = dir + "/map.db", server = bin_dir + "/lessmap-server";
  if (!std::filesystem::exists(server)) {
    std::fprintf(stderr, "server_load_bench: %s not found (build lessmap-server or pass --bin-dir)\n",
                 server.c_str());
    return 1;
  }
  Run(server + " --db " + db + " --create-site lot >/dev/null 2>&1");
  const std::string token = Run(server + " --db " + db + " --create-token vehicle --vehicle-id car 2>/dev/null");
  const std::string port_file = dir + "/port";
  const pid_t pid = fork();
  if (pid == 0) {
    freopen("/dev/null", "w", stdout);
    execl(server.c_str(), server.c_str(), "--listen", "127.0.0.1:0", "--db", db.c_str(),
          "--port-file", port_file.c_str(), "--sync", "normal", nullptr);
    _exit(127);
  }
  int port = 0;
  for (int i = 0; i < 500 && port == 0; ++i) {
    std::ifstream f(port_file);
    if (!(f >> port)) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (port == 0) {
    std::fprintf(stderr, "server_load_bench: server did not start\n");
    kill(pid, SIGKILL);
    return 1;
  }
  const std::string addr = "127.0.0.1:" + std::to_string(port);
  auto auth = [&](grpc::ClientContext* c) {
    c->AddMetadata("authorization", "Bearer " + token);
    c->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  };

  // Build the map: two passes over a lot_tiles x lot_tiles grid of 32 m tiles.
  auto stub = v1::MapService::NewStub(grpc::CreateChannel(addr, grpc::InsecureChannelCredentials()));
  int upload_no = 0;
  for (int pass = 0; pass < 2; ++pass) {
    for (int tx = 0; tx < lot_tiles; ++tx) {
      v1::UploadKeyframesRequest req;
      req.set_upload_id("build-" + std::to_string(upload_no++));
      req.set_vehicle_id("car");
      req.set_site("lot");
      for (int ty = 0; ty < lot_tiles; ++ty) AddKeyframe(32.0 * tx + 16, 32.0 * ty + 16, &req);
      grpc::ClientContext ctx;
      auth(&ctx);
      v1::UploadKeyframesResponse resp;
      const grpc::Status st = stub->UploadKeyframes(&ctx, req, &resp);
      if (!st.ok()) {
        std::fprintf(stderr, "server_load_bench: build upload failed: %s\n", st.error_message().c_str());
        kill(pid, SIGKILL);
        return 1;
      }
    }
  }
  // Reference fetch: every tile's version, for the differential phase.
  v1::GetTilesRequest cold;
  cold.set_site("lot");
  cold.set_center_x(16.0 * lot_tiles);
  cold.set_center_y(16.0 * lot_tiles);
  cold.set_radius_m(radius);
  v1::GetTilesResponse ref;
  {
    grpc::ClientContext ctx;
    auth(&ctx);
    stub->GetTiles(&ctx, cold, &ref);
  }
  size_t tile_bytes = 0;
  for (const auto& t : ref.tiles()) tile_bytes += t.codec().size();
  std::printf("map: %d x %d tiles of 32 m; fetch radius %.0f m -> %d tiles, %zu codec bytes\n",
              lot_tiles, lot_tiles, radius, ref.tiles_size(), tile_bytes);
  v1::GetTilesRequest warm = cold;
  for (int i = 0; i < ref.tiles_size(); ++i) {
    auto* k = warm.add_known();
    *k->mutable_key() = ref.tiles(i).key();
    // One tile in four is stale: a typical differential refresh returns a few tiles.
    k->set_version(i % 4 == 0 ? 0 : ref.tiles(i).version());
  }

  auto fetch_phase = [&](const v1::GetTilesRequest& req, const char* name) {
    std::atomic<bool> go{false}, stop{false};
    std::atomic<long> errors{0};
    std::vector<std::vector<double>> lat(clients);
    std::vector<std::thread> threads;
    for (int c = 0; c < clients; ++c) {
      threads.emplace_back([&, c] {
        grpc::ChannelArguments args;
        args.SetInt("grpc.channel_id", c);  // one connection per client
        auto s = v1::MapService::NewStub(
            grpc::CreateCustomChannel(addr, grpc::InsecureChannelCredentials(), args));
        while (!go) std::this_thread::yield();
        while (!stop) {
          grpc::ClientContext ctx;
          auth(&ctx);
          v1::GetTilesResponse resp;
          const auto t0 = Clock::now();
          if (!s->GetTiles(&ctx, req, &resp).ok()) ++errors;
          lat[c].push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        }
      });
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const auto t0 = Clock::now();
    go = true;
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    stop = true;
    const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
    for (auto& t : threads) t.join();
    std::vector<double> all;
    for (auto& l : lat) all.insert(all.end(), l.begin(), l.end());
    std::printf("GetTiles %-12s clients %2d: %8.0f req/s  p50 %.2f ms  p90 %.2f ms  p99 %.2f ms  "
                "max %.2f ms  (%zu requests, %ld errors)\n",
                name, clients, all.size() / elapsed, Percentile(all, 0.5), Percentile(all, 0.9),
                Percentile(all, 0.99), Percentile(all, 1.0), all.size(), errors.load());
  };
  fetch_phase(warm, "differential");
  fetch_phase(cold, "cold");

  // Uploads merged per second.
  {
    std::atomic<bool> stop{false};
    std::atomic<long> ok{0}, errors{0};
    std::vector<double> lat;
    std::mutex mu;
    std::vector<std::thread> threads;
    const auto t0 = Clock::now();
    for (int u = 0; u < uploaders; ++u) {
      threads.emplace_back([&, u] {
        auto s = v1::MapService::NewStub(grpc::CreateChannel(addr, grpc::InsecureChannelCredentials()));
        for (int n = 0; !stop; ++n) {
          v1::UploadKeyframesRequest req;
          req.set_upload_id("load-" + std::to_string(u) + "-" + std::to_string(n));
          req.set_vehicle_id("car");
          req.set_site("lot");
          // One keyframe of a vehicle passing through the lot (re-observes mapped lines).
          AddKeyframe(32.0 * ((u + n) % lot_tiles) + 16, 32.0 * (n % lot_tiles) + 16, &req);
          grpc::ClientContext ctx;
          auth(&ctx);
          v1::UploadKeyframesResponse resp;
          const auto a = Clock::now();
          if (s->UploadKeyframes(&ctx, req, &resp).ok()) ++ok; else ++errors;
          std::lock_guard<std::mutex> lock(mu);
          lat.push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
        }
      });
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    stop = true;
    for (auto& t : threads) t.join();
    const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
    std::printf("UploadKeyframes uploaders %d: %.1f uploads merged/s (1 keyframe, 17 lines each)  "
                "p50 %.1f ms  p99 %.1f ms  (%ld ok, %ld errors; sqlite synchronous=normal)\n",
                uploaders, ok / elapsed, Percentile(lat, 0.5), Percentile(lat, 0.99), ok.load(),
                errors.load());
  }
  kill(pid, SIGTERM);
  int status;
  waitpid(pid, &status, 0);
  std::filesystem::remove_all(dir);
  return 0;
}
