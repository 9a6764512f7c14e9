// `lessmap map DATASET --out DIR`: builds the map of a first visit from the vehicle's own
// sensors (front end, odometry, local mapping, loop closure, pose graph) and writes
// map.lmap, trajectory.tum, map.geojson and map.png.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "client_sdk/mapping/global_map.h"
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
  // Gyro bias: from standstills only (default), which keeps the graph's gyro factors
  // independent of the registration, so they hold the heading where registration drifts
  // (dusk), with the bias's error as graph states (MapBuilderOptions); or also learned from
  // the registered yaw while moving. tests/bench/RESULTS.md, mapping.
  std::string gyro_bias = "standstill";
  FrontEndFlags fe;
  std::string features_cache;
  bool oracle_poses = false;
  MapBuilderOptions builder;
};

// Development aid for tuning the back end: the front end's per-frame features as raw
// records (timestamp, point, line and observed-cell counts, points, lines, cells), so
// repeated runs skip the front end. The file is only meaningful for the data set and build
// that wrote it: every record is checked against the file's size and the data set's frame
// timestamps, and a file that fails is an error (delete it to rebuild), never silently
// replaced.
struct CachedFrame {
  FrameFeatures features;
  std::vector<ObservedCell> observed_cells;  // body frame (ObservedCells)
};

absl::StatusOr<std::vector<CachedFrame>> ReadFeaturesCache(const std::string& path,
                                                           const std::vector<int64_t>& frame_timestamps) {
  std::error_code ec;
  const uint64_t size = std::filesystem::file_size(path, ec);
  if (ec) return absl::NotFoundError(absl::StrCat("features cache ", path, ": ", ec.message()));
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (f == nullptr) return absl::PermissionDeniedError(absl::StrCat("features cache ", path, ": cannot open"));
  auto bad = [&](size_t k, const std::string& why) {
    return absl::DataLossError(absl::StrCat("features cache ", path, ": record ", k, " ", why,
                                            " (written for another data set or build? delete it to rebuild)"));
  };
  std::vector<CachedFrame> out;
  uint64_t offset = 0;
  constexpr uint64_t kHeader = sizeof(int64_t) + 3 * sizeof(uint64_t);
  while (offset < size) {
    const size_t k = out.size();
    if (size - offset < kHeader) return bad(k, "is truncated");
    CachedFrame cf;
    FrameFeatures& ff = cf.features;
    uint64_t np = 0, nl = 0, nc = 0;
    if (std::fread(&ff.timestamp_ns, sizeof(ff.timestamp_ns), 1, f.get()) != 1 ||
        std::fread(&np, sizeof(np), 1, f.get()) != 1 || std::fread(&nl, sizeof(nl), 1, f.get()) != 1 ||
        std::fread(&nc, sizeof(nc), 1, f.get()) != 1)
      return bad(k, "cannot be read");
    offset += kHeader;
    const uint64_t left = size - offset;
    if (np > left / sizeof(ContourPoint) || nl > left / sizeof(LineFeature) || nc > left / sizeof(ObservedCell) ||
        np * sizeof(ContourPoint) + nl * sizeof(LineFeature) + nc * sizeof(ObservedCell) > left)
      return bad(k, absl::StrCat("claims ", np, " points, ", nl, " lines and ", nc,
                                 " observed cells, more than the file holds"));
    if (k >= frame_timestamps.size()) return bad(k, "is beyond the data set's frames");
    if (ff.timestamp_ns != frame_timestamps[k])
      return bad(k, absl::StrCat("has timestamp ", ff.timestamp_ns, ", the data set's frame ", frame_timestamps[k]));
    ff.points.resize(np);
    ff.lines.resize(nl);
    cf.observed_cells.resize(nc);
    if (std::fread(ff.points.data(), sizeof(ContourPoint), np, f.get()) != np ||
        std::fread(ff.lines.data(), sizeof(LineFeature), nl, f.get()) != nl ||
        std::fread(cf.observed_cells.data(), sizeof(ObservedCell), nc, f.get()) != nc)
      return bad(k, "cannot be read");
    offset += np * sizeof(ContourPoint) + nl * sizeof(LineFeature) + nc * sizeof(ObservedCell);
    out.push_back(std::move(cf));
  }
  if (out.empty()) return absl::DataLossError(absl::StrCat("features cache ", path, " is empty; delete it to rebuild"));
  return out;
}

