#include "client_sdk/mapping/map_builder.h"

#include <algorithm>
#include <cmath>

#include "client_sdk/mapping/global_map.h"
#include "common/fusion/log_odds.h"
#include "common/registration/alignment_search.h"
#include "common/registration/overlap.h"

namespace lessmap {

MapBuilderOptions::MapBuilderOptions() {
  // Loop candidates start from drifted poses: a wider gate than frame-to-frame odometry.
  loop_registration.initial_gate_m = 1.0;
  loop_registration.final_gate_m = 0.1;
  loop_registration.gate_shrink_iterations = 6;
  loop_registration.max_iterations = 30;
}

MapBuilder::MapBuilder(MapBuilderOptions options)
    : options_(options), odometry_(options.odometry), local_mapper_(options.local_mapping),
      graph_(options.graph) {}

void MapBuilder::AddFrame(const FrameFeatures& frame, const std::vector<ObservedCell>& observed) {
  const OdometryResult odom = odometry_.ProcessFrame(frame);
  ++stats_.frames;
  stats_.frames_registered += odom.registered;
  if (have_last_) route_m_ += (last_odom_.inverse() * odom.odom_from_body).translation().norm();
  last_odom_ = odom.odom_from_body;
  have_last_ = true;

  // Local mapping in the odometry frame; a closed keyframe means this frame starts a new one.
  const bool had_open = local_mapper_.has_open_keyframe();
  std::optional<LocalKeyframe> closed = local_mapper_.AddFrame(frame, odom.odom_from_body, observed);
  if (closed) CloseKeyframe(static_cast<int>(keyframes_.size()) - 1, std::move(*closed));
  if (!had_open || closed) StartKeyframe(odom);
  const Keyframe& kf = keyframes_.back();
  frames_.push_back({frame.timestamp_ns, static_cast<int>(keyframes_.size()) - 1,
                     kf.odom_pose.inverse() * odom.odom_from_body, odom.odom_from_body});
}

void MapBuilder::StartKeyframe(const OdometryResult& odom) {
  Keyframe kf;
  kf.timestamp_ns = odom.timestamp_ns;
  kf.odom_pose = odom.odom_from_body;
  kf.route_m = route_m_;
  if (keyframes_.empty()) {
    kf.world_pose = odom.odom_from_body;
    graph_.AddNode(kf.world_pose);
  } else {
    const Keyframe& prev = keyframes_.back();
    const SE2 rel = prev.odom_pose.inverse() * kf.odom_pose;
    kf.world_pose = prev.world_pose * rel;
    const int from = static_cast<int>(keyframes_.size()) - 1;
    const int to = graph_.AddNode(kf.world_pose);
    // Odometry factor: drift grows with the distance driven between the two keyframes.
    const double d = std::max(0.05, kf.route_m - prev.route_m);
    const double st = options_.odometry_sigma_per_m * d;
    const double sy = options_.odometry_yaw_sigma_per_m * d;
    graph_.AddOdometry(from, to, rel, Eigen::Vector3d(st * st, st * st, sy * sy).asDiagonal());
    // Gyro factor: the preintegrated yaw between the keyframes, independent of registration.
    const PreintegratedMotion pre = odometry_.Preintegrated(prev.timestamp_ns, kf.timestamp_ns);
    double var = pre.covariance(2, 2);
    int bias_state = -1;
    if (options_.gyro_bias_states) {
      if (bias_state_ < 0 || odometry_.gyro_bias() != bias_state_estimate_) {
        bias_state_ = graph_.AddGyroBias(std::sqrt(odometry_.gyro_bias_variance()));
        bias_state_estimate_ = odometry_.gyro_bias();
      }
      bias_state = bias_state_;
    } else if (options_.gyro_factor_bias_sigma) {
      var = pre.CovarianceWithBias(odometry_.gyro_bias_variance())(2, 2);
    }
    graph_.AddYaw(from, to, pre.delta.yaw(), std::sqrt(std::max(var, 1e-8)), bias_state, pre.d_delta_d_bias(2));
  }
  // The next gyro factor starts here: keep its samples however long the keyframe lasts.
  if (options_.gyro_factor_whole_interval) odometry_.RetainSamplesFrom(kf.timestamp_ns);
  keyframes_.push_back(std::move(kf));
  ++stats_.keyframes;
}

void MapBuilder::CloseKeyframe(int index, LocalKeyframe data) {
  Keyframe& kf = keyframes_[index];
  kf.closed = true;
  kf.fused = data.FusedLines();
  kf.data = std::move(data);
  DetectLoops(index);
}

void MapBuilder::DetectLoops(int index) {
  const Keyframe& cur = keyframes_[index];
  if (cur.data.points.size() < 50) return;
  // Candidates: near in the current estimate, far along the route.
  std::vector<std::pair<double, int>> candidates;
  for (int j = 0; j < index; ++j) {
    const Keyframe& c = keyframes_[j];
    if (!c.closed || c.fused.empty()) continue;
    if (cur.route_m - c.route_m < options_.loop_min_route_separation_m) continue;
    const double dist = (c.world_pose.translation() - cur.world_pose.translation()).norm();
    if (dist < options_.loop_search_radius_m) candidates.push_back({dist, j});
  }
  std::sort(candidates.begin(), candidates.end());
  if (static_cast<int>(candidates.size()) > options_.loop_max_candidates)
    candidates.resize(options_.loop_max_candidates);
  // Keyframes [first, last] around `center` as one submap in `center`'s frame.
  auto submap = [this](int center, int first, int last) {
    std::vector<LineFeature> lines;
    const SE2 center_from_world = keyframes_[center].world_pose.inverse();
    for (int k = std::max(0, first); k <= std::min<int>(last, keyframes_.size() - 1); ++k) {
      const Keyframe& kf = keyframes_[k];
      if (!kf.closed) continue;
      const std::vector<LineFeature> moved = TransformLines(kf.fused, center_from_world * kf.world_pose);
      lines.insert(lines.end(), moved.begin(), moved.end());
    }
    return lines;
  };
  const int reach = options_.loop_submap_keyframes;
  const std::vector<LineFeature> source_lines = submap(index, index - reach, index);
  const std::vector<ContourPoint> source_points =
      PointsAlongLines(source_lines, options_.local_mapping.point_spacing_m);
  bool added = false;
  for (const auto& [dist, j] : candidates) {
    ++stats_.loop_candidates;
    const Keyframe& c = keyframes_[j];
    // The target's neighbours must not reach into the route the source covers.
    const int last = std::min(j + reach, index - reach - 1);
    const std::vector<LineFeature> target_lines = submap(j, j - reach, last);
    const RegistrationTarget target = RegistrationTarget::FromLines(target_lines);
    const OverlapIndex overlap_index(target_lines);
    const SE2 initial = c.world_pose.inverse() * cur.world_pose;
    LoopClosureRecord rec;
    rec.from_keyframe = j;
    rec.to_keyframe = index;
    rec.from_timestamp_ns = c.timestamp_ns;
    rec.to_timestamp_ns = cur.timestamp_ns;
    // The drift since the candidate bounds how far off the initial guess can be: search a
    // window that grows with the route driven in between.
    double separation = cur.route_m - c.route_m;
    if (options_.loop_window_from_last_loop && last_loop_to_ >= 0)
      separation = std::min(separation, (cur.route_m - keyframes_[last_loop_to_].route_m) +
                                            std::abs(c.route_m - keyframes_[last_loop_from_].route_m));
    AlignmentSearchOptions search = options_.loop_search;
    search.radius_m = std::min(options_.loop_max_correction_m,
                               options_.loop_search_radius_per_m * separation + search.step_m);
    search.yaw_range_rad = std::min(options_.loop_max_correction_rad,
                                    options_.loop_search_yaw_per_m * separation + search.yaw_step_rad);
    search.min_overlap = options_.loop_min_overlap;
    const auto found = SearchAlignment(source_points, source_lines, target, overlap_index, initial, search,
                                       options_.loop_registration);
    if (!found || found->registration.degenerate ||
        found->Ambiguous(options_.loop_max_ambiguity) ||
        found->runner_up_score >= options_.loop_max_ambiguity * found->winner_score) {
      loops_.push_back(rec);
      continue;
    }
    const RegistrationResult& r = found->registration;
    rec.overlap = found->overlap;  // eq. (7)-(8): how much of this keyframe merges into the candidate
    rec.from_from_to = r.target_from_source;
    rec.accepted = true;
    loops_.push_back(rec);
    Eigen::Matrix3d cov = r.covariance;
    cov += Eigen::Vector3d(0.02 * 0.02, 0.02 * 0.02, 0.002 * 0.002).asDiagonal();
    graph_.AddLoop(j, index, r.target_from_source, cov);
    ++stats_.loops_accepted;
    last_loop_from_ = j;
    last_loop_to_ = index;
    added = true;
    break;  // one loop per keyframe is enough to pull the graph
  }
  if (added) UpdateWorldPoses();
}

void MapBuilder::UpdateWorldPoses() {
  std::vector<LoopReport> reports;
  if (!graph_.OptimizeRejectingOutliers(&reports)) return;
  stats_.loops_rejected_by_graph = 0;
  for (auto& l : loops_) l.rejected_by_graph = false;  // the last solve's verdict
  for (const LoopReport& rep : reports) {
    if (!rep.rejected) continue;
    ++stats_.loops_rejected_by_graph;
    for (auto& l : loops_)
      if (l.accepted && l.from_keyframe == rep.from && l.to_keyframe == rep.to) l.rejected_by_graph = true;
  }
  for (size_t i = 0; i < keyframes_.size(); ++i) keyframes_[i].world_pose = graph_.node(static_cast<int>(i));
}

void MapBuilder::Finish() {
  std::optional<LocalKeyframe> last = local_mapper_.Flush();
  if (last) CloseKeyframe(static_cast<int>(keyframes_.size()) - 1, std::move(*last));
  UpdateWorldPoses();
}

std::vector<StampedPose> MapBuilder::Trajectory(bool optimized) const {
  std::vector<StampedPose> out;
  out.reserve(frames_.size());
  for (const FrameRecord& f : frames_) {
    StampedPose p;
    p.timestamp_ns = f.timestamp_ns;
    const SE2 pose = optimized ? keyframes_[f.keyframe].world_pose * f.keyframe_from_body : f.odom_from_body;
    p.world_from_body = pose.ToIsometry3();
    out.push_back(p);
  }
  return out;
}

std::vector<MapKeyframe> MapBuilder::Keyframes() const {
  std::vector<MapKeyframe> out;
  for (size_t i = 0; i < keyframes_.size(); ++i) {
    const Keyframe& kf = keyframes_[i];
    if (!kf.closed) continue;
    // The keyframe's world pose: optimized node = world_from_odom * odom_pose.
    const SE2 world_from_odom = kf.world_pose * kf.odom_pose.inverse();
    out.push_back(kf.data.ToMapKeyframe(i, world_from_odom, Eigen::Matrix3d::Identity() * 1e-4, true,
                                        options_.local_mapping.observed_cell_m));
  }
  return out;
}

std::vector<MapLine> MapBuilder::GlobalMap() const {
  std::vector<PlacedKeyframe> placed;
  for (const Keyframe& kf : keyframes_)
    if (kf.closed) placed.push_back({kf.world_pose, &kf.data.batches});
  GlobalMapOptions g;
  g.association = options_.local_mapping.association;
  g.min_log_odds = options_.min_map_log_odds;
  g.min_observations = options_.min_map_observations;
  g.min_line_length_m = options_.min_map_line_length_m;
  return AssembleGlobalMap(placed, g);
}

}  // namespace lessmap
