// The SDK facade: front end -> localizer (odometry + frame-to-map) -> pose; with map update,
// localized frames -> local mapper -> keyframes -> upload queue.
#include "lessmap/session.h"

#include <cmath>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "client_sdk/localization/localizer.h"
#include "client_sdk/mapping/local_mapper.h"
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

  mutable std::mutex mu;  // everything above and below
  std::optional<Pose> latest;
  std::function<void(const Pose&)> callback;
  SessionStats stats;
  // The open keyframe's covariance and validity (taken at its first frame).
  Eigen::Matrix3d open_covariance = Eigen::Matrix3d::Identity() * 1e-4;
  bool open_valid = false;
  uint64_t next_keyframe_id = 1;
  std::vector<MapKeyframe> batch;

  absl::Status QueueKeyframe(const LocalKeyframe& kf) {
    batch.push_back(kf.ToMapKeyframe(next_keyframe_id++, SE2::Identity(), open_covariance, open_valid,
                                     mapper->options().observed_cell_m));
    ++stats.keyframes;
    if (static_cast<int>(batch.size()) >= options.keyframes_per_upload) return SendBatch();
    return absl::OkStatus();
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
    mo.server = {o.server.address, o.server.token};
    mo.site = o.server.site;
    mo.level = o.server.level;
    mo.cache_dir = o.server.cache_dir;
    ASSIGN_OR_RETURN(std::unique_ptr<net::ServerMapSource> source, net::ServerMapSource::Create(mo));
    impl->server_map = source.get();
    impl->map = std::move(source);
  }
  impl->localizer = std::make_unique<Localizer>(impl->map.get());
  impl->localizer->SetInitialHint(SE2(o.initial_x, o.initial_y, o.initial_yaw));

  if (o.map_update) {
    if (!use_server) return absl::InvalidArgumentError("session: map_update needs the server map source");
    if (o.vehicle_id.empty()) return absl::InvalidArgumentError("session: map_update needs vehicle_id");
    if (o.queue_dir.empty()) return absl::InvalidArgumentError("session: map_update needs queue_dir");
    if (o.keyframes_per_upload < 1) return absl::InvalidArgumentError("session: keyframes_per_upload < 1");
    impl->mapper = std::make_unique<LocalMapper>();
    impl->upload_client = std::make_unique<net::MapClient>(net::MapClientOptions{o.server.address, o.server.token});
    net::UploadQueueOptions qo;
    qo.dir = o.queue_dir;
    qo.vehicle_id = o.vehicle_id;
    qo.site = o.server.site;
    qo.level = o.server.level;
    qo.max_pending = o.max_pending_uploads;
    ASSIGN_OR_RETURN(impl->queue, net::UploadQueue::Open(qo, net::MakeServerSender(impl->upload_client.get())));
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
    ASSIGN_OR_RETURN(FrameFeatures features, s.front_end->Process(images, t));
    ASSIGN_OR_RETURN(LocalizationResult r, s.localizer->ProcessFrame(features));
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

    if (s.mapper) {
      // Map update from the fused world trajectory; nothing while initializing or lost.
      if (r.status == LocalizationStatus::kLocalized || r.status == LocalizationStatus::kOdometryOnly) {
        const LocalMapperOptions& mo = s.mapper->options();
        const bool was_open = s.mapper->has_open_keyframe();
        std::optional<LocalKeyframe> closed = s.mapper->AddFrame(
            features, r.world_from_body,
            ObservedCells(s.front_end->last_bev_label(), s.front_end->grid(), mo.observed_cell_m,
                          mo.observed_min_fraction));
        if (closed) RETURN_IF_ERROR(s.QueueKeyframe(*closed));
        if (!was_open || closed) {
          s.open_covariance = r.covariance;
          s.open_valid = r.valid;
        }
        s.open_valid = s.open_valid || r.valid;
      } else if (std::optional<LocalKeyframe> closed = s.mapper->Flush()) {
        RETURN_IF_ERROR(s.QueueKeyframe(*closed));
      }
    }
    ++s.stats.frames;
    s.stats.localized_frames += pose.status == PoseStatus::kLocalized;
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
    if (std::optional<LocalKeyframe> closed = impl_->mapper->Flush()) {
      RETURN_IF_ERROR(impl_->QueueKeyframe(*closed));
    }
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
  return st;
}

std::string Session::DescribeMap() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->map->Describe();
}

}  // namespace lessmap::sdk
