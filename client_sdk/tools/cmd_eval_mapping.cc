// `lessmap eval traj` (ATE and RPE, aligned and not) and `lessmap eval map` (line precision,
// recall and RMS against the world's marking edges). Evaluation only: reads ground truth.
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "client_sdk/tools/commands.h"
#include "common/camera/rig.h"
#include "common/eval/frontend_eval.h"
#include "common/eval/ground_truth.h"
#include "common/eval/map_eval.h"
#include "common/eval/trajectory_metrics.h"
#include "common/frontend/front_end.h"
#include "common/map/map_file.h"

namespace lessmap::tools {
namespace {

struct TrajArgs {
  std::string est, gt;
  double rpe_delta_m = 10.0;
  bool json = false;
};

absl::Status RunEvalTraj(const TrajArgs& a) {
  auto est = ReadTum(a.est);
  if (!est.ok()) return est.status();
  auto gt = ReadTum(a.gt);
  if (!gt.ok()) return gt.status();
  TrajectoryEvalOptions o;
  o.rpe_delta_m = a.rpe_delta_m;
  auto aligned = EvaluateTrajectory(*est, *gt, o);
  if (!aligned.ok()) return aligned.status();
  o.align = false;
  auto raw = EvaluateTrajectory(*est, *gt, o);
  if (!raw.ok()) return raw.status();
  if (a.json) {
    auto j = [](const TrajectoryErrors& e) {
      return nlohmann::json{{"matched", e.matched},       {"length_m", e.length_m},
                            {"ate_rmse_m", e.ate_rmse_m}, {"ate_max_m", e.ate_max_m},
                            {"yaw_rmse_rad", e.yaw_rmse_rad}, {"rpe_trans_rmse_m", e.rpe_trans_rmse_m},
                            {"rpe_yaw_rmse_rad", e.rpe_yaw_rmse_rad}};
    };
    std::cout << nlohmann::json{{"aligned", j(*aligned)}, {"unaligned", j(*raw)}}.dump(2) << "\n";
    return absl::OkStatus();
  }
  std::printf("%-10s %8s %10s %10s %9s %10s %11s %12s\n", "", "matched", "length_m", "ATE_rmse_m",
              "ATE_max_m", "ATE_%len", "yaw_rmse_deg", "RPE_rmse_m");
  for (const auto& [name, e] : {std::pair<const char*, TrajectoryErrors>{"aligned", *aligned}, {"unaligned", *raw}})
    std::printf("%-10s %8zu %10.1f %10.4f %9.4f %9.3f%% %11.3f %12.4f\n", name, e.matched, e.length_m,
                e.ate_rmse_m, e.ate_max_m, 100.0 * e.ate_rmse_m / std::max(e.length_m, 1e-9),
                e.yaw_rmse_rad * 180.0 / M_PI, e.rpe_trans_rmse_m);
  return absl::OkStatus();
}

struct MapEvalArgs {
  std::string map, world, traj, gt, calib;
  double tolerance_m = 0.05;
  bool json = false;
  bool histogram = false;
};

absl::Status RunEvalMap(const MapEvalArgs& a) {
  auto map = ReadMapFile(a.map);
  if (!map.ok()) return map.status();
  auto truth = LoadGroundTruth(a.world);
  if (!truth.ok()) return truth.status();
  std::vector<MapLine> lines;
  for (const Tile& t : map->tiles)
    for (const MapLine& l : t.lines)
      if (!l.tentative) lines.push_back(l);
  // The map frame is the first keyframe's; align it to the world with the trajectories.
  SE2 world_from_map;
  std::vector<StampedPose> route;
  if (!a.gt.empty()) {
    auto gt = ReadTum(a.gt);
    if (!gt.ok()) return gt.status();
    route = *gt;
    if (!a.traj.empty()) {
      auto est = ReadTum(a.traj);
      if (!est.ok()) return est.status();
      auto e = EvaluateTrajectory(*est, *gt);
      if (!e.ok()) return e.status();
      world_from_map = e->alignment;
    }
  }
  MapEvalOptions o;
  o.tolerance_m = a.tolerance_m;
  // Seen edges: the front end's visibility test with the rig of --calib and the default
  // front-end grid, confidence threshold and footprint.
  VisibilityTest visible;
  std::optional<BevStitcher> stitcher;  // the evaluator holds a reference to it
  std::unique_ptr<FrontEndEvaluator> visibility;
  if (!a.calib.empty()) {
    if (route.empty()) return absl::InvalidArgumentError("--calib needs --gt (the route the edges are seen from)");
    auto rig = ReadRig(a.calib);
    if (!rig.ok()) return rig.status();
    const FrontEndOptions fe;
    auto s = BevStitcher::Create(*rig, fe.grid, fe.ipm, fe.stitch);
    if (!s.ok()) return s.status();
    stitcher = std::move(*s);
    visibility = std::make_unique<FrontEndEvaluator>(*truth, *stitcher, *rig, fe.stitch);
    visible = [&](const Eigen::Vector2d& p, const SE2& pose) { return visibility->Visible(p, pose); };
  }
  const MapEvalResult r = EvaluateMap(lines, *truth, world_from_map, route, o, visible);
  if (a.json) {
    nlohmann::json j{{"lines", r.map_lines},
                     {"map_length_m", r.map_length_m},
                     {"reachable_edge_length_m", r.reachable_edge_length_m},
                     {"precision", r.precision},
                     {"recall", r.recall},
                     {"rms_m", r.rms_m}};
    if (visible) {
      j["seen_edge_length_m"] = r.seen_edge_length_m;
      j["seen_recall"] = r.seen_recall();
    }
    if (!route.empty()) {  // bands of distance from the route: only with a route
      j["recall_by_route_distance"] = nlohmann::json::array();
      for (int b = 0; b < MapEvalResult::kRouteBands; ++b) j["recall_by_route_distance"].push_back(r.band_recall(b));
    }
    std::cout << j.dump(2) << "\n";
    return absl::OkStatus();
  }
  std::printf("lines %zu  map length %.1f m  reachable edges %.1f m\n", r.map_lines, r.map_length_m,
              r.reachable_edge_length_m);
  std::printf("precision %.2f%%  recall %.2f%%  rms %.4f m  (tolerance %.3f m)\n", 100 * r.precision,
              100 * r.recall, r.rms_m, a.tolerance_m);
  if (visible)
    std::printf("recall of the edges seen from the route %.2f%% (%.1f m seen, %.0f%% of the reachable)\n",
                100 * r.seen_recall(), r.seen_edge_length_m,
                100 * r.seen_edge_length_m / std::max(r.reachable_edge_length_m, 1e-9));
  if (!route.empty()) {
    const double band = o.reach_m / MapEvalResult::kRouteBands;
    std::printf("recall by distance from the route:");
    for (int b = 0; b < MapEvalResult::kRouteBands; ++b)
      std::printf("  %.0f-%.0f m %.1f%% (%.0f m)", b * band, (b + 1) * band, 100 * r.band_recall(b),
                  r.reachable_band_m[b]);
    std::printf("\n");
  }
  if (a.histogram) {
    std::printf("distance to nearest agreeing counterpart, %% of length (map samples | reachable edge samples):\n");
    for (int b = 0; b < MapEvalResult::kHistogramBins; ++b)
      std::printf("  %s%2d cm  %6.2f %% | %6.2f %%\n", b + 1 == MapEvalResult::kHistogramBins ? ">=" : "< ",
                  b + 1 == MapEvalResult::kHistogramBins ? b : b + 1,
                  100 * r.precision_histogram_m[b] / std::max(r.map_length_m, 1e-9),
                  100 * r.recall_histogram_m[b] / std::max(r.reachable_edge_length_m, 1e-9));
    std::printf("map length beyond tolerance but next to an edge of the opposite side: %.2f %%\n",
                100 * r.wrong_side_m / std::max(r.map_length_m, 1e-9));
  }
  return absl::OkStatus();
}

template <typename Fn, typename Args>
void SetCallback(CLI::App* cmd, const char* name, std::shared_ptr<Args> args, Fn fn) {
  cmd->callback([args, fn, name] {
    const absl::Status st = fn(*args);
    if (!st.ok()) {
      std::cerr << "lessmap eval " << name << ": " << st.message() << "\n";
      throw CLI::RuntimeError(kExitFailure);
    }
  });
}

}  // namespace

void RegisterEvalMappingCommands(CLI::App* eval) {
  {
    auto* cmd = eval->add_subcommand("traj", "ATE and RPE of a trajectory against ground truth (TUM files)");
    auto args = std::make_shared<TrajArgs>();
    cmd->add_option("--est", args->est, "Estimated trajectory (TUM)")->required();
    cmd->add_option("--gt", args->gt, "Ground-truth trajectory (TUM)")->required();
    cmd->add_option("--rpe-delta", args->rpe_delta_m, "RPE segment length in metres")->check(CLI::PositiveNumber);
    cmd->add_flag("--json", args->json, "JSON output");
    SetCallback(cmd, "traj", args, RunEvalTraj);
  }
  {
    auto* cmd = eval->add_subcommand("map", "Map line precision, recall and RMS against the world's marking edges");
    auto args = std::make_shared<MapEvalArgs>();
    cmd->add_option("--map", args->map, "Map file (.lmap)")->required();
    cmd->add_option("--world", args->world, "Ground-truth world (world.geojson)")->required();
    cmd->add_option("--traj", args->traj, "Estimated trajectory in the map frame (aligns map to world)");
    cmd->add_option("--gt", args->gt, "Ground-truth trajectory (reachable edges; alignment)");
    cmd->add_option("--calib", args->calib,
                    "Calibration folder (rig.yaml): also score recall over the edges its cameras saw "
                    "from the --gt route (the front end's visibility test)");
    cmd->add_option("--tolerance", args->tolerance_m, "Distance tolerance in metres")->check(CLI::PositiveNumber);
    cmd->add_flag("--json", args->json, "JSON output");
    cmd->add_flag("--histogram", args->histogram, "Also print distance histograms (diagnostics)");
    SetCallback(cmd, "map", args, RunEvalMap);
  }
}

}  // namespace lessmap::tools
