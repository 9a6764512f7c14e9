// Helpers for multi-process server tests: start the real lessmap-server binary on a free
// loopback port, talk to it with the generated stubs, build synthetic uploads.
// Binary location: $LESSMAP_BIN_DIR (set by lessmap_test), else the build's bin/.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "common/fusion/log_odds.h"
#include "common/geometry/se2.h"
#include "lessmap/v1/admin_service.grpc.pb.h"
#include "lessmap/v1/map_service.grpc.pb.h"

namespace lessmap::testing {

inline std::string BinDir() {
  if (const char* d = std::getenv("LESSMAP_BIN_DIR")) return d;
  return (std::filesystem::canonical("/proc/self/exe").parent_path().parent_path() / "bin").string();
}

inline std::string TempDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("lessmap_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

// Runs a command, returns (exit code, stdout).
inline std::pair<int, std::string> RunCommand(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return {-1, ""};
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  const int rc = pclose(p);
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, out};
}

// Creates a token with the server binary; returns the secret.
inline std::string MakeToken(const std::string& db, const std::string& role,
                             const std::string& vehicle = "") {
  std::string cmd = BinDir() + "/lessmap-server --db " + db + " --create-token " + role;
  if (!vehicle.empty()) cmd += " --vehicle-id " + vehicle;
  auto [rc, out] = RunCommand(cmd + " 2>/dev/null");
  EXPECT_EQ(rc, 0) << cmd;
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  return out;
}

class ServerProcess {
 public:
  ServerProcess(std::string db, std::vector<std::string> extra = {})
      : db_(std::move(db)), extra_(std::move(extra)) {}
  ~ServerProcess() { Stop(); }

  void Start() {
    const std::string port_file = db_ + ".port";
    std::filesystem::remove(port_file);
    pid_ = fork();
    if (pid_ == 0) {
      std::vector<std::string> args = {BinDir() + "/lessmap-server", "--listen", listen_,
                                       "--db", db_, "--port-file", port_file};
      args.insert(args.end(), extra_.begin(), extra_.end());
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      freopen("/dev/null", "w", stdout);
      execv(argv[0], argv.data());
      _exit(127);
    }
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (std::chrono::steady_clock::now() < deadline) {
      std::ifstream f(port_file);
      if (f >> port_) break;
      int status;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        FAIL() << "lessmap-server exited at start";
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ASSERT_GT(port_, 0) << "server did not report its port";
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(port_),
                                   grpc::InsecureChannelCredentials());
    ASSERT_TRUE(channel_->WaitForConnected(std::chrono::system_clock::now() +
                                           std::chrono::seconds(10)));
  }
  void Stop(int sig = SIGTERM) {
    if (pid_ <= 0) return;
    kill(pid_, sig);
    int status;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    port_ = 0;
  }
  void Kill() { Stop(SIGKILL); }
  // Listen on a fixed HOST:PORT instead of any free port (restarts at the same address).
  void set_listen(std::string host_port) { listen_ = std::move(host_port); }

  std::shared_ptr<grpc::Channel> channel() const { return channel_; }
  std::unique_ptr<v1::MapService::Stub> Map() const { return v1::MapService::NewStub(channel_); }
  std::unique_ptr<v1::AdminService::Stub> Admin() const {
    return v1::AdminService::NewStub(channel_);
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }

 private:
  std::string db_;
  std::vector<std::string> extra_;
  std::string listen_ = "127.0.0.1:0";
  pid_t pid_ = -1;
  int port_ = 0;
  std::shared_ptr<grpc::Channel> channel_;
};

inline void Authorize(grpc::ClientContext* ctx, const std::string& token) {
  ctx->AddMetadata("authorization", "Bearer " + token);
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
}

// A synthetic lot: pairs of slot-stripe edges every 2.5 m along x at rows y0..y0+5.
struct SyntheticLot {
  struct L {
    Eigen::Vector2d p0, p1, n;
  };
  std::vector<L> lines;
  static SyntheticLot Make(double x0, double y0, int slots) {
    SyntheticLot lot;
    for (int i = 0; i < slots; ++i) {
      const double x = x0 + 2.5 * i;
      lot.lines.push_back({{x, y0}, {x, y0 + 5.0}, {-1, 0}});
      lot.lines.push_back({{x + 0.15, y0}, {x + 0.15, y0 + 5.0}, {1, 0}});
    }
    lot.lines.push_back({{x0 - 1.0, y0 + 7.0}, {x0 + 2.5 * slots, y0 + 7.0}, {0, -1}});
    return lot;
  }
};

// One keyframe observing `lot` from `world_from_kf`, mask covering the lot's box.
inline void AddKeyframe(const SyntheticLot& lot, const SE2& world_from_kf,
                        v1::UploadKeyframesRequest* req, double mask_margin_m = 1.0) {
  v1::Keyframe* kf = req->add_keyframes();
  kf->set_id(req->keyframes_size());
  kf->set_x(world_from_kf.x());
  kf->set_y(world_from_kf.y());
  kf->set_yaw(world_from_kf.yaw());
  kf->set_valid(true);
  for (int i = 0; i < 9; ++i) kf->add_covariance(i % 4 == 0 ? 1e-4 : 0.0);
  const SE2 kf_from_world = world_from_kf.inverse();
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (const auto& l : lot.lines) {
    v1::Line* p = kf->add_lines();
    const Eigen::Vector2d a = kf_from_world * l.p0, b = kf_from_world * l.p1;
    const Eigen::Vector2d n = kf_from_world.Rotate(l.n);
    p->set_x0(a.x());
    p->set_y0(a.y());
    p->set_x1(b.x());
    p->set_y1(b.y());
    p->set_nx(n.x());
    p->set_ny(n.y());
    p->set_line_class(v1::LINE_CLASS_WHITE);
    p->set_log_odds(5 * LogOdds(0.85));
    p->set_observations(5);
    lo = lo.cwiseMin(l.p0.cwiseMin(l.p1));
    hi = hi.cwiseMax(l.p0.cwiseMax(l.p1));
  }
  if (lot.lines.empty()) return;
  lo -= Eigen::Vector2d::Constant(mask_margin_m);
  hi += Eigen::Vector2d::Constant(mask_margin_m);
  v1::ObservedMask* m = kf->mutable_observed();
  const double cell = 0.5;
  m->set_origin_x(lo.x());
  m->set_origin_y(lo.y());
  m->set_cell_size_m(cell);
  const uint32_t w = static_cast<uint32_t>(std::ceil((hi.x() - lo.x()) / cell));
  const uint32_t h = static_cast<uint32_t>(std::ceil((hi.y() - lo.y()) / cell));
  m->set_width(w);
  m->set_height(h);
  m->set_bits(std::string((w * h + 7) / 8, '\xff'));
}

}  // namespace lessmap::testing