bool AppendFeaturesCache(std::FILE* f, const CachedFrame& cf) {
  const FrameFeatures& ff = cf.features;
  const uint64_t np = ff.points.size(), nl = ff.lines.size(), nc = cf.observed_cells.size();
  return std::fwrite(&ff.timestamp_ns, sizeof(ff.timestamp_ns), 1, f) == 1 &&
         std::fwrite(&np, sizeof(np), 1, f) == 1 && std::fwrite(&nl, sizeof(nl), 1, f) == 1 &&
         std::fwrite(&nc, sizeof(nc), 1, f) == 1 &&
         std::fwrite(ff.points.data(), sizeof(ContourPoint), np, f) == np &&
         std::fwrite(ff.lines.data(), sizeof(LineFeature), nl, f) == nl &&
         std::fwrite(cf.observed_cells.data(), sizeof(ObservedCell), nc, f) == nc;
}

absl::Status RunMap(const MapArgs& a) {
  auto ds = Dataset::Open(a.dataset);
  if (!ds.ok()) return ds.status();
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", a.out, ": ", ec.message()));
  // --features-cache: read when the file exists, else written beside it and renamed into
  // place once every frame is in (an interrupted run leaves no partial cache).
  std::vector<CachedFrame> cached;
  const bool from_cache = !a.features_cache.empty() && std::filesystem::exists(a.features_cache);
  if (from_cache) {
    auto read = ReadFeaturesCache(a.features_cache, ds->frame_timestamps());
    if (!read.ok()) return read.status();
    cached = std::move(*read);
  }
  const std::string cache_tmp = a.features_cache + ".partial";
  std::FILE* cache_out = nullptr;
  if (!a.features_cache.empty() && !from_cache) {
    cache_out = std::fopen(cache_tmp.c_str(), "wb");
    if (cache_out == nullptr) return absl::PermissionDeniedError(absl::StrCat("cannot write ", cache_tmp));
  }
  std::optional<FrontEnd> fe;
  if (!from_cache) {
    auto made = MakeFrontEnd(*ds, a.fe);
    if (!made.ok()) return made.status();
    fe.emplace(std::move(*made));
  }

  MapBuilderOptions options = a.builder;
  options.odometry.wheel_scale = options.odometry.wheel_scale.WithAxles(ds->rig().track_m, ds->rig().wheelbase_m);
  options.odometry.yaw_from_gyro = a.odometry_yaw == "gyro";
  options.odometry.bias_from_registration = !options.odometry.yaw_from_gyro && a.gyro_bias == "registration";
  MapBuilder builder(options);
  // Evaluation only (--oracle-poses): the same local mapping and global assembly from the
  // ground-truth poses, the ceiling the front end and the fusion allow.
  KnownPoseMapper oracle(options.local_mapping);
  if (a.oracle_poses && ds->ground_truth().empty())
    return absl::FailedPreconditionError("--oracle-poses needs groundtruth.tum");
  SensorCursor sensors(*ds), fe_sensors(*ds);
  size_t n = a.max_frames > 0 ? std::min<size_t>(a.max_frames, ds->num_frames()) : ds->num_frames();
  if (from_cache && cached.size() < n)
    return absl::FailedPreconditionError(absl::StrCat("features cache ", a.features_cache, " holds ", cached.size(),
                                                      " frames, the run needs ", n, "; delete it to rebuild"));
  const auto start = std::chrono::steady_clock::now();
  for (size_t i = 0; i < n; ++i) {
    const int64_t t = ds->frame_timestamps()[i];
    sensors.FeedUntil(t, builder);
    CachedFrame computed;
    const CachedFrame* frame = from_cache ? &cached[i] : &computed;
    const FrameFeatures* features = &frame->features;
    if (!from_cache) {
      auto images = ds->LoadImages(i);
      if (!images.ok()) return images.status();
      fe_sensors.FeedUntil(t, *fe);  // the front end's body attitude
      auto processed = fe->Process(*images, t);
      if (!processed.ok()) return processed.status();
      computed.features = std::move(*processed);
      computed.observed_cells = ObservedCells(*fe, options.local_mapping);
      if (cache_out != nullptr && !AppendFeaturesCache(cache_out, computed)) {
        std::fclose(cache_out);
        std::filesystem::remove(cache_tmp, ec);
        return absl::DataLossError(absl::StrCat("cannot write ", cache_tmp));
      }
    }
    if (a.oracle_poses) {  // evaluation only; the pose within 60 ms
      const StampedPose* gt = NearestPose(ds->ground_truth(), t, 60'000'000);
      if (gt == nullptr) return absl::NotFoundError(absl::StrCat("no ground-truth pose near frame ", i));
      oracle.AddFrame(*features, gt->Planar(), frame->observed_cells);
    } else {
      builder.AddFrame(*features, frame->observed_cells);
    }
    if ((i + 1) % 25 == 0 || i + 1 == n) {
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::fprintf(stderr, "\rmap: frame %zu/%zu  keyframes %d  loops %d  %.1f s", i + 1, n,
                   builder.stats().keyframes, builder.stats().loops_accepted, s);
    }
  }
  if (cache_out != nullptr) {
    const bool closed = std::fclose(cache_out) == 0;
    if (closed) std::filesystem::rename(cache_tmp, a.features_cache, ec);
    if (!closed || ec) return absl::DataLossError(absl::StrCat("cannot write ", a.features_cache));
  }
  builder.Finish();
  std::fprintf(stderr, "\n");

  const std::vector<MapLine> lines = a.oracle_poses ? oracle.Finish() : builder.GlobalMap();
  size_t tile_bytes = 0;
  const MapFile map = MapFileFromLines(lines, a.site, 0, a.tile_size_m, 1, &tile_bytes);
  const std::filesystem::path out(a.out);
  absl::Status st = WriteMapFile(map, (out / "map.lmap").string());
  if (!st.ok()) return st;
  const auto traj = a.oracle_poses ? ds->ground_truth() : builder.Trajectory(true);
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
  // loops.csv: every loop candidate (keyframe indices and start times, registered relative
  // pose, overlap, outcome), for diagnostics against ground truth by the eval tools.
  {
    std::FILE* f = std::fopen((out / "loops.csv").string().c_str(), "w");
    if (f == nullptr) return absl::PermissionDeniedError("cannot write loops.csv");
    std::fprintf(f, "from,to,from_ns,to_ns,x,y,yaw,overlap,accepted,rejected_by_graph\n");
    for (const auto& l : builder.loop_closures())
      std::fprintf(f, "%d,%d,%lld,%lld,%.5f,%.5f,%.6f,%.4f,%d,%d\n", l.from_keyframe, l.to_keyframe,
                   static_cast<long long>(l.from_timestamp_ns), static_cast<long long>(l.to_timestamp_ns),
                   l.from_from_to.x(), l.from_from_to.y(), l.from_from_to.yaw(), l.overlap, l.accepted,
                   l.rejected_by_graph);
    std::fclose(f);
  }
  const auto kfs = builder.Keyframes();
  {
    std::FILE* f = std::fopen((out / "keyframes.csv").string().c_str(), "w");
    if (f == nullptr) return absl::PermissionDeniedError("cannot write keyframes.csv");
    std::fprintf(f, "index,timestamp_ns,x,y,yaw,lines\n");
    for (size_t i = 0; i < kfs.size(); ++i)
      std::fprintf(f, "%zu,%lld,%.5f,%.5f,%.6f,%zu\n", i, static_cast<long long>(kfs[i].timestamp_ns),
                   kfs[i].world_from_keyframe.x(), kfs[i].world_from_keyframe.y(),
                   kfs[i].world_from_keyframe.yaw(), kfs[i].lines.size());
    std::fclose(f);
  }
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
  const WheelScaleEstimator& ws = builder.odometry().wheel_scale();
  std::printf("wheel scale (rear axle): %.5f +- %.5f from %d blocks (%d gated)\n", ws.rear_scale(),
              std::sqrt(ws.rear_scale_variance()), ws.blocks_used(), ws.blocks_gated());
  std::printf("map: %zu lines in %zu tiles, %zu tile bytes, route %.3f km, %.1f KB/km\n", lines.size(),
              map.tiles.size(), tile_bytes, route_km, route_km > 0 ? tile_bytes / 1024.0 / route_km : 0.0);
  std::printf("wrote %s/{map.lmap,trajectory.tum,trajectory_odometry.tum,map.geojson,map.png,loops.csv}\n",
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
                  "Heading source of odometry: registration or gyro (bias from standstills); default "
                  "registration, use gyro with --no-self-calibrate; the gyro bias: --gyro-bias")
      ->check(CLI::IsMember({"registration", "gyro"}));
  cmd->add_option("--gyro-bias", args->gyro_bias,
                  "Gyro bias of odometry and the graph's gyro factors: standstill (from standstills only) or "
                  "registration (also learned from registered yaw while moving; with --odometry-yaw registration)")
      ->capture_default_str()
      ->check(CLI::IsMember({"standstill", "registration"}));
  cmd->add_option("--features-cache", args->features_cache,
                  "Development: read the front end's features from this file if it exists, else write them there");
  cmd->add_option("--loop-max-ambiguity", args->builder.loop_max_ambiguity,
                  "Refuse a loop when another alignment overlaps this fraction of the best (1 = off)");
  cmd->add_flag("--loop-window-from-last-loop,!--no-loop-window-from-last-loop",
                args->builder.loop_window_from_last_loop,
                "Loop search window grows with the route since the last accepted loop");
  cmd->add_flag("--gyro-factor-whole-interval,!--no-gyro-factor-whole-interval",
                args->builder.gyro_factor_whole_interval,
                "Gyro factors over long keyframes integrate their whole interval (odometry retains the samples)");
  cmd->add_flag("--gyro-factor-bias-sigma,!--no-gyro-factor-bias-sigma", args->builder.gyro_factor_bias_sigma,
                "Gyro factors' sigma includes the gyro bias's uncertainty over the interval");
  cmd->add_flag("--wheel-scale,!--no-wheel-scale", args->builder.odometry.wheel_scale.enabled,
                "Learn the wheels' scale from the gyro in turns (WheelScaleEstimator)");
  cmd->add_flag("--gyro-bias-states,!--no-gyro-bias-states", args->builder.gyro_bias_states,
                "The gyro bias's error as graph states, one per span of one bias estimate (instead of "
                "--gyro-factor-bias-sigma)");
  cmd->add_option("--loop-submap-keyframes", args->builder.loop_submap_keyframes,
                  "Keyframes on either side of a loop candidate (and before the current one) in its submap");
  cmd->add_option("--min-map-log-odds", args->builder.min_map_log_odds, "Global map: minimum log-odds of a line");
  cmd->add_option("--miss-log-odds", args->builder.local_mapping.miss_log_odds,
                  "Keyframes: log-odds a line loses per frame that saw its place without observing it (0 = off)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--min-map-observations", args->builder.min_map_observations,
                  "Global map: minimum observations of a line");
  cmd->add_option("--loop-max-correction-m", args->builder.loop_max_correction_m,
                  "Largest position correction a loop may make (search radius cap)");
  cmd->add_option("--loop-max-correction-rad", args->builder.loop_max_correction_rad,
                  "Largest heading correction a loop may make (search yaw cap)");
  cmd->add_option("--loop-search-yaw-per-m", args->builder.loop_search_yaw_per_m,
                  "Loop search yaw window per metre of route between the keyframes");
  cmd->add_flag("--oracle-poses", args->oracle_poses,
               "Evaluation only: map from the ground-truth poses (no odometry, no loops): the map "
               "quality the front end and the line fusion allow");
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
