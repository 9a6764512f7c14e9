// LESS-Map client SDK: the public facade (DESIGN.md section 14). A Session turns a vehicle's
// surround-view frames, IMU and wheel samples into global poses against a prior map of
// ground markings, and (optionally) uploads the keyframe maps it builds to the map server.
//
//   auto session = lessmap::sdk::Session::Create(options);   // calibration + map source
//   session->AddImu(...); session->AddWheel(...);             // in time order
//   session->AddFrame(t, {front, rear, left, right});         // BGR, rig order
//   session->LatestPose();  or  session->SetPoseCallback(...)
//   session->Flush(timeout);                                  // uploads delivered
//
// Frames: world W of the site's map (metres, z up); body B at the rear-axle centre on the
// ground, x forward, y left. Yaw in radians about z. Timestamps: int64 nanoseconds.
//
// Thread safety: every method may be called from any thread; calls are serialized inside
// (one frame at a time). The pose callback runs on the thread that called AddFrame, with no
// internal lock held, so it may call LatestPose() or stats(); it must not call AddFrame.
//
// This header depends only on the standard library, abseil's Status and OpenCV's cv::Mat.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace lessmap::sdk {

enum class PoseStatus {
  kInitializing,  // searching for the initial pose around the hint
  kLocalized,     // this frame registered to the map (valid by overlap)
  kOdometryOnly,  // map registration not valid now; pose carried by odometry
  kLost,          // no valid registration for too long; pose unreliable
};
const char* PoseStatusName(PoseStatus status);

struct Pose {
  int64_t timestamp_ns = 0;
  double x = 0.0;    // world_from_body translation, metres, W
  double y = 0.0;
  double yaw = 0.0;  // radians
  std::array<double, 9> covariance{};  // row-major 3x3 over (x, y, yaw): m^2, rad^2
  PoseStatus status = PoseStatus::kInitializing;
  // The map came from the on-disk tile cache only (server unreachable or not reached yet).
  bool map_from_cache_only = false;
  double overlap = 0.0;  // this frame's overlap ratio with the map, eq. (7)
  int map_lines = 0;     // map lines around the vehicle
};

// The map server as map source.
struct ServerMapOptions {
  std::string address;    // host:port
  std::string token;      // vehicle token (sent as `authorization: Bearer <token>`)
  std::string site;
  int32_t level = 0;      // garage floor
  std::string cache_dir;  // tile cache on disk (offline restart); empty = memory only
};

struct SessionOptions {
  // Directory with rig.yaml and one OCamCalib file per camera.
  std::string calibration_dir;
  // Map source: a local .lmap file, OR (when empty) the server below.
  std::string map_file;
  ServerMapOptions server;
  std::string vehicle_id;
  // Coarse initial pose in W (entrance, GNSS): a few metres and degrees off is fine.
  double initial_x = 0.0;
  double initial_y = 0.0;
  double initial_yaw = 0.0;
  // Map update (DESIGN.md section 12): build keyframe maps from the localized trajectory
  // and upload them. Needs the server map source and queue_dir. The vehicle keeps mapping
  // where it cannot localize (an unmapped aisle: ODOMETRY_ONLY, then LOST), from the pose the
  // odometry carries; those keyframes wait for the next fix, which corrects them along the
  // stretch, and go up with their covariance (the server weighs them by it). The keyframes of
  // a start-up wait until the localizer confirms it (tracked for 20 m) and are dropped when it
  // withdraws it instead (a start on a look-alike; SessionStats::keyframes_withdrawn).
  bool map_update = false;
  std::string queue_dir;            // durable upload queue
  size_t max_pending_uploads = 512;  // beyond: the oldest pending upload is dropped
  int keyframes_per_upload = 5;
  // First visit (DESIGN.md sections 7-9, 12): when the server answers and has no map lines
  // around the initial hint, the session builds the map from its own sensors (odometry,
  // keyframes, loop closure, pose graph) with the hint as the map frame's anchor. Poses are
  // then ODOMETRY_ONLY (the optimized first-visit trajectory) and the keyframes are queued
  // for upload by Flush(), which ends the first visit. Needs map_update.
  bool map_first_visit = false;
  // Heading of the first-visit odometry from registration instead of the gyro (the gyro's bias
  // from standstills either way, as `lessmap map`). Registered heading drifts less when
  // the calibration's rotations are right (e.g. self-calibrated, client_sdk/calibration), and
  // more when they are 0.5 deg off.
  bool first_visit_heading_from_registration = false;
  // Front end: body pitch/roll from the IMU and wheels for the projection to the ground
  // (common/sensor/attitude_estimator.h), as every `lessmap` tool does. (It was off while the
  // fleet test's start-up along its aisle was left to chance; tests/bench/RESULTS.md, fleet.)
  bool imu_attitude = true;
  // Front end: bird's-eye cell size, metres.
  double bev_cell_m = 0.025;
  // Map refreshes and uploads on the thread that calls AddFrame, when the frames' sensor time
  // makes them due, instead of on background threads. A replayed drive then gives the same
  // poses and uploads on every run and machine (evaluation, tests); AddFrame includes the
  // network round trips of the frames where one is due. Flush retries on its caller's thread.
  bool synchronous_network = false;
};

