// The SDK facade: front end -> localizer (odometry + frame-to-map) -> pose; with map update,
// localized frames -> local mapper -> keyframes -> upload queue.
#include "lessmap/session.h"

#include <algorithm>
#include <cmath>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "client_sdk/localization/localizer.h"
#include "client_sdk/mapping/local_mapper.h"
#include "client_sdk/mapping/map_builder.h"
#include "client_sdk/mapping/pose_graph.h"
#include "client_sdk/net/map_client.h"
#include "client_sdk/net/server_map_source.h"
#include "client_sdk/net/upload_queue.h"
#include "common/camera/rig.h"
#include "common/frontend/front_end.h"
#include "common/util/status_macros.h"

namespace lessmap::sdk {

const char* PoseStatusName(PoseStatus s) {
  switch (s) {
    case PoseStatus::kInitializing: return "INITIALIZING";
    case PoseStatus::kLocalized: return "LOCALIZED";
    case PoseStatus::kOdometryOnly: return "ODOMETRY_ONLY";
    case PoseStatus::kLost: return "LOST";
  }
  return "?";
}

// synchronous_network: sensor time between two upload attempts while the server refuses.
constexpr int64_t kSynchronousUploadRetryNs = 500'000'000;

struct Session::Impl {
  SessionOptions options;
  Rig rig;
  std::unique_ptr<FrontEnd> front_end;
  std::unique_ptr<MapSource> map;
  net::ServerMapSource* server_map = nullptr;  // map, when it is the server
  std::unique_ptr<Localizer> localizer;
  std::unique_ptr<LocalMapper> mapper;
  std::unique_ptr<net::MapClient> upload_client;
  std::unique_ptr<net::UploadQueue> queue;
  // First visit: the map is built from the vehicle's own sensors, anchored at the hint.
  std::unique_ptr<MapBuilder> first_visit;
  SE2 hint;
  bool first_visit_done = false;

  mutable std::mutex mu;  // everything above and below
  std::optional<Pose> latest;
  std::function<void(const Pose&)> callback;
  SessionStats stats;
  // The open keyframe's covariance and validity (taken at its first frame), whether its first
  // frame had no valid fix (it belongs to an unlocalized stretch) and where on the stretch.
  Eigen::Matrix3d open_covariance = Eigen::Matrix3d::Identity() * 1e-4;
  bool open_valid = false;
  bool open_held = false;
  double open_s_m = 0.0;
  uint64_t next_keyframe_id = 1;
  std::vector<MapKeyframe> batch;
  int64_t upload_due_ns = 0;  // synchronous_network: sensor time of the next upload attempt

  // Map update through unlocalized stretches (ODOMETRY_ONLY, LOST: an unmapped aisle, a
  // repainted area): the vehicle keeps mapping from the pose the odometry carries. Keyframes
  // that start without a valid fix are held with that pose; when a fix comes back, a pose
  // graph from the last fix before the stretch through the held keyframes to the fix after
  // it (odometry factors) corrects them, as the paper's factor graph gives a continuous
  // trajectory, and they are queued with the covariance left at their place on the stretch.
  // A drive that ends (or holds too many) queues them as carried, covariance grown with the
  // distance. The pose reported for the frames is not changed: their status stays honest.
  struct Held {
    LocalKeyframe kf;
    Eigen::Matrix3d covariance;
    double s_m;  // distance from the stretch's start to the keyframe's first frame
  };
  static constexpr size_t kMaxHeld = 200;  // ~400 m of keyframes
  bool have_fix = false;                   // a valid fix since the start
  SE2 last_fix;                            // pose of the last frame with a valid fix
  bool in_stretch = false;
  double stretch_m = 0.0;                  // driven since the stretch's start (carried path)
  SE2 last_pose;                           // the previous frame's pose
  std::vector<Held> held;

  // A start-up on probation (DESIGN.md section 12): until the localizer confirms it, the
  // keyframes built from it wait here, so a start on a look-alike that the localizer
  // withdraws a few metres later uploads nothing (fleet lot 3, tests/bench/RESULTS.md,
  // session 15: two such starts in one round put a copy of the lot's start 0.3 m aside).
  int start_id = 0;
  bool start_confirmed = false;
  std::vector<MapKeyframe> probation;

