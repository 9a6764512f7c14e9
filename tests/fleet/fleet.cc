#include "tests/fleet/fleet.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <grpcpp/grpcpp.h>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client_sdk/calibration/self_calibration.h"
#include "client_sdk/net/server_map_source.h"
#include "client_sdk/tools/map_render.h"
#include "common/camera/rig.h"
#include "common/eval/trajectory_metrics.h"
#include "common/frontend/front_end.h"
#include "common/frontend/segmenter.h"
#include "common/util/status_macros.h"
#include "lessmap/session.h"
#include "lessmap/v1/admin_service.grpc.pb.h"
#include "tests/sim/lighting.h"
#include "tests/sim/scenario.h"
#include "tests/sim/variants.h"
#include "tests/sim/world_gen.h"

namespace lessmap::fleet {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr double kRegionRadiusM = 6.0;       // "near" a repainted marking: in camera view
constexpr double kOnPaintM = 0.2;            // a map line on a marking: midpoint this close
constexpr int64_t kRoundSpacingNs = 3600LL * 1'000'000'000;  // drives an hour apart

// ---- The operator's view of the server (admin API) ----

class Admin {
 public:
  Admin(const std::string& address, std::string token)
      : token_(std::move(token)),
        stub_(v1::AdminService::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()))) {}

  absl::StatusOr<v1::GetStatsResponse::SiteStats> Stats(const std::string& site) const {
    grpc::ClientContext ctx;
    Prepare(&ctx);
    v1::GetStatsRequest req;
    req.set_site(site);
    v1::GetStatsResponse resp;
    RETURN_IF_ERROR(FromGrpc(stub_->GetStats(&ctx, req, &resp), "GetStats"));
    if (resp.sites_size() == 0) return absl::NotFoundError(absl::StrCat("site ", site, " not found"));
    return resp.sites(0);
  }
  absl::Status CreateSite(const std::string& site, double tile_size_m) const {
    grpc::ClientContext ctx;
    Prepare(&ctx);
    v1::CreateSiteRequest req;
    req.set_site(site);
    req.set_tile_size_m(tile_size_m);
    v1::CreateSiteResponse resp;
    return FromGrpc(stub_->CreateSite(&ctx, req, &resp), "CreateSite");
  }
  absl::StatusOr<v1::DiffResponse> Diff(const std::string& site, int64_t from, int64_t to) const {
    grpc::ClientContext ctx;
    Prepare(&ctx);
    v1::DiffRequest req;
    req.set_site(site);
    req.set_from_version(from);
    req.set_to_version(to);
    v1::DiffResponse resp;
    RETURN_IF_ERROR(FromGrpc(stub_->Diff(&ctx, req, &resp), "Diff"));
    return resp;
  }

 private:
  void Prepare(grpc::ClientContext* ctx) const {
    ctx->AddMetadata("authorization", "Bearer " + token_);
    ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
  }
  static absl::Status FromGrpc(const grpc::Status& s, const char* what) {
    if (s.ok()) return absl::OkStatus();
    return absl::Status(static_cast<absl::StatusCode>(s.error_code()),
                        absl::StrCat(what, ": ", s.error_message()));
  }
  std::string token_;
  std::unique_ptr<v1::AdminService::Stub> stub_;
};

// ---- The lot: aisle coordinates and routes ----

struct LotGeometry {
  double x_west = 0, x_east = 0;
  std::vector<double> ys;  // horizontal aisles, south to north
  Eigen::AlignedBox2d bounds;
};

std::vector<double> UniqueSorted(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  std::vector<double> out;
  for (double x : v)
    if (out.empty() || x - out.back() > 1.0) out.push_back(x);
  return out;
}

absl::StatusOr<LotGeometry> Geometry(const sim::World& w) {
  std::vector<double> xs, ys;
  for (const auto& a : w.aisles) {
    if (a.size() < 2) continue;
    const Eigen::Vector2d d = a.back() - a.front();
    if (std::abs(d.y()) < 0.1) ys.push_back(a.front().y());
    if (std::abs(d.x()) < 0.1) xs.push_back(a.front().x());
  }
  LotGeometry g;
  xs = UniqueSorted(xs);
  g.ys = UniqueSorted(ys);
  if (xs.size() < 2 || g.ys.size() < 2)
    return absl::FailedPreconditionError("fleet: the lot needs two vertical and two horizontal aisles");
  g.x_west = xs.front();
  g.x_east = xs.back();
  g.bounds = w.bounds;
  return g;
}

struct Route {
  std::vector<Eigen::Vector2d> waypoints;
  double length_m = 0.0;
  std::string role;
};

double PolylineLength(const std::vector<Eigen::Vector2d>& p) {
  double s = 0;
  for (size_t i = 1; i < p.size(); ++i) s += (p[i] - p[i - 1]).norm();
  return s;
}

// Vehicle 0 and 1: the south half's loop counter-clockwise (from starts 4 m apart);
// middle vehicles: the same loop clockwise; the explorer (last of >= 3): east along the south
// aisle, north through the east side into the north aisle (never mapped in round 1), west,
// and back down to the middle aisle.
Route PlanFleetRoute(const LotGeometry& g, int vehicle, int num_vehicles, double laps) {
  const double xw = g.x_west, xe = g.x_east, ys = g.ys[0], ym = g.ys[1], yn = g.ys.back();
  using V = Eigen::Vector2d;
  Route r;
  const bool explorer = num_vehicles >= 3 && vehicle == num_vehicles - 1 && g.ys.size() >= 3;
  const int loops = std::max(1, static_cast<int>(std::ceil(laps))) + 1;
  if (explorer) {
    r.role = "explore";
    r.waypoints = {V(xw + 6, ys), V(xe, ys), V(xe, ym), V(xe, yn), V(xw, yn), V(xw, ym), V(xe - 6, ym)};
    r.length_m = PolylineLength(r.waypoints);
    return r;
  }
  const double loop_m = 2 * ((xe - xw) + (ym - ys));
  if (vehicle <= 1) {
    const double x0 = xw + 6 + 4 * vehicle;
    r.waypoints.push_back(V(x0, ys));
    for (int k = 0; k < loops; ++k) {
      r.waypoints.push_back(V(xe, ys));
      r.waypoints.push_back(V(xe, ym));
      r.waypoints.push_back(V(xw, ym));
      r.waypoints.push_back(V(xw, ys));
    }
  } else {
    r.waypoints.push_back(V(xw + 6, ym));
    for (int k = 0; k < loops; ++k) {
      r.waypoints.push_back(V(xe, ym));
      r.waypoints.push_back(V(xe, ys));
      r.waypoints.push_back(V(xw, ys));
      r.waypoints.push_back(V(xw, ym));
    }
  }
  r.role = "localize";
  // A little past the start, so the loop closes; vehicle 0 (the first visit) half a lap more:
  // more revisited ground gives loop closure more candidates.
  r.length_m = (laps + (vehicle == 0 ? 0.5 : 0.0)) * loop_m + 8.0;
  return r;
}