struct SessionStats {
  int64_t frames = 0;
  int64_t localized_frames = 0;
  int64_t keyframes = 0;          // closed keyframes queued for upload
  // Keyframes built from a start-up the localizer withdrew before confirming it (a start on
  // a look-alike): never queued.
  int64_t keyframes_withdrawn = 0;
  // Map update through unlocalized stretches (ODOMETRY_ONLY, LOST): keyframes started there
  // from the pose the odometry carried, and of those, corrected when a fix came back.
  int64_t keyframes_carried = 0;
  int64_t keyframes_corrected = 0;
  // Frames whose map registration passed but moved against the odometry, not taken
  // (LocalizerOptions::map_moved_*: paint the map holds where it was before a repaint).
  int64_t fixes_moved = 0;
  int64_t uploads_enqueued = 0;
  int64_t uploads_acked = 0;
  int64_t uploads_dropped = 0;
  size_t uploads_pending = 0;
  size_t cached_tiles = 0;
  double last_frame_ms = 0.0;     // AddFrame wall time of the last frame
  bool first_visit = false;       // this session maps a first visit (map_first_visit)
  int64_t loops_accepted = 0;     // first visit: loop closures accepted
};

class Session {
 public:
  // Reads the calibration, builds the front end, opens the map source (and the upload queue
  // when map_update). Errors name the missing or bad input.
  static absl::StatusOr<std::unique_ptr<Session>> Create(const SessionOptions& options);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  // gyro rad/s and accel m/s^2 (specific force) in B.
  absl::Status AddImu(int64_t timestamp_ns, const std::array<double, 3>& gyro_radps,
                      const std::array<double, 3>& accel_mps2);
  // Wheel rim speeds, m/s: front-left, front-right, rear-left, rear-right.
  absl::Status AddWheel(int64_t timestamp_ns, const std::array<double, 4>& speeds_mps);
  // One camera frame: CV_8UC3 BGR images of all cameras in rig order (rig.yaml). Feed the
  // IMU and wheel samples up to `timestamp_ns` first. Returns this frame's pose.
  absl::StatusOr<Pose> AddFrame(int64_t timestamp_ns, const std::vector<cv::Mat>& bgr_images);

  // Called after every frame with its pose; replaces any earlier callback (nullptr clears).
  void SetPoseCallback(std::function<void(const Pose&)> callback);
  // The latest frame's pose; nullopt before the first frame.
  std::optional<Pose> LatestPose() const;

  // Closes the open keyframe, queues what is left and waits until the upload queue is empty
  // or `timeout` passed (DEADLINE_EXCEEDED then; the uploads stay queued on disk).
  absl::Status Flush(std::chrono::milliseconds timeout = std::chrono::seconds(10));

  SessionStats stats() const;
  // Human-readable map source ("map file ...", "map server ...").
  std::string DescribeMap() const;

 private:
  struct Impl;
  explicit Session(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace lessmap::sdk
