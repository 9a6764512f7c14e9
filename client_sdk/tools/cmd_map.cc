// `lessmap map DATASET --out DIR`: builds the map of a first visit from the vehicle's own
// sensors (front end, odometry, local mapping, loop closure, pose graph) and writes
// map.lmap, trajectory.tum, map.geojson and map.png.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "client_sdk/mapping/map_builder.h"
#include "client_sdk/tools/commands.h"
#include "client_sdk/tools/frontend_flags.h"
#include "client_sdk/tools/map_render.h"
#include "common/map/map_file.h"
#include "common/map/tile_codec.h"

namespace lessmap::tools {
namespace {

struct MapArgs {
  std::string dataset;
  std::string out;
  std::string site = "site";
  double tile_size_m = kDefaultTileSizeM;
  int max_frames = 0;
  // With the camera rotations self-calibrated (the default), registered heading drifts less
  // than the gyro on most presets (tests/bench/RESULTS.md, mapping); without it, the gyro.
  std::string odometry_yaw = "registration";
  FrontEndFlags fe;
};

absl::Status RunMap(const MapArgs& a) {
  auto ds = Dataset::Open(a.dataset);
  if (!ds.ok()) return ds.status();
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", a.out, ": ", ec.message()));
  auto fe = MakeFrontEnd(*ds, a.fe);
  if (!fe.ok()) return fe.status();

  MapBuilderOptions options;
  options.odometry.yaw_from_gyro = a.odometry_yaw == "gyro";
  options.odometry.bias_from_registration = !options.odometry.yaw_from_gyro;
  MapBuilder builder(options);
  SensorCursor sensors(*ds), fe_sensors(*ds);
  const size_t n = a.max_frames > 0 ? std::min<size_t>(a.max_frames, ds->num_frames()) : ds->num_frames();
  const auto start = std::chrono::steady_clock::now();
  for (size_t i = 0; i < n; ++i) {
    const int64_t t = ds->frame_timestamps()[i];
    sensors.FeedUntil(t, builder);
    auto images = LoadFrameImages(*ds, i);
    if (!images.ok()) return images.status();
    fe_sensors.FeedUntil(t, *fe);  // the front end's body attitude
    auto features = fe->Process(*images, t);
    if (!features.ok()) return features.status();
    builder.AddFrame(*features);
    if ((i + 1) % 25 == 0 || i + 1 == n) {
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::fprintf(stderr, "\rmap: frame %zu/%zu  keyframes %d  loops %d  %.1f s", i + 1, n,
                   builder.stats().keyframes, builder.stats().loops_accepted, s);
    }
  }
  builder.Finish();
  std::fprintf(stderr, "\n");

  const std::vector<MapLine> lines = builder.GlobalMap();
  size_t tile_bytes = 0;
  const MapFile map = MapFileFromLines(lines, a.site, 0, a.tile_size_m, 1, &tile_bytes);
  const std::filesystem::path out(a.out);
  absl::Status st = WriteMapFile(map, (out / "map.lmap").string());
  if (!st.ok()) return st;
  const auto traj = builder.Trajectory(true);
  st = WriteTum(traj, (out / "trajectory.tum").string());
  if (!st.ok()) return st;
  st = WriteTum(builder.Trajectory(false), (out / "trajectory_odometry.tum").string());
  if (!st.ok()) return st;
  st = WriteGeoJson(MapLinesToGeoFeatures(map.tiles), (out / "map.geojson").string());
  if (!st.ok()) return st;

  // map.png: lines by confidence, estimated route (orange), true route (cyan) aligned to the
  // map frame for viewing only, loop closures (magenta).
  MapRenderInput render;
  render.lines = lines;
  std::vector<Eigen::Vector2d> est;
  for (const auto& p : traj) est.push_back(p.Planar().translation());
  render.routes.push_back(est);
  render.route_colours.push_back(cv::Scalar(0, 160, 255));
  if (!ds->ground_truth().empty()) {
    const SE2 map_from_world = traj.empty() ? SE2() : traj.front().Planar() *
                                                          ds->ground_truth().front().Planar().inverse();
    std::vector<Eigen::Vector2d> gt;
    for (const auto& p : ds->ground_truth()) gt.push_back(map_from_world * p.Planar().translation());
    render.routes.push_back(gt);
    render.route_colours.push_back(cv::Scalar(255, 255, 0));
  }
  const auto kfs = builder.Keyframes();
  for (const auto& l : builder.loop_closures()) {
    if (!l.accepted || l.rejected_by_graph) continue;
    if (l.from_keyframe < static_cast<int>(kfs.size()) && l.to_keyframe < static_cast<int>(kfs.size()))
      render.loop_links.push_back({kfs[l.from_keyframe].world_from_keyframe.translation(),
                                   kfs[l.to_keyframe].world_from_keyframe.translation()});
  }
  double route_km = 0.0;
  for (size_t i = 1; i < est.size(); ++i) route_km += (est[i] - est[i - 1]).norm() / 1000.0;
  render.title = absl::StrCat(lines.size(), " lines, ", tile_bytes, " tile bytes, ",
                              static_cast<int>(route_km * 1000), " m route, ",
                              builder.stats().loops_accepted, " loops");
  if (!cv::imwrite((out / "map.png").string(), RenderMap(render)))
    return absl::DataLossError("failed writing map.png");

  const auto& s = builder.stats();
  std::printf("frames %d (registered %d), keyframes %d, loop candidates %d, accepted %d, "
              "rejected by graph %d\n",
              s.frames, s.frames_registered, s.keyframes, s.loop_candidates, s.loops_accepted,
              s.loops_rejected_by_graph);
  std::printf("map: %zu lines in %zu tiles, %zu tile bytes, route %.3f km, %.1f KB/km\n", lines.size(),
              map.tiles.size(), tile_bytes, route_km, route_km > 0 ? tile_bytes / 1024.0 / route_km : 0.0);
  std::printf("wrote %s/{map.lmap,trajectory.tum,trajectory_odometry.tum,map.geojson,map.png}\n",
              a.out.c_str());
  return absl::OkStatus();
}

}  // namespace

void RegisterMapCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("map", "Build a map from a data set (first visit, own sensors only)");
  auto args = std::make_shared<MapArgs>();
  cmd->add_option("dataset", args->dataset, "Data set directory")->required();
  cmd->add_option("--out", args->out, "Output directory")->required();
  cmd->add_option("--site", args->site, "Site name stored in the map file");
  cmd->add_option("--tile-size", args->tile_size_m, "Tile size in metres")->check(CLI::Range(4.0, 1024.0));
  cmd->add_option("--max-frames", args->max_frames, "Only the first N frames (0 = all)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--odometry-yaw", args->odometry_yaw,
                  "Heading source of odometry: registration (bias of the gyro learned from it) or "
                  "gyro (bias from standstills); default registration, use gyro with --no-self-calibrate")
      ->check(CLI::IsMember({"registration", "gyro"}));
  AddFrontEndFlags(cmd, &args->fe);
  cmd->callback([args] {
    const absl::Status st = RunMap(*args);
    if (!st.ok()) {
      std::cerr << "lessmap map: " << st.message() << "\n";
      throw CLI::RuntimeError(kExitFailure);
    }
  });
}

}  // namespace lessmap::tools