absl::Status WriteWaypoints(const std::vector<Eigen::Vector2d>& wp, const std::string& path) {
  std::ofstream f(path);
  if (!f) return absl::PermissionDeniedError(absl::StrCat("cannot write ", path));
  f << "x,y\n";
  for (const auto& p : wp) f << absl::StrFormat("%.3f,%.3f\n", p.x(), p.y());
  f.close();
  if (!f) return absl::DataLossError(absl::StrCat("failed writing ", path));
  return absl::OkStatus();
}

// ---- Scoring helpers (evaluation only) ----

struct FrameRecord {
  SE2 estimate;  // map frame
  SE2 truth;     // world
  sdk::PoseStatus status;
  bool from_cache = false;
  double overlap = 0.0;
  int map_lines = 0;
};

struct ErrorAccumulator {
  double sum_sq = 0, max = 0;
  int n = 0;
  void Add(double e) {
    sum_sq += e * e;
    max = std::max(max, e);
    ++n;
  }
  Errors Get() const { return {n, n ? std::sqrt(sum_sq / n) : 0.0, max}; }
};

double DistanceToMarking(const sim::Marking& m, const Eigen::Vector2d& p) {
  if (sim::PointInPolygon(m.polygon, p)) return 0.0;
  return sim::DistanceToPolygonBoundary(m.polygon, p);
}

double DistanceToVertices(const sim::Marking& m, const Eigen::Vector2d& p) {
  double d = 1e300;
  for (const auto& v : m.polygon) d = std::min(d, (v - p).norm());
  return d;
}

struct Repaint {
  std::vector<sim::Marking> removed;  // base markings gone (removed or moved away)
  std::vector<sim::Marking> added;    // new paint (added or moved to)
  std::vector<sim::Marking> after;    // every marking of the repainted lot
};

Repaint CompareWorlds(const sim::World& before, const sim::World& after) {
  Repaint r;
  std::set<int32_t> before_ids, after_ids;
  for (const auto& m : before.markings) before_ids.insert(m.id);
  for (const auto& m : after.markings) after_ids.insert(m.id);
  for (const auto& m : before.markings)
    if (!after_ids.count(m.id)) r.removed.push_back(m);
  for (const auto& m : after.markings)
    if (!before_ids.count(m.id)) r.added.push_back(m);
  r.after = after.markings;
  return r;
}