  absl::Status QueueKeyframe(const LocalKeyframe& kf, const Eigen::Matrix3d& covariance, bool valid) {
    MapKeyframe m = kf.ToMapKeyframe(next_keyframe_id++, SE2::Identity(), covariance, valid,
                                     mapper->options().observed_cell_m);
    if (!start_confirmed) {
      probation.push_back(std::move(m));
      return absl::OkStatus();
    }
    return Batch(std::move(m));
  }
  absl::Status Batch(MapKeyframe kf) {
    batch.push_back(std::move(kf));
    ++stats.keyframes;
    if (static_cast<int>(batch.size()) >= options.keyframes_per_upload) return SendBatch();
    return absl::OkStatus();
  }
  // The start-up stands: its keyframes go out in their order.
  absl::Status ReleaseProbation() {
    std::vector<MapKeyframe> kfs = std::move(probation);
    probation.clear();
    for (MapKeyframe& kf : kfs) RETURN_IF_ERROR(Batch(std::move(kf)));
    return absl::OkStatus();
  }
  // Tracking ended (a withdrawn start-up, a new hint): the open keyframe and the held ones
  // hang from a pose that no longer counts. Kept when the start-up had been confirmed (a new
  // hint after it), dropped with the probation keyframes when not.
  absl::Status EndStart() {
    std::optional<LocalKeyframe> closed = mapper->Flush();
    if (start_confirmed) {
      if (closed) RETURN_IF_ERROR(Closed(*closed));
    } else {
      stats.keyframes_withdrawn += static_cast<int64_t>(probation.size() + held.size()) + (closed ? 1 : 0);
      probation.clear();
    }
    held.clear();
    in_stretch = false;
    have_fix = false;
    start_confirmed = false;
    return absl::OkStatus();
  }
  absl::Status Closed(const LocalKeyframe& kf) {
    if (open_held && in_stretch) {
      held.push_back({kf, open_covariance, open_s_m});
      ++stats.keyframes_carried;
      if (held.size() > kMaxHeld) {
        RETURN_IF_ERROR(QueueKeyframe(held.front().kf, held.front().covariance, false));
        held.erase(held.begin());
      }
      return absl::OkStatus();
    }
    return QueueKeyframe(kf, open_covariance, open_valid);
  }
  // Queues the held keyframes as carried (no fix came back).
  absl::Status QueueHeld() {
    for (const Held& h : held) RETURN_IF_ERROR(QueueKeyframe(h.kf, h.covariance, false));
    held.clear();
    return absl::OkStatus();
  }
  // A fix came back: `predicted` is where the odometry carried this frame, `fix` where the
  // map puts it. Corrects the held keyframes and queues them.
  absl::Status ResolveStretch(const SE2& predicted, const SE2& fix, const Eigen::Matrix3d& fix_cov) {
    in_stretch = false;
    if (held.empty()) return absl::OkStatus();
    const double total = std::max(stretch_m, 1e-3);
    const SE2 jump = predicted.inverse() * fix;
    // A jump larger than the odometry could have drifted is not trusted to bend the stretch.
    if (jump.translation().norm() > 0.5 + 0.05 * total || std::abs(jump.yaw()) > 0.05 + 0.003 * total)
      return QueueHeld();
    const LocalizerOptions lo;
    auto motion_cov = [&](double d) {
      d = std::max(0.05, d);
      const double st = lo.odometry_sigma_per_m * d, sy = lo.odometry_yaw_sigma_per_m * d + 1e-4;
      return Eigen::Matrix3d(Eigen::Vector3d(st * st, st * st, sy * sy).asDiagonal());
    };
    PoseGraph graph;
    graph.AddNode(last_fix);
    graph.SetConstant(0);
    SE2 prev = last_fix;
    double prev_s = 0.0;
    for (const Held& h : held) {
      const int i = graph.AddNode(h.kf.frame_from_keyframe);
      graph.AddOdometry(i - 1, i, prev.inverse() * h.kf.frame_from_keyframe, motion_cov(h.s_m - prev_s));
      prev = h.kf.frame_from_keyframe;
      prev_s = h.s_m;
    }
    const int end = graph.AddNode(predicted);
    graph.AddOdometry(end - 1, end, prev.inverse() * predicted, motion_cov(total - prev_s));
    graph.AddPrior(end, fix, fix_cov);
    if (!graph.Optimize()) return QueueHeld();
    for (size_t k = 0; k < held.size(); ++k) {
      Held& h = held[k];
      h.kf.frame_from_keyframe = graph.node(static_cast<int>(k) + 1);
      // Pinned at both ends: a drift that grew steadily along the stretch (a heading error)
      // is left largest in the middle, a quarter of the drift at the end (s (S - s) / S).
      const double s_m = std::clamp(h.s_m, 0.0, total);
      const double d = s_m * (total - s_m) / total;
      const double sd = lo.odometry_sigma_per_m * d + 0.02, sy = lo.odometry_yaw_sigma_per_m * d + 0.003;
      h.covariance = Eigen::Vector3d(sd * sd, sd * sd, sy * sy).asDiagonal();
      ++stats.keyframes_corrected;
    }
    return QueueHeld();
  }
  // Map update with one localized (or carried) frame.
  absl::Status MapFrame(const FrameFeatures& features, const LocalizationResult& r,
                        const std::vector<ObservedCell>& observed) {
    const double step = have_fix ? (r.predicted.translation() - last_pose.translation()).norm() : 0.0;
    if (r.valid && in_stretch) {
      // The frames before this one belong to the stretch: close its open keyframe first.
      stretch_m += step;
      if (std::optional<LocalKeyframe> closed = mapper->Flush()) RETURN_IF_ERROR(Closed(*closed));
      RETURN_IF_ERROR(ResolveStretch(r.predicted, r.world_from_body, r.covariance));
    } else if (!r.valid && have_fix) {
      if (!in_stretch) {
        in_stretch = true;
        stretch_m = 0.0;
      }
      stretch_m += step;
    }
    const bool was_open = mapper->has_open_keyframe();
    std::optional<LocalKeyframe> closed = mapper->AddFrame(features, r.world_from_body, observed);
    if (closed) RETURN_IF_ERROR(Closed(*closed));
    if (!was_open || closed) {
      open_covariance = r.covariance;
      open_valid = r.valid;
      open_held = !r.valid && in_stretch;
      open_s_m = stretch_m;
    }
    open_valid = open_valid || r.valid;
    if (r.valid) {
      have_fix = true;
      last_fix = r.world_from_body;
    }
    last_pose = r.world_from_body;
    return absl::OkStatus();
  }
  // The first visit's keyframes (optimized poses, builder frame = body at the first frame)
  // moved into the map frame anchored at the hint, in uploads of keyframes_per_upload.
  absl::Status QueueFirstVisit() {
    if (!first_visit || first_visit_done) return absl::OkStatus();
    first_visit_done = true;
    first_visit->Finish();
    for (MapKeyframe kf : first_visit->Keyframes()) {
      kf.id = next_keyframe_id++;
      kf.world_from_keyframe = hint * kf.world_from_keyframe;
      kf.valid = false;  // not localized against a map
      if (!kf.observed.empty()) kf.observed = MoveMask(kf.observed, hint);
      batch.push_back(std::move(kf));
      ++stats.keyframes;
      if (static_cast<int>(batch.size()) >= options.keyframes_per_upload) RETURN_IF_ERROR(SendBatch());
    }
    return SendBatch();
  }
  // The mask's seen cells moved by `world_from_frame` (cell centres, as ToMapKeyframe does).
  static ObservedMask MoveMask(const ObservedMask& m, const SE2& world_from_frame) {
    std::vector<Eigen::Vector2d> seen;
    Eigen::AlignedBox2d box;
    for (int32_t r = 0; r < m.height; ++r)
      for (int32_t c = 0; c < m.width; ++c) {
        const Eigen::Vector2d centre = m.origin + m.cell_size_m * Eigen::Vector2d(c + 0.5, r + 0.5);
        if (!m.Observed(centre)) continue;
        seen.push_back(world_from_frame * centre);
        box.extend(seen.back());
      }
    if (seen.empty()) return ObservedMask();
    const Eigen::Vector2d pad(m.cell_size_m, m.cell_size_m);
    ObservedMask out = ObservedMask::Covering(box.min() - pad, box.max() + pad, m.cell_size_m);
    for (const Eigen::Vector2d& w : seen) {
      const Eigen::Vector2d rel = (w - out.origin) / m.cell_size_m;
      out.Set(static_cast<int32_t>(std::floor(rel.x())), static_cast<int32_t>(std::floor(rel.y())), true);
    }
    return out;
  }
  absl::Status SendBatch() {
    if (batch.empty()) return absl::OkStatus();
    auto id = queue->Enqueue(batch);
    batch.clear();
    if (!id.ok()) return id.status();
    ++stats.uploads_enqueued;
    return absl::OkStatus();
  }
};

Session::Session(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Session::~Session() = default;

absl::StatusOr<std::unique_ptr<Session>> Session::Create(const SessionOptions& o) {
  auto impl = std::make_unique<Impl>();
  impl->options = o;
  if (o.calibration_dir.empty()) return absl::InvalidArgumentError("session: calibration_dir is empty");
  auto rig = ReadRig(o.calibration_dir);
  if (!rig.ok()) {
    return absl::Status(rig.status().code(),
                        absl::StrCat("session: calibration ", o.calibration_dir, ": ", rig.status().message()));
  }
  impl->rig = std::move(*rig);

  SegmenterOptions so;
  so.name = "classical";
  ASSIGN_OR_RETURN(std::unique_ptr<Segmenter> segmenter, CreateSegmenter(so));
  FrontEndOptions fo;
  fo.grid.cell_m = o.bev_cell_m;
  ASSIGN_OR_RETURN(FrontEnd front_end, FrontEnd::Create(impl->rig, fo, std::move(segmenter)));
  impl->front_end = std::make_unique<FrontEnd>(std::move(front_end));

  const bool use_server = o.map_file.empty();
  // The map server's client options, for the tile fetcher and the upload sender alike.
  net::MapClientOptions client{o.server.address, o.server.token};
  client.fresh_channel_after_unavailable = o.synchronous_network;
  if (!use_server) {
    auto map = OpenFileMapSource(o.map_file);
    if (!map.ok()) {
      return absl::Status(map.status().code(),
                          absl::StrCat("session: map file ", o.map_file, ": ", map.status().message()));
    }
    impl->map = std::move(*map);
  } else {
    if (o.server.address.empty() || o.server.site.empty()) {
      return absl::InvalidArgumentError("session: set map_file, or server.address and server.site");
    }
    net::ServerMapSourceOptions mo;
    mo.server = client;
    mo.site = o.server.site;
    mo.level = o.server.level;
    mo.cache_dir = o.server.cache_dir;
    if (o.synchronous_network) mo.mode = net::FetchMode::kCallerThread;
    ASSIGN_OR_RETURN(std::unique_ptr<net::ServerMapSource> source, net::ServerMapSource::Create(mo));
    impl->server_map = source.get();
    impl->map = std::move(source);
  }
  // The wheels' scale is learned from the gyro in turns, with this vehicle's axle geometry.
  const WheelScaleOptions wheel_scale = WheelScaleOptions().WithAxles(impl->rig.track_m, impl->rig.wheelbase_m);
  LocalizerOptions lo;
  lo.odometry.wheel_scale = wheel_scale;
  impl->localizer = std::make_unique<Localizer>(impl->map.get(), lo);
  impl->localizer->SetInitialHint(SE2(o.initial_x, o.initial_y, o.initial_yaw));

  if (o.map_update) {
    if (!use_server) return absl::InvalidArgumentError("session: map_update needs the server map source");
    if (o.vehicle_id.empty()) return absl::InvalidArgumentError("session: map_update needs vehicle_id");
    if (o.queue_dir.empty()) return absl::InvalidArgumentError("session: map_update needs queue_dir");
    if (o.keyframes_per_upload < 1) return absl::InvalidArgumentError("session: keyframes_per_upload < 1");
    impl->mapper = std::make_unique<LocalMapper>();
    impl->upload_client = std::make_unique<net::MapClient>(client);
    net::UploadQueueOptions qo;
    qo.dir = o.queue_dir;
    qo.vehicle_id = o.vehicle_id;
    qo.site = o.server.site;
    qo.level = o.server.level;
    qo.max_pending = o.max_pending_uploads;
    qo.start_sender = !o.synchronous_network;
    ASSIGN_OR_RETURN(impl->queue, net::UploadQueue::Open(qo, net::MakeServerSender(impl->upload_client.get())));
  }
  // The map around the hint before the first frame (the localizer's start-up search runs at
  // the hint, so the map must be there while the vehicle still is); offline: the cache.
  bool fetched = false;
  if (impl->server_map) {
    fetched = impl->server_map->Fetch(Eigen::Vector2d(o.initial_x, o.initial_y),
                                      LocalizerOptions{}.map_radius_m * std::sqrt(2.0) + 8.0).ok();
  }
  if (o.map_first_visit) {
    if (!o.map_update) return absl::InvalidArgumentError("session: map_first_visit needs map_update");
    // Only an answer of the server (not the cache) with no lines means a first visit.
    const Eigen::Vector2d at(o.initial_x, o.initial_y);
    const double radius = LocalizerOptions{}.map_radius_m;
    if (fetched) {
      auto view = impl->map->Query(at, radius);
      if (view.ok() && view->lines.empty()) {
        MapBuilderOptions mb;
        mb.odometry.yaw_from_gyro = !o.first_visit_heading_from_registration;
        mb.odometry.wheel_scale = wheel_scale;
        // The gyro bias from standstills (MapBuilderOptions' default, as `lessmap map`): the
        // graph's gyro factors then hold the heading where registration drifts.
        impl->first_visit = std::make_unique<MapBuilder>(mb);
        impl->hint = SE2(o.initial_x, o.initial_y, o.initial_yaw);
        impl->stats.first_visit = true;
      }
    }
  }
  return std::unique_ptr<Session>(new Session(std::move(impl)));
}

absl::Status Session::AddImu(int64_t t, const std::array<double, 3>& g, const std::array<double, 3>& a) {
  ImuSample s;
  s.timestamp_ns = t;
  s.gyro_radps = {g[0], g[1], g[2]};
  s.accel_mps2 = {a[0], a[1], a[2]};
  if (!s.gyro_radps.allFinite() || !s.accel_mps2.allFinite()) return absl::InvalidArgumentError("imu: not finite");
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->localizer->AddImu(s);
  if (impl_->first_visit) impl_->first_visit->AddImu(s);
  if (impl_->options.imu_attitude) impl_->front_end->AddImu(s);  // body pitch/roll for the projection
  return absl::OkStatus();
}

absl::Status Session::AddWheel(int64_t t, const std::array<double, 4>& v) {
  WheelSample s;
  s.timestamp_ns = t;
  s.speed_mps = v;
  for (double x : v)
    if (!std::isfinite(x)) return absl::InvalidArgumentError("wheel: not finite");
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->localizer->AddWheel(s);
  if (impl_->first_visit) impl_->first_visit->AddWheel(s);
  if (impl_->options.imu_attitude) impl_->front_end->AddWheel(s);
  return absl::OkStatus();
}

absl::StatusOr<Pose> Session::AddFrame(int64_t t, const std::vector<cv::Mat>& images) {
  std::function<void(const Pose&)> callback;
  Pose pose;
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    Impl& s = *impl_;
    if (images.size() != s.rig.cameras.size()) {
      return absl::InvalidArgumentError(absl::StrCat("frame: ", images.size(), " images, the rig has ",
                                                     s.rig.cameras.size(), " cameras"));
    }
    for (size_t i = 0; i < images.size(); ++i)
      if (images[i].empty() || images[i].type() != CV_8UC3)
        return absl::InvalidArgumentError(absl::StrCat("frame: image ", i, " is not CV_8UC3 BGR"));
    const auto start = std::chrono::steady_clock::now();
    if (s.server_map) s.server_map->AdvanceClock(t);  // map refreshes follow sensor time
    ASSIGN_OR_RETURN(FrameFeatures features, s.front_end->Process(images, t));
    LocalizationResult r;
    if (s.first_visit && !s.first_visit_done) {
      // First visit: no map to register to; the builder's optimized pose, moved to the hint.
      const LocalMapperOptions mo;
      s.first_visit->AddFrame(features, ObservedCells(*s.front_end, mo));
      const std::vector<StampedPose> traj = s.first_visit->Trajectory(true);
      r.timestamp_ns = t;
      r.world_from_body = s.hint * SE2::FromIsometry3(traj.back().world_from_body);
      r.status = LocalizationStatus::kOdometryOnly;
      const double sd = 0.02 + 0.001 * s.first_visit->stats().frames;  // drift grows with the route
      r.covariance = Eigen::Vector3d(sd * sd, sd * sd, 1e-4).asDiagonal();
    } else {
      ASSIGN_OR_RETURN(r, s.localizer->ProcessFrame(features));
    }
    pose.timestamp_ns = t;
    pose.x = r.world_from_body.x();
    pose.y = r.world_from_body.y();
    pose.yaw = r.world_from_body.yaw();
    for (int i = 0; i < 9; ++i) pose.covariance[i] = r.covariance(i / 3, i % 3);
    switch (r.status) {
      case LocalizationStatus::kInitializing: pose.status = PoseStatus::kInitializing; break;
      case LocalizationStatus::kLocalized: pose.status = PoseStatus::kLocalized; break;
      case LocalizationStatus::kOdometryOnly: pose.status = PoseStatus::kOdometryOnly; break;
      case LocalizationStatus::kLost: pose.status = PoseStatus::kLost; break;
    }
    pose.map_from_cache_only = s.server_map != nullptr && !s.server_map->server_reachable();
    pose.overlap = r.overlap;
    pose.map_lines = r.map_lines;

    if (s.mapper && !s.first_visit) {
      // Map update from the fused world trajectory, localized or carried by the odometry
      // through an unlocalized stretch; nothing while initializing.
      if (r.status == LocalizationStatus::kInitializing) {
        if (s.start_id != 0) RETURN_IF_ERROR(s.EndStart());
        s.start_id = 0;
      } else {
        // A start-up the localizer withdrew and replaced within one frame.
        if (r.start_id != s.start_id && s.start_id != 0) RETURN_IF_ERROR(s.EndStart());
        s.start_id = r.start_id;
        s.start_confirmed = r.start_confirmed;
        if (s.start_confirmed && !s.probation.empty()) RETURN_IF_ERROR(s.ReleaseProbation());
        const LocalMapperOptions& mo = s.mapper->options();
        RETURN_IF_ERROR(s.MapFrame(features, r, ObservedCells(*s.front_end, mo)));
      }
    }
    if (s.queue && s.options.synchronous_network && t >= s.upload_due_ns && s.queue->pending() > 0 &&
        !s.queue->SendPending()) {
      s.upload_due_ns = t + kSynchronousUploadRetryNs;
    }
    ++s.stats.frames;
    s.stats.localized_frames += pose.status == PoseStatus::kLocalized;
    s.stats.fixes_moved += r.map_moved;
    s.stats.last_frame_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    s.latest = pose;
    callback = s.callback;
  }
  if (callback) callback(pose);
  return pose;
}

void Session::SetPoseCallback(std::function<void(const Pose&)> callback) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->callback = std::move(callback);
}

