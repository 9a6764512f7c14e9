// The first visit to a lot builds its map from the vehicle's own sensors (DESIGN.md sections
// 7-10, paper III-D to III-F). Per frame:
//   odometry      -> frame pose in the odometry frame (registration + wheels + gyro);
//   local mapping -> the frame's lines join the current keyframe's batches (eq. (6));
//   keyframing    -> a new keyframe when motion exceeds a threshold; it becomes a pose-graph
//                    node with odometry and gyro-yaw factors;
//   loop closure  -> earlier keyframes near the new one and far along the route are
//                    registered to it; accepted by the overlap ratio (eq. (7)-(8)); the graph
//                    is re-solved with robust loop factors.
// Finish() assembles the global map: keyframe batches moved by the optimized poses and merged
// with the same batch logic.
//
// Frames: world W = the body frame at the first frame. Thread safety: not thread safe.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "client_sdk/mapping/local_mapper.h"
#include "client_sdk/mapping/pose_graph.h"
#include "client_sdk/odometry/odometry.h"
#include "common/registration/alignment_search.h"
#include "common/geometry/features.h"
#include "common/io/tum.h"
#include "common/map/keyframe.h"
#include "common/map/map_line.h"

namespace lessmap {

struct MapBuilderOptions {
  OdometryOptions odometry;
  LocalMapperOptions local_mapping;
  // Loop closure.
  double loop_search_radius_m = 8.0;
  double loop_min_route_separation_m = 25.0;
  int loop_max_candidates = 3;
  double loop_min_overlap = 0.55;
  // Search window around the drifted guess: grows with the route between the keyframes,
  // capped by the largest correction a loop may make.
  double loop_search_radius_per_m = 0.02;
  double loop_search_yaw_per_m = 0.002;
  double loop_max_correction_m = 4.0;
  double loop_max_correction_rad = 0.3;
  // Repeating scenes: a loop is refused when a different alignment (another slot of the row)
  // overlaps nearly as well, runner-up >= this fraction of the winner's overlap.
  double loop_max_ambiguity = 0.9;
  // After an accepted loop the graph holds both ends: the next candidates' window grows with
  // the route since that loop (on both sides), not with the whole separation.
  bool loop_window_from_last_loop = false;
  // Loop submaps: the candidate's target holds its neighbours within this many keyframes on
  // either side, the source the current keyframe and as many before it (relative poses from
  // the graph, locally accurate), so a slot row's ends and crossings disambiguate the match.
  int loop_submap_keyframes = 3;
  // Gyro factors over keyframes longer than the odometry's 2 s sample buffer integrate their
  // whole interval (the odometry retains the samples since the last node): a truncated yaw
  // with the sigma of a consumer gyro would hold the graph to a wrong heading.
  bool gyro_factor_whole_interval = true;
  // The bias estimate's error as a state of the graph, one per span in which the odometry
  // held one estimate (a standstill starts a new one), prior sigma the odometry's bias sigma
  // then. The gyro factors of a span share it (their error is common, not independent);
  // their sigma is the white noise. tests/bench/RESULTS.md, mapping (session 8).
  bool gyro_bias_states = true;
  // Without bias states: the gyro factors' sigma also holds the bias's uncertainty over
  // their interval, each factor on its own.
  bool gyro_factor_bias_sigma = true;
  AlignmentSearchOptions loop_search;
  RegistrationOptions loop_registration;  // defaults widened in the constructor
  // Pose graph.
  PoseGraphOptions graph;
  // Drift model of the odometry edges: sigma per metre travelled (translation, yaw).
  double odometry_sigma_per_m = 0.01;
  double odometry_yaw_sigma_per_m = 0.002;
  // Global map: lines kept when their log-odds and observations pass these.
  double min_map_log_odds = 3.0;
  int min_map_observations = 5;  // 3 -> 5: 10-15 % fewer tile bytes, precision +1 pt, recall -0.6 pt at most
  double min_map_line_length_m = 0.15;

  MapBuilderOptions();
};

struct LoopClosureRecord {
  int from_keyframe = 0, to_keyframe = 0;
  // Keyframe start times (a keyframe's frame is the body frame at its start) and, when
  // accepted, the registered from_keyframe_from_to_keyframe: what an oracle test checks.
  int64_t from_timestamp_ns = 0, to_timestamp_ns = 0;
  SE2 from_from_to;
  double overlap = 0.0;
  bool accepted = false;   // passed registration and overlap tests
  bool rejected_by_graph = false;
};

struct MapBuilderStats {
  int frames = 0;
  int frames_registered = 0;
  int keyframes = 0;
  int loop_candidates = 0;
  int loops_accepted = 0;
  int loops_rejected_by_graph = 0;
};

class MapBuilder {
 public:
  explicit MapBuilder(MapBuilderOptions options = {});

  void AddImu(const ImuSample& s) { odometry_.AddImu(s); }
  void AddWheel(const WheelSample& s) { odometry_.AddWheel(s); }
  const Odometry& odometry() const { return odometry_; }
  // One frame's features (body frame), after the IMU and wheel samples up to its time, and
  // optionally the body-frame cells it saw (ObservedCells), for the keyframes' masks.
  void AddFrame(const FrameFeatures& frame, const std::vector<ObservedCell>& observed_cells = {});
  // Closes the last keyframe and solves the graph a last time.
  void Finish();

  // Per-frame world_from_body after optimization (`optimized` = false: odometry only).
  std::vector<StampedPose> Trajectory(bool optimized = true) const;
  // The global map: merged keyframe batches in W.
  std::vector<MapLine> GlobalMap() const;
  // Keyframes as uploads for the server (lines in the keyframe frame, world poses).
  std::vector<MapKeyframe> Keyframes() const;

  const MapBuilderStats& stats() const { return stats_; }
  const std::vector<LoopClosureRecord>& loop_closures() const { return loops_; }

 private:
  struct Keyframe {
    int64_t timestamp_ns = 0;
    SE2 odom_pose;           // odometry frame
    SE2 world_pose;          // optimized
    double route_m = 0.0;    // distance driven when it was created
    bool closed = false;
    LocalKeyframe data;      // batches and points, once closed
    std::vector<LineFeature> fused;
  };
  struct FrameRecord {
    int64_t timestamp_ns;
    int keyframe;
    SE2 keyframe_from_body;
    SE2 odom_from_body;
  };

  void StartKeyframe(const OdometryResult& odom);
  void CloseKeyframe(int index, LocalKeyframe data);
  void DetectLoops(int index);
  void UpdateWorldPoses();

  MapBuilderOptions options_;
  Odometry odometry_;
  LocalMapper local_mapper_;
  PoseGraph graph_;
  std::vector<Keyframe> keyframes_;
  std::vector<FrameRecord> frames_;
  std::vector<LoopClosureRecord> loops_;
  MapBuilderStats stats_;
  double route_m_ = 0.0;
  int last_loop_from_ = -1, last_loop_to_ = -1;  // keyframes of the last accepted loop
  int bias_state_ = -1;              // graph bias state of the current span (gyro_bias_states)
  double bias_state_estimate_ = 0.0;  // the odometry's bias estimate over that span
  SE2 last_odom_;
  bool have_last_ = false;
};

}  // namespace lessmap