bool NearAny(const std::vector<sim::Marking>& ms, const Eigen::Vector2d& p, double radius) {
  for (const auto& m : ms)
    if (DistanceToVertices(m, p) < radius) return true;
  return false;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// ---- One drive ----

struct DriveSpec {
  int round = 0, vehicle = 0;
  std::string preset, variant;
  Route route;
  bool exact_hint = false;
};

struct DriveOutput {
  DriveReport report;
  std::vector<FrameRecord> frames;
  absl::Status status;
};

// The vehicles of a round drive in lockstep: each frame index starts for all of them at
// once, as cars on the lot at the same time do, so a fault one vehicle injects (the server
// stopped) meets the others at the same point of their drives on any machine. A vehicle
// whose drive ends or fails leaves. `ordered`: within a frame index the vehicles also take
// turns in index order (Arrive waits for the turn, EndFrame passes it on), so their requests
// reach the server in the same order on every run.
class Lockstep {
 public:
  Lockstep(int vehicles, bool ordered) : ordered_(ordered) {
    for (int v = 0; v < vehicles; ++v) active_.push_back(v);
  }
  bool ordered() const { return ordered_; }
  void Arrive(int vehicle) {
    std::unique_lock<std::mutex> lock(mu_);
    if (ordered_) {
      cv_.wait(lock, [&] { return active_[turn_] == vehicle; });
      return;
    }
    const uint64_t gen = gen_;
    if (++count_ >= active_.size()) {
      Release();
    } else {
      cv_.wait(lock, [&] { return gen_ != gen; });
    }
  }
  // Ordered: the turn goes to the next vehicle. Call after Arrive, once the frame is done.
  void EndFrame() {
    if (!ordered_) return;
    std::lock_guard<std::mutex> lock(mu_);
    turn_ = (turn_ + 1) % active_.size();
    cv_.notify_all();
  }
  // Ordered: true when no other vehicle is left.
  bool Alone() {
    std::lock_guard<std::mutex> lock(mu_);
    return active_.size() <= 1;
  }
  void Leave(int vehicle) {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = std::find(active_.begin(), active_.end(), vehicle);
    if (it != active_.end()) {
      const size_t i = static_cast<size_t>(it - active_.begin());
      active_.erase(it);
      if (i < turn_) --turn_;
      if (turn_ >= active_.size()) turn_ = 0;
    }
    if (ordered_) {
      cv_.notify_all();
    } else if (count_ > 0 && count_ >= active_.size()) {
      Release();
    }
  }

 private:
  void Release() {  // mu_ held
    count_ = 0;
    ++gen_;
    cv_.notify_all();
  }
  std::mutex mu_;
  std::condition_variable cv_;
  const bool ordered_;
  size_t count_ = 0;  // arrived at this frame index (unordered)
  uint64_t gen_ = 0;
  std::vector<int> active_;  // vehicles still driving, in turn order
  size_t turn_ = 0;          // ordered: index into active_
};

class FleetRunner {
 public:
  explicit FleetRunner(const FleetOptions& o) : o_(o), admin_(o.server, o.operator_token) {}

  absl::StatusOr<FleetReport> Run();

 private:
  void Progress(const std::string& line) {
    if (!o_.progress) return;
    std::lock_guard<std::mutex> lock(progress_mu_);
    o_.progress(line);
  }
  DriveOutput Drive(const DriveSpec& spec, Lockstep* lockstep);
  // Deterministic runs: after the fault injection's stop or start command, waits (at most
  // 20 s) until the server answers, or no longer does, so no request races its shutdown or
  // start-up.
  void WaitForServer(bool up);
  // The vehicle's rig: self-calibrated on its first drive (then kept), or the written one.
  absl::StatusOr<Rig> VehicleRig(const std::string& vehicle_id, sim::SimVehicle& v);
  absl::StatusOr<std::vector<MapLine>> MapLines();
  void Score(const std::vector<DriveOutput>& drives, RoundReport* round);
  void ScoreRepaint(const std::vector<DriveOutput>& drives, const std::vector<MapLine>& map_lines,
                    RoundReport* round);
  void SplitErrors();
  absl::Status RenderPng(const RoundReport& round, const std::vector<DriveOutput>& drives,
                         const std::vector<MapLine>& lines);

  const FleetOptions& o_;
  Admin admin_;
  std::mutex progress_mu_;
  std::mutex rigs_mu_;
  std::map<std::string, Rig> rigs_;  // per vehicle, once self-calibrated
  LotGeometry geometry_;
  Repaint repaint_;
  FleetReport report_;
  std::set<std::pair<int, int>> driven_cells_;  // 1 m cells of ground the fleet drove
  std::vector<std::vector<DriveOutput>> drives_;  // per round
  std::vector<std::vector<MapLine>> lines_;       // per round: the served map after it (map frame)
};

absl::StatusOr<Rig> FleetRunner::VehicleRig(const std::string& vehicle_id, sim::SimVehicle& v) {
  if (!o_.self_calibrate) return v.calibration();
  {
    std::lock_guard<std::mutex> lock(rigs_mu_);
    auto it = rigs_.find(vehicle_id);
    if (it != rigs_.end()) return it->second;
  }
  // The front end with the written rig (projecting with the body attitude it estimates from
  // the IMU and wheels) on the drive's steady frames, then the joint refinement: the recipe of
  // `lessmap calib` (client_sdk/calibration/self_calibration.h).
  SegmenterOptions so;
  ASSIGN_OR_RETURN(std::unique_ptr<Segmenter> segmenter, CreateSegmenter(so));
  FrontEndOptions fo;
  fo.grid.cell_m = o_.bev_cell_m;
  ASSIGN_OR_RETURN(FrontEnd fe, FrontEnd::Create(v.calibration(), fo, std::move(segmenter)));
  std::vector<int64_t> times;
  const int64_t n = o_.max_frames > 0 ? std::min<int64_t>(o_.max_frames, v.num_frames()) : v.num_frames();
  for (int64_t i = 0; i < n; ++i) times.push_back(v.frame_time_ns(i));
  ASSIGN_OR_RETURN(ExtrinsicRefinementResult r,
                   SelfCalibrateDrive(v.calibration(), fe, times, v.imu(), v.wheels(),
                                      [&v](size_t i) -> absl::StatusOr<std::vector<cv::Mat>> {
                                        return v.RenderFrame(static_cast<int64_t>(i)).images;
                                      }));
  Progress(absl::StrCat(vehicle_id, ": self-calibration ", CalibrationQualityName(r.quality), ": ", r.message));
  std::lock_guard<std::mutex> lock(rigs_mu_);
  rigs_[vehicle_id] = r.rig;
  return r.rig;
}

DriveOutput FleetRunner::Drive(const DriveSpec& spec, Lockstep* lockstep) {
  // Leaves the lockstep once: after the last frame (before Flush, which may wait for a server
  // another vehicle restarts) or on an early return.
  struct Leave {
    Lockstep* l;
    int vehicle;
    bool left = false;
    void Now() {
      if (!left) l->Leave(vehicle);
      left = true;
    }
    ~Leave() { Now(); }
  } leave{lockstep, spec.vehicle};
  DriveOutput out;
  DriveReport& rep = out.report;
  const FleetVehicle& fv = o_.vehicles[spec.vehicle];
  rep.round = spec.round;
  rep.vehicle_id = fv.id;
  rep.preset = spec.preset;
  rep.role = spec.route.role;
  const fs::path work(o_.work_dir);
  const fs::path vdir = work / fv.id;
  std::error_code ec;
  fs::create_directories(vdir, ec);
  const std::string route_csv = (vdir / absl::StrCat("route_r", spec.round, ".csv")).string();
  out.status = WriteWaypoints(spec.route.waypoints, route_csv);
  if (!out.status.ok()) return out;

  sim::ScenarioOptions so;
  so.seed = o_.seed;  // the one lot
  so.rig_seed = o_.seed * 1'000'003 + spec.vehicle + 1;  // each vehicle its own calibration error
  so.drive_seed = so.rig_seed * 7'919 + spec.round;       // and its own noise on every drive
  so.car_density = o_.car_density;
  so.variant = spec.variant;
  so.variant_fraction = o_.repaint_fraction;
  so.waypoints_csv = route_csv;
  so.route_length_m = spec.route.length_m;
  so.preset = spec.preset;
  so.width = o_.width;
  so.height = o_.height;
  so.render_threads = 1;
  so.write_labels = false;
  so.vehicle_id = fv.id;
  so.start_offset_ns = spec.round * kRoundSpacingNs + spec.vehicle * 1'000'000'000LL;
  auto vehicle = sim::SimVehicle::Create(so);
  if (!vehicle.ok()) {
    out.status = absl::Status(vehicle.status().code(),
                              absl::StrCat(fv.id, " round ", spec.round, ": ", vehicle.status().message()));
    return out;
  }
  sim::SimVehicle& v = **vehicle;
  const std::string calib = (vdir / "calib").string();
  auto rig = VehicleRig(fv.id, v);
  if (!rig.ok()) {
    out.status = rig.status();
    return out;
  }
  out.status = WriteRig(*rig, calib);
  if (!out.status.ok()) return out;

  sdk::SessionOptions opt;
  opt.calibration_dir = calib;
  opt.server = {o_.server, fv.token, o_.site, 0, (vdir / "tiles").string()};
  opt.vehicle_id = fv.id;
  const SE2 start = SE2::FromIsometry3(v.RenderFrame(0).world_from_body);
  const SE2 hint = spec.exact_hint ? start
                                   : SE2(start.x() + o_.hint_offset.x(), start.y() + o_.hint_offset.y(),
                                         start.yaw() + o_.hint_offset.yaw());
  opt.initial_x = hint.x();
  opt.initial_y = hint.y();
  opt.initial_yaw = hint.yaw();
  opt.map_update = true;
  opt.map_first_visit = true;  // only takes effect where the server has no map yet
  opt.first_visit_heading_from_registration = o_.self_calibrate;
  opt.queue_dir = (vdir / "queue").string();
  opt.bev_cell_m = o_.bev_cell_m;
  opt.synchronous_network = o_.deterministic;
  auto session = sdk::Session::Create(opt);
  if (!session.ok()) {
    out.status = session.status();
    return out;
  }
  sdk::Session& s = **session;
  rep.first_visit = s.stats().first_visit;
  if (rep.first_visit) rep.role = "first visit";

  const int64_t n = o_.max_frames > 0 ? std::min<int64_t>(o_.max_frames, v.num_frames()) : v.num_frames();
  const bool outage = spec.vehicle == 0 && spec.round == o_.outage_round && o_.stop_server && o_.start_server;
  const int64_t stop_at = outage ? static_cast<int64_t>(o_.outage_from * n) : -1;
  const int64_t start_at = outage ? static_cast<int64_t>(o_.outage_to * n) : -1;
  size_t imu = 0, wheel = 0;
  std::vector<double> frame_ms;
  const auto t0 = Clock::now();
  for (int64_t i = 0; i < n; ++i) {
    lockstep->Arrive(spec.vehicle);  // frame 0: every vehicle of the round is calibrated and connected
    if (i == stop_at) {
      Progress(absl::StrFormat("round %d %s: stopping the server (fault injection)", spec.round, fv.id));
      o_.stop_server();
      if (lockstep->ordered()) WaitForServer(false);
    }
    if (i == start_at) {
      Progress(absl::StrFormat("round %d %s: restarting the server", spec.round, fv.id));
      o_.start_server();
      if (lockstep->ordered()) WaitForServer(true);
    }
    const sim::SimFrame f = v.RenderFrame(i);
    for (; imu < v.imu().size() && v.imu()[imu].timestamp_ns <= f.timestamp_ns; ++imu) {
      const ImuSample& m = v.imu()[imu];
      (void)s.AddImu(m.timestamp_ns, {m.gyro_radps.x(), m.gyro_radps.y(), m.gyro_radps.z()},
                     {m.accel_mps2.x(), m.accel_mps2.y(), m.accel_mps2.z()});
    }
    for (; wheel < v.wheels().size() && v.wheels()[wheel].timestamp_ns <= f.timestamp_ns; ++wheel)
      (void)s.AddWheel(v.wheels()[wheel].timestamp_ns, v.wheels()[wheel].speed_mps);
    auto pose = s.AddFrame(f.timestamp_ns, f.images);
    lockstep->EndFrame();
    if (!pose.ok()) {
      out.status = absl::Status(pose.status().code(),
                                absl::StrCat(fv.id, " frame ", i, ": ", pose.status().message()));
      return out;
    }
    frame_ms.push_back(s.stats().last_frame_ms);
    FrameRecord r{SE2(pose->x, pose->y, pose->yaw), SE2::FromIsometry3(f.world_from_body), pose->status,
                  pose->map_from_cache_only, pose->overlap, pose->map_lines};
    if (!out.frames.empty()) rep.route_m += (r.truth.translation() - out.frames.back().truth.translation()).norm();
    out.frames.push_back(r);
    ++rep.status[static_cast<int>(pose->status)];
    rep.from_cache_frames += pose->map_from_cache_only;
    rep.from_cache_localized += pose->map_from_cache_only && pose->status == sdk::PoseStatus::kLocalized;
    if ((i + 1) % 100 == 0 || i + 1 == n) {
      Progress(absl::StrFormat("round %d %-10s %-12s frame %4d/%-4d LOCALIZED %4d  %5.1f s", spec.round, fv.id,
                               rep.role, i + 1, n, rep.status[1],
                               std::chrono::duration<double>(Clock::now() - t0).count()));
    }
  }
  absl::Status flushed = absl::DeadlineExceededError("not flushed");
  if (lockstep->ordered()) {
    // Delivered in turn, one attempt per turn, while the others still drive: the uploads land
    // at the same point of their drives on every run, also after an outage.
    for (;;) {
      lockstep->Arrive(spec.vehicle);
      flushed = s.Flush(std::chrono::milliseconds(0));
      if (flushed.ok() || lockstep->Alone()) break;
      lockstep->EndFrame();
    }
  }
  leave.Now();
  // A stopped server that never restarted would make Flush wait its whole timeout.
  if (!flushed.ok()) flushed = s.Flush(std::chrono::seconds(90));
  if (!flushed.ok()) Progress(absl::StrCat(fv.id, ": ", flushed.message()));
  const sdk::SessionStats st = s.stats();
  if (st.first_visit)
    Progress(absl::StrFormat("round %d %s: first visit mapped, %lld keyframes, %lld loop closures", spec.round,
                             fv.id, static_cast<long long>(st.keyframes), static_cast<long long>(st.loops_accepted)));
  if (st.keyframes_withdrawn > 0)
    Progress(absl::StrFormat("round %d %s: %lld keyframes of a withdrawn start-up not uploaded", spec.round, fv.id,
                             static_cast<long long>(st.keyframes_withdrawn)));
  if (st.fixes_moved > 0)
    Progress(absl::StrFormat("round %d %s: %lld fixes moved against the odometry, not taken", spec.round, fv.id,
                             static_cast<long long>(st.fixes_moved)));
  rep.frames = static_cast<int>(n);
  rep.keyframes = st.keyframes;
  rep.uploads_enqueued = st.uploads_enqueued;
  rep.uploads_acked = st.uploads_acked;
  rep.uploads_pending = static_cast<int64_t>(st.uploads_pending);
  rep.frame_ms_median = Median(frame_ms);
  // Per frame, for looking into a drive: the estimate (map frame), the truth, status, overlap.
  std::ofstream csv(vdir / absl::StrCat("frames_r", spec.round, ".csv"));
  csv << "frame,x,y,yaw,true_x,true_y,true_yaw,status,cache,overlap,map_lines,ms\n";
  for (size_t i = 0; i < out.frames.size(); ++i) {
    const FrameRecord& r = out.frames[i];
    csv << absl::StrFormat("%d,%.3f,%.3f,%.4f,%.3f,%.3f,%.4f,%s,%d,%.3f,%d,%.2f\n", i, r.estimate.x(), r.estimate.y(),
                           r.estimate.yaw(), r.truth.x(), r.truth.y(), r.truth.yaw(), sdk::PoseStatusName(r.status),
                           r.from_cache ? 1 : 0, r.overlap, r.map_lines, i < frame_ms.size() ? frame_ms[i] : 0.0);
  }
  return out;
}

void FleetRunner::WaitForServer(bool up) {
  const auto deadline = Clock::now() + std::chrono::seconds(20);
  while (Clock::now() < deadline) {
    // The vehicles' synchronous sessions open a new channel after a failed request
    // (MapClientOptions::fresh_channel_after_unavailable): once the server answers here,
    // their next request reaches it too.
    if (admin_.Stats(o_.site).ok() == up) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  Progress(absl::StrCat("the server did not ", up ? "come up" : "stop", " within 20 s"));
}

absl::StatusOr<std::vector<MapLine>> FleetRunner::MapLines() {
  net::ServerMapSourceOptions mo;
  mo.server = {o_.server, o_.vehicles[0].token};
  mo.site = o_.site;
  mo.mode = net::FetchMode::kManual;
  mo.fsync = false;
  mo.rpc_deadline = std::chrono::milliseconds(10000);
  ASSIGN_OR_RETURN(std::unique_ptr<net::ServerMapSource> source, net::ServerMapSource::Create(mo));
  const Eigen::Vector2d c = geometry_.bounds.center();
  const double r = 0.5 * geometry_.bounds.sizes().maxCoeff() + 40.0;
  RETURN_IF_ERROR(source->Fetch(c, r));
  ASSIGN_OR_RETURN(MapView view, source->Query(c, r));
  return view.lines;
}

void FleetRunner::Score(const std::vector<DriveOutput>& drives, RoundReport* round) {
  const SE2& world_from_map = report_.world_from_map;
  const double y_north = geometry_.ys.size() >= 3 ? geometry_.ys[1] + 0.6 * (geometry_.ys.back() - geometry_.ys[1])
                                                  : 1e300;
  for (const DriveOutput& d : drives) {
    DriveReport rep = d.report;
    ErrorAccumulator all, changed, aisle;
    for (const FrameRecord& f : d.frames) {
      const Eigen::Vector2d p = f.truth.translation();
      const bool in_aisle = rep.role == "explore" && p.y() > y_north;
      if (in_aisle) ++rep.unmapped_status[static_cast<int>(f.status)];
      const bool scored = f.status == sdk::PoseStatus::kLocalized || rep.first_visit;
      if (!scored) continue;
      const double e = ((world_from_map * f.estimate).translation() - p).norm();
      all.Add(e);
      if (round->repainted && (NearAny(repaint_.removed, p, kRegionRadiusM) || NearAny(repaint_.added, p, kRegionRadiusM)))
        changed.Add(e);
      if (in_aisle) aisle.Add(e);
    }
    rep.all = all.Get();
    rep.changed_region = changed.Get();
    rep.unmapped_aisle = aisle.Get();
    round->drives.push_back(rep);
  }
}

// The repaint in the world frame. The map frame is the first visit's, distorted by its drift
// (tens of centimetres from place to place, more than the 0.2 m that decides "on paint"), so
// each map line is moved to the world as the vehicles that localized near it this round saw
// that place: the mean of their truth-from-estimate poses within kLocalFrameM (the one global
// alignment where none did). Map lines on removed paint and not on paint that stayed or
// arrived are stale; a new marking in some vehicle's view counts as mapped when a map line
// lies on it.
void FleetRunner::ScoreRepaint(const std::vector<DriveOutput>& drives, const std::vector<MapLine>& map_lines,
                               RoundReport* round) {
  constexpr double kLocalFrameM = 8.0;
  constexpr int kMinLocalFrames = 20;
  std::vector<const FrameRecord*> localized;
  for (const DriveOutput& d : drives)
    for (const FrameRecord& f : d.frames)
      if (f.status == sdk::PoseStatus::kLocalized && !d.report.first_visit) localized.push_back(&f);
  auto world_from_map_at = [&](const Eigen::Vector2d& m) {
    double sin_sum = 0, cos_sum = 0;
    std::vector<const FrameRecord*> near;
    for (const FrameRecord* f : localized)
      if ((f->estimate.translation() - m).norm() < kLocalFrameM) near.push_back(f);
    if (static_cast<int>(near.size()) < kMinLocalFrames) return report_.world_from_map;
    for (const FrameRecord* f : near) {
      const double d = (f->truth * f->estimate.inverse()).yaw();
      sin_sum += std::sin(d);
      cos_sum += std::cos(d);
    }
    const double yaw = std::atan2(sin_sum, cos_sum);
    const Eigen::Rotation2Dd rot(yaw);
    Eigen::Vector2d t = Eigen::Vector2d::Zero();
    for (const FrameRecord* f : near) t += f->truth.translation() - rot * f->estimate.translation();
    return SE2(t / static_cast<double>(near.size()), yaw);
  };
  std::vector<Eigen::Vector2d> mids;
  for (const MapLine& l : map_lines) mids.push_back(world_from_map_at(l.Midpoint()) * l.Midpoint());
  round->stale_lines = 0;
  for (size_t i = 0; i < map_lines.size(); ++i) {
    const MapLine& l = map_lines[i];
    const Eigen::Vector2d& m = mids[i];
    bool on_old = false, on_new = false;
    for (const auto& k : repaint_.removed) on_old = on_old || DistanceToMarking(k, m) < kOnPaintM;
    if (!on_old) continue;
    for (const auto& k : repaint_.after) on_new = on_new || DistanceToMarking(k, m) < kOnPaintM + 0.1;
    round->stale_lines += !on_new;
    if (!on_new && std::getenv("LESSMAP_FLEET_STALE")) {
      double d_new = 1e9;
      for (const auto& k : repaint_.added) d_new = std::min(d_new, DistanceToMarking(k, m));
      Progress(absl::StrFormat("round %d: stale line %llu at (%.2f, %.2f) (world) len %.2f log-odds %.2f obs %d "
                               "v%lld-%lld, %.2f m from new paint",
                               round->round, static_cast<unsigned long long>(l.id), m.x(), m.y(), l.Length(),
                               l.log_odds, l.observations, static_cast<long long>(l.first_version),
                               static_cast<long long>(l.last_version), d_new));
    }
  }
  round->new_markings_seen = round->new_markings_mapped = 0;
  for (const auto& k : repaint_.added) {
    bool seen = false;
    for (const DriveOutput& d : drives)
      for (size_t i = 0; i < d.frames.size() && !seen; i += 5)
        seen = DistanceToVertices(k, d.frames[i].truth.translation()) < kRegionRadiusM;
    if (!seen) continue;
    ++round->new_markings_seen;
    for (const Eigen::Vector2d& m : mids)
      if (DistanceToMarking(k, m) < kOnPaintM) {
        ++round->new_markings_mapped;
        break;
      }
  }
}

void FleetRunner::SplitErrors() {
  constexpr double kCellM = 4.0;
  std::map<std::pair<int, int>, std::vector<Eigen::Vector2d>> cells;
  std::vector<Eigen::Vector2d> estimates, truths;
  for (size_t r = 0; r < drives_.size(); ++r) {
    if (report_.rounds[r].repainted) continue;
    for (const DriveOutput& d : drives_[r]) {
      if (d.report.first_visit) continue;
      for (const FrameRecord& f : d.frames) {
        if (f.status != sdk::PoseStatus::kLocalized) continue;
        const Eigen::Vector2d p = f.truth.translation();
        const Eigen::Vector2d e = (report_.world_from_map * f.estimate).translation();
        cells[{static_cast<int>(std::floor(p.x() / kCellM)), static_cast<int>(std::floor(p.y() / kCellM))}].push_back(
            e - p);
        estimates.push_back(e);
        truths.push_back(p);
      }
    }
  }
  ErrorSplit& s = report_.split;
  double total = 0, shared = 0, residual = 0;
  for (const auto& [key, errors] : cells) {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& e : errors) mean += e;
    mean /= static_cast<double>(errors.size());
    for (const auto& e : errors) {
      total += e.squaredNorm();
      shared += mean.squaredNorm();
      residual += (e - mean).squaredNorm();
    }
    s.frames += static_cast<int>(errors.size());
    ++s.cells;
  }
  if (s.frames == 0) return;
  s.total_rmse_m = std::sqrt(total / s.frames);
  s.shared_rmse_m = std::sqrt(shared / s.frames);
  s.residual_rmse_m = std::sqrt(residual / s.frames);
  const Similarity2D sim = AlignPoints2DSimilarity(estimates, truths);
  double sq = 0.0;
  for (size_t i = 0; i < estimates.size(); ++i) sq += (sim(estimates[i]) - truths[i]).squaredNorm();
  s.scale = sim.scale;
  s.similarity_rmse_m = std::sqrt(sq / static_cast<double>(estimates.size()));
}

absl::Status FleetRunner::RenderPng(const RoundReport& round, const std::vector<DriveOutput>& drives,
                                    const std::vector<MapLine>& lines) {
  if (o_.png.empty()) return absl::OkStatus();
  tools::MapRenderInput in;
  in.lines = lines;
  const cv::Scalar colours[] = {{255, 160, 0}, {0, 200, 255}, {255, 0, 255}, {0, 255, 120}, {200, 200, 200}};
  for (size_t i = 0; i < drives.size(); ++i) {
    std::vector<Eigen::Vector2d> route;
    for (const FrameRecord& f : drives[i].frames) route.push_back(f.estimate.translation());
    in.routes.push_back(std::move(route));
    in.route_colours.push_back(colours[i % 5]);
  }
  in.pixels_per_metre = 12.0;
  in.title = absl::StrFormat("site %s v%lld after round %d%s: %lld lines, %lld tiles", o_.site, round.version,
                             round.round, round.repainted ? " (repainted lot)" : "", round.published_lines,
                             round.tiles);
  const cv::Mat img = tools::RenderMap(in);
  const fs::path png(o_.png);
  const std::string per_round =
      (png.parent_path() / absl::StrCat(png.stem().string(), "_r", round.round, png.extension().string())).string();
  for (const std::string& path : {per_round, o_.png})
    if (!cv::imwrite(path, img)) return absl::PermissionDeniedError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

absl::StatusOr<FleetReport> FleetRunner::Run() {
  // The lot as the simulator builds it (vector only: routes and scoring need no raster).
  sim::WorldOptions wo;
  wo.seed = o_.seed;
  wo.car_density = o_.car_density;
  wo.rasterize = false;
  ASSIGN_OR_RETURN(sim::World base, sim::GenerateWorld(wo));
  ASSIGN_OR_RETURN(geometry_, Geometry(base));
  if (o_.repaint_round > 0) {
    ASSIGN_OR_RETURN(const sim::Variant variant, sim::ParseVariant(o_.repaint_variant));
    ASSIGN_OR_RETURN(sim::World after, sim::ApplyVariant(base, variant, o_.seed + 101, o_.repaint_fraction));
    repaint_ = CompareWorlds(base, after);
  }

  if (!admin_.Stats(o_.site).ok()) RETURN_IF_ERROR(admin_.CreateSite(o_.site, o_.tile_size_m));
  ASSIGN_OR_RETURN(auto st0, admin_.Stats(o_.site));
  int64_t version = st0.version(), uploads = st0.uploads();
  std::error_code ec;
  fs::create_directories(o_.work_dir, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", o_.work_dir, ": ", ec.message()));

  for (int r = 1; r <= o_.rounds; ++r) {
    RoundReport round;
    round.round = r;
    round.repainted = o_.repaint_round > 0 && r >= o_.repaint_round;
    const std::string variant = round.repainted ? o_.repaint_variant : "none";
    std::vector<DriveSpec> specs;
    const int nv = r == 1 ? 1 : static_cast<int>(o_.vehicles.size());
    for (int i = 0; i < nv; ++i) {
      DriveSpec d;
      d.round = r;
      d.vehicle = i;
      d.preset = o_.presets[(i + r - 1) % o_.presets.size()];
      if (r == 1) d.preset = o_.presets[0];
      d.variant = variant;
      d.route = PlanFleetRoute(geometry_, i, static_cast<int>(o_.vehicles.size()), o_.laps);
      d.exact_hint = r == 1 && i == 0;
      specs.push_back(d);
    }
    Progress(absl::StrFormat("== round %d/%d: %d vehicle%s%s", r, o_.rounds, nv, nv > 1 ? "s" : "",
                             round.repainted ? ", lot repainted (" + o_.repaint_variant + ")" : ""));
    std::vector<DriveOutput> drives(specs.size());
    Lockstep lockstep(static_cast<int>(specs.size()), o_.deterministic);
    std::vector<std::thread> threads;
    for (size_t i = 0; i < specs.size(); ++i)
      threads.emplace_back([&, i] { drives[i] = Drive(specs[i], &lockstep); });
    for (auto& t : threads) t.join();
    for (const DriveOutput& d : drives) RETURN_IF_ERROR(d.status);

    ASSIGN_OR_RETURN(auto st, admin_.Stats(o_.site));
    round.version = st.version();
    round.tiles = st.tiles();
    round.tile_bytes = st.tile_bytes();
    round.published_lines = st.published_lines();
    round.server_uploads = st.uploads();
    round.uploads_landed = st.uploads() - uploads;
    ASSIGN_OR_RETURN(auto diff, admin_.Diff(o_.site, version, st.version()));
    round.lines_added = diff.added_size();
    round.lines_removed = diff.removed_size();
    version = st.version();
    uploads = st.uploads();

    for (const DriveOutput& d : drives)
      for (const FrameRecord& f : d.frames)
        driven_cells_.insert({static_cast<int>(std::floor(f.truth.x())), static_cast<int>(std::floor(f.truth.y()))});
    round.mapped_route_km = driven_cells_.size() / 1000.0;

    ASSIGN_OR_RETURN(std::vector<MapLine> lines, MapLines());
    RETURN_IF_ERROR(RenderPng(round, drives, lines));
    round.png = o_.png;
    Progress(absl::StrFormat("round %d done: site version %lld, %lld published lines in %lld tiles, +%lld -%lld lines",
                             r, round.version, round.published_lines, round.tiles, round.lines_added,
                             round.lines_removed));
    report_.rounds.push_back(std::move(round));
    drives_.push_back(std::move(drives));
    lines_.push_back(std::move(lines));
  }

  // The one alignment of the map frame: the first round that localized, all its vehicles.
  for (const auto& drives : drives_) {
    std::vector<Eigen::Vector2d> est, gt;
    for (const DriveOutput& d : drives)
      for (const FrameRecord& f : d.frames)
        if (f.status == sdk::PoseStatus::kLocalized && !d.report.first_visit) {
          est.push_back(f.estimate.translation());
          gt.push_back(f.truth.translation());
        }
    if (est.size() < 20) continue;
    report_.world_from_map = AlignPoints2D(est, gt);
    report_.aligned = true;
    break;
  }
  for (size_t r = 0; r < drives_.size(); ++r) {
    Score(drives_[r], &report_.rounds[r]);
    if (report_.rounds[r].repainted) ScoreRepaint(drives_[r], lines_[r], &report_.rounds[r]);
  }
  SplitErrors();
  return report_;
}

}  // namespace
}  // namespace lessmap::fleet

namespace lessmap::fleet {
namespace {

absl::Status Validate(const FleetOptions& o) {
  if (o.server.empty()) return absl::InvalidArgumentError("--server HOST:PORT is required");
  if (o.operator_token.empty()) return absl::InvalidArgumentError("--operator-token is required");
  if (o.vehicles.empty()) return absl::InvalidArgumentError("at least one vehicle (ID=TOKEN) is required");
  std::set<std::string> ids;
  for (const FleetVehicle& v : o.vehicles) {
    if (v.id.empty() || v.token.empty())
      return absl::InvalidArgumentError(absl::StrCat("vehicle '", v.id, "': wants ID=TOKEN"));
    if (!ids.insert(v.id).second) return absl::InvalidArgumentError(absl::StrCat("vehicle ", v.id, " given twice"));
  }
  if (o.rounds < 1 || o.rounds > 50) return absl::InvalidArgumentError("--rounds must be in [1, 50]");
  if (o.repaint_round < 0) return absl::InvalidArgumentError("--repaint-round must be >= 0");
  if (o.repaint_round > 0 && o.repaint_round < 2)
    return absl::InvalidArgumentError("--repaint-round must be >= 2 (round 1 maps the lot) or 0");
  if (!sim::ParseVariant(o.repaint_variant).ok())
    return absl::InvalidArgumentError(std::string(sim::ParseVariant(o.repaint_variant).status().message()));
  if (!(o.repaint_fraction > 0 && o.repaint_fraction <= 1))
    return absl::InvalidArgumentError("--repaint-fraction must be in (0, 1]");
  if (!(o.laps > 0 && o.laps <= 20)) return absl::InvalidArgumentError("--laps must be in (0, 20]");
  if (o.max_frames < 0) return absl::InvalidArgumentError("--max-frames must be >= 0");
  if (o.presets.empty()) return absl::InvalidArgumentError("--presets is empty");
  for (const std::string& p : o.presets)
    if (!sim::ParsePreset(p).ok()) return sim::ParsePreset(p).status();
  if (o.work_dir.empty()) return absl::InvalidArgumentError("--work-dir is required");
  if (o.outage_round < 0 || o.outage_round > o.rounds)
    return absl::InvalidArgumentError("--outage-round must be in [0, rounds]");
  if (!(o.outage_from >= 0 && o.outage_from < o.outage_to && o.outage_to <= 1))
    return absl::InvalidArgumentError("outage window must satisfy 0 <= from < to <= 1");
  return absl::OkStatus();
}

std::string Cm(const Errors& e) {
  return e.n ? absl::StrFormat("%6.1f %6.1f", 100 * e.rmse_m, 100 * e.max_m) : std::string("     -      -");
}

struct Pool {
  double sum_sq = 0, max = 0;
  int n = 0;
  void Add(const Errors& e) {
    sum_sq += e.rmse_m * e.rmse_m * e.n;
    max = std::max(max, e.max_m);
    n += e.n;
  }
  std::string Str() const {
    return n ? absl::StrFormat("RMSE %.1f cm, max %.1f cm over %d frames", 100 * std::sqrt(sum_sq / n), 100 * max, n)
             : std::string("no LOCALIZED frames");
  }
  double Rmse() const { return n ? std::sqrt(sum_sq / n) : 0.0; }
};

}  // namespace

absl::StatusOr<FleetReport> RunFleet(const FleetOptions& options) {
  RETURN_IF_ERROR(Validate(options));
  FleetRunner runner(options);
  return runner.Run();
}

std::string FormatReport(const FleetReport& rep, const FleetOptions& o) {
  std::string s;
  absl::StrAppendFormat(&s, "map frame alignment (once, from the first localization round): %s\n",
                        rep.aligned ? absl::StrFormat("dx %.3f m, dy %.3f m, dyaw %.3f deg", rep.world_from_map.x(),
                                                      rep.world_from_map.y(), rep.world_from_map.yaw() * 180 / M_PI)
                                    : std::string("none (no round localized)"));
  s += "\nround vehicle      role         preset        frames   LOC   ODO  LOST  INIT cache  RMSE/cm max/cm"
       "   kf  uploads  ms/frame\n";
  for (const RoundReport& r : rep.rounds) {
    for (const DriveReport& d : r.drives) {
      absl::StrAppendFormat(&s, "%5d %-12s %-12s %-12s %6d %5d %5d %5d %5d %5d  %s %4lld %3lld/%-3lld %8.1f\n", r.round,
                            d.vehicle_id, d.role, d.preset, d.frames, d.status[1], d.status[2], d.status[3],
                            d.status[0], d.from_cache_frames, Cm(d.all), static_cast<long long>(d.keyframes),
                            static_cast<long long>(d.uploads_acked), static_cast<long long>(d.uploads_enqueued),
                            d.frame_ms_median);
    }
    const double kb = r.tile_bytes / 1024.0;
    absl::StrAppendFormat(&s,
                          "      site v%lld%s: %lld tiles, %.1f KB, %lld published lines, %.1f KB/km over %.3f km "
                          "driven ground, lines +%lld -%lld, %lld uploads landed\n",
                          static_cast<long long>(r.version), r.repainted ? " (repainted lot)" : "",
                          static_cast<long long>(r.tiles), kb, static_cast<long long>(r.published_lines),
                          r.mapped_route_km > 0 ? kb / r.mapped_route_km : 0.0, r.mapped_route_km,
                          static_cast<long long>(r.lines_added), static_cast<long long>(r.lines_removed),
                          static_cast<long long>(r.uploads_landed));
  }

  s += "\nfigures\n";
  // Localization against the fleet's own map, before any repaint.
  Pool before_repaint, first_visit;
  for (const RoundReport& r : rep.rounds)
    for (const DriveReport& d : r.drives) {
      if (d.first_visit) first_visit.Add(d.all);
      else if (!r.repainted) before_repaint.Add(d.all);
    }
  // The poses the session reported while mapping (each the builder's estimate at that frame,
  // before the loops found later), moved by the alignment fitted on the localizing rounds:
  // not the error of the finished map, which the figure below measures.
  absl::StrAppendFormat(&s, "  first visit, poses reported while mapping (same alignment): %s\n", first_visit.Str());
  absl::StrAppendFormat(&s, "  localization vs the fleet's merged map (rounds before the repaint): %s (target <= 8 cm)\n",
                        before_repaint.Str());
  if (rep.split.frames > 0) {
    absl::StrAppendFormat(&s, "    of which shared by every drive at a place (the map's own distortion, 4 m cells): RMSE %.1f cm; "
                              "per drive (localization, calibration): RMSE %.1f cm; %d frames in %d cells\n",
                          100 * rep.split.shared_rmse_m, 100 * rep.split.residual_rmse_m, rep.split.frames,
                          rep.split.cells);
    absl::StrAppendFormat(&s, "    of which scale: the merged map is %.2f %% too %s (a fit with scale instead of the rigid "
                              "alignment: RMSE %.1f cm)\n",
                          100 * std::abs(rep.split.scale - 1.0), rep.split.scale >= 1.0 ? "small" : "large",
                          100 * rep.split.similarity_rmse_m);
  }
  // Map update in the changed regions: the first repainted round vs the last.
  const RoundReport* first_rp = nullptr;
  const RoundReport* last_rp = nullptr;
  for (const RoundReport& r : rep.rounds)
    if (r.repainted) {
      if (!first_rp) first_rp = &r;
      last_rp = &r;
    }
  if (first_rp) {
    Pool a, b;
    for (const DriveReport& d : first_rp->drives) a.Add(d.changed_region);
    for (const DriveReport& d : last_rp->drives) b.Add(d.changed_region);
    absl::StrAppendFormat(&s, "  map update, near repainted markings: round %d (stale map) %s; round %d %s", first_rp->round,
                          a.Str(), last_rp->round, b.Str());
    if (a.n && b.n && last_rp != first_rp)
      absl::StrAppendFormat(&s, "; drop %.0f %% (target >= 30 %%)", 100 * (1 - b.Rmse() / std::max(1e-9, a.Rmse())));
    s += "\n";
    for (const RoundReport& r : rep.rounds) {
      if (!r.repainted) continue;
      absl::StrAppendFormat(&s, "  repaint, after round %d (pass %d): %d map lines left on removed paint; %d of %d new "
                                "markings in view mapped\n",
                            r.round, r.round - first_rp->round + 1, r.stale_lines, r.new_markings_mapped,
                            r.new_markings_seen);
    }
  }
  // The unmapped aisle: the explorer's passes.
  int pass = 0;
  for (const RoundReport& r : rep.rounds)
    for (const DriveReport& d : r.drives) {
      if (d.role != "explore") continue;
      const int frames = d.unmapped_status[0] + d.unmapped_status[1] + d.unmapped_status[2] + d.unmapped_status[3];
      absl::StrAppendFormat(&s, "  unmapped aisle, pass %d (round %d, %s): %d frames there, LOCALIZED %d (%.0f %%), "
                                "ODOMETRY_ONLY %d, LOST %d; RMSE/max cm %s\n",
                            ++pass, r.round, d.vehicle_id, frames, d.unmapped_status[1],
                            frames ? 100.0 * d.unmapped_status[1] / frames : 0.0, d.unmapped_status[2],
                            d.unmapped_status[3], Cm(d.unmapped_aisle));
    }
  // Faults.
  if (o.outage_round > 0 && o.outage_round <= static_cast<int>(rep.rounds.size())) {
    const RoundReport& r = rep.rounds[o.outage_round - 1];
    int64_t enq = 0, acked = 0;
    for (const DriveReport& d : r.drives) {
      enq += d.uploads_enqueued;
      acked += d.uploads_acked;
    }
    const DriveReport& d0 = r.drives[0];
    absl::StrAppendFormat(&s, "  server outage in round %d: %s drove %d frames with the map from the cache only, "
                              "%d of them LOCALIZED; uploads enqueued %lld, acked %lld, landed on the server %lld%s\n",
                          r.round, d0.vehicle_id, d0.from_cache_frames, d0.from_cache_localized,
                          static_cast<long long>(enq), static_cast<long long>(acked),
                          static_cast<long long>(r.uploads_landed),
                          enq == acked && acked == r.uploads_landed ? " (each once)" : " (MISMATCH)");
  }
  if (!rep.rounds.empty()) {
    const RoundReport& r = rep.rounds.back();
    absl::StrAppendFormat(&s, "  map size: %.1f KB in %lld tiles for %.3f km of driven ground = %.1f KB/km (target <= 36)\n",
                          r.tile_bytes / 1024.0, static_cast<long long>(r.tiles), r.mapped_route_km,
                          r.mapped_route_km > 0 ? r.tile_bytes / 1024.0 / r.mapped_route_km : 0.0);
  }
  return s;
}

}  // namespace lessmap::fleet