std::optional<Pose> Session::LatestPose() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->latest;
}

absl::Status Session::Flush(std::chrono::milliseconds timeout) {
  net::UploadQueue* queue = nullptr;
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    if (!impl_->mapper) return absl::OkStatus();
    RETURN_IF_ERROR(impl_->QueueFirstVisit());
    if (std::optional<LocalKeyframe> closed = impl_->mapper->Flush()) {
      RETURN_IF_ERROR(impl_->Closed(*closed));
    }
    RETURN_IF_ERROR(impl_->QueueHeld());  // no fix came back: as carried
    // The drive ends (or pauses) before its start-up was confirmed, and it was not
    // withdrawn: it stands. The next frame, if any, takes the localizer's word again.
    impl_->start_confirmed = true;
    RETURN_IF_ERROR(impl_->ReleaseProbation());
    RETURN_IF_ERROR(impl_->SendBatch());
    queue = impl_->queue.get();
  }
  if (!queue->Flush(timeout)) {
    return absl::DeadlineExceededError(absl::StrCat("flush: ", queue->pending(),
                                                    " uploads still pending (kept on disk)"));
  }
  return absl::OkStatus();
}

SessionStats Session::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  SessionStats st = impl_->stats;
  if (impl_->queue) {
    const net::UploadQueueStats q = impl_->queue->stats();
    st.uploads_acked = q.acked;
    st.uploads_dropped = q.dropped;
    st.uploads_pending = q.pending;
  }
  if (impl_->server_map) st.cached_tiles = impl_->server_map->cache().size();
  if (impl_->first_visit) st.loops_accepted = impl_->first_visit->stats().loops_accepted;
  return st;
}

std::string Session::DescribeMap() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->map->Describe();
}

}  // namespace lessmap::sdk
