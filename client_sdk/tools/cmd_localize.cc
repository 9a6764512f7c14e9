// Localization commands (DESIGN.md sections 11, 16, 17):
//
// `lessmap gtmap DATASET --out FILE.lmap`: the evaluation protocol's map (paper, localization
// experiments): the front end runs over the data set and the keyframes are built with the
// GROUND-TRUTH poses (LocalMapper), then merged into global lines like the first-visit map
// (AssembleGlobalMap). An oracle map builder: only for evaluating localization against a map
// without mapping error; a vehicle never has these poses.
//
// `lessmap localize DATASET (--map FILE.lmap | --server HOST:PORT --token T) --out DIR`:
// localizes a drive in a prior map: the front end and the Localizer run on every frame. The
// map is a local file or the map server through the SDK's ServerMapSource (differential
// GetTiles into the tile cache, optionally on disk with --cache-dir); the localizer cannot
// tell one from the other. The localizer starts from
// a hint: the first ground-truth pose moved by --hint-from-gt-offset. That hint is the only
// ground truth the localizer sees; the rest of groundtruth.tum is used after the run, for the
// printed errors only. Writes trajectory.tum (every frame after initialization) and status.csv.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "client_sdk/localization/localizer.h"
#include "client_sdk/mapping/global_map.h"
#include "client_sdk/net/server_map_source.h"
#include "client_sdk/tools/commands.h"
#include "client_sdk/tools/frontend_flags.h"
#include "common/eval/trajectory_metrics.h"
#include "common/map/map_file.h"
#include "common/map/tile_codec.h"

namespace lessmap::tools {
namespace {

struct GtMapArgs {
  std::string dataset;
  std::string out;
  std::string site = "site";
  double tile_size_m = kDefaultTileSizeM;
  int max_frames = 0;
  FrontEndFlags fe;
};

absl::Status RunGtMap(const GtMapArgs& a) {
  auto ds = Dataset::Open(a.dataset);
  if (!ds.ok()) return ds.status();
  if (ds->ground_truth().empty())
    return absl::FailedPreconditionError(absl::StrCat("data set ", a.dataset, " has no groundtruth.tum"));
  auto fe = MakeFrontEnd(*ds, a.fe);
  if (!fe.ok()) return fe.status();

  KnownPoseMapper mapper;
  SensorCursor fe_sensors(*ds);
  const size_t n = a.max_frames > 0 ? std::min<size_t>(a.max_frames, ds->num_frames()) : ds->num_frames();
  const auto start = std::chrono::steady_clock::now();
  for (size_t i = 0; i < n; ++i) {
    const int64_t t = ds->frame_timestamps()[i];
    auto gt = GroundTruthPose(*ds, t);
    if (!gt.ok()) return gt.status();
    auto images = ds->LoadImages(i);
    if (!images.ok()) return images.status();
    fe_sensors.FeedUntil(t, *fe);  // the front end's body attitude
    auto features = fe->Process(*images, t);
    if (!features.ok()) return features.status();
    mapper.AddFrame(*features, gt->Planar(), ObservedCells(*fe, LocalMapperOptions{}));
    if ((i + 1) % 25 == 0 || i + 1 == n) {
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::fprintf(stderr, "\rgtmap: frame %zu/%zu  keyframes %zu  %.1f s", i + 1, n, mapper.num_keyframes(), s);
    }
  }
  std::fprintf(stderr, "\n");
  const std::vector<MapLine> lines = mapper.Finish();

  size_t tile_bytes = 0;
  const MapFile map = MapFileFromLines(lines, a.site, 0, a.tile_size_m, 1, &tile_bytes);
  if (absl::Status st = WriteMapFile(map, a.out); !st.ok()) return st;
  std::printf("gtmap (ground-truth poses): %zu frames, %zu keyframes, %zu lines in %zu tiles, %zu tile bytes\n",
              n, mapper.num_keyframes(), lines.size(), map.tiles.size(), tile_bytes);
  std::printf("wrote %s\n", a.out.c_str());
  return absl::OkStatus();
}

struct LocalizeArgs {
  std::string dataset;
  std::string map;
  std::string server;
  std::string token;
  std::string site = "lot";
  int level = 0;
  std::string cache_dir;
  std::string out;
  std::string hint_offset = "2.0,-1.5,3.0";  // metres, metres, degrees
  int max_frames = 0;
  int window = LocalizerOptions{}.window_size;
  double min_overlap = LocalizerOptions{}.min_overlap;
  FrontEndFlags fe;
};

absl::StatusOr<SE2> ParseOffset(const std::string& text) {
  std::vector<std::string> parts = absl::StrSplit(text, ',');
  if (parts.size() != 3)
    return absl::InvalidArgumentError(absl::StrCat("--hint-from-gt-offset wants DX,DY,DYAW_DEG, got '", text, "'"));
  double v[3];
  for (int i = 0; i < 3; ++i) {
    char* end = nullptr;
    v[i] = std::strtod(parts[i].c_str(), &end);
    if (parts[i].empty() || *end != '\0' || !std::isfinite(v[i]))
      return absl::InvalidArgumentError(absl::StrCat("--hint-from-gt-offset: '", parts[i], "' is not a number"));
  }
  return SE2(v[0], v[1], v[2] * M_PI / 180.0);
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

absl::Status RunLocalize(const LocalizeArgs& a) {
  if (a.map.empty() == a.server.empty())
    return absl::InvalidArgumentError("give exactly one map source: --map FILE.lmap or --server HOST:PORT");
  if (!a.server.empty() && a.token.empty()) return absl::InvalidArgumentError("--server needs --token");
  if (a.server.empty() && !a.token.empty()) return absl::InvalidArgumentError("--token needs --server");
  auto offset = ParseOffset(a.hint_offset);
  if (!offset.ok()) return offset.status();
  auto ds = Dataset::Open(a.dataset);
  if (!ds.ok()) return ds.status();
  if (ds->num_frames() == 0) return absl::FailedPreconditionError(absl::StrCat("data set ", a.dataset, " has no frames"));
  std::unique_ptr<MapSource> source;
  net::ServerMapSource* server_source = nullptr;
  if (!a.map.empty()) {
    auto file = OpenFileMapSource(a.map);
    if (!file.ok()) return file.status();
    source = std::move(*file);
  } else {
    net::ServerMapSourceOptions mo;
    mo.server = {a.server, a.token};
    mo.site = a.site;
    mo.level = a.level;
    mo.cache_dir = a.cache_dir;
    auto remote = net::ServerMapSource::Create(mo);
    if (!remote.ok()) return remote.status();
    server_source = remote->get();
    source = std::move(*remote);
  }
  auto fe = MakeFrontEnd(*ds, a.fe);
  if (!fe.ok()) return fe.status();
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", a.out, ": ", ec.message()));
  const std::filesystem::path out(a.out);
  std::ofstream status_csv(out / "status.csv");
  if (!status_csv) return absl::PermissionDeniedError(absl::StrCat("cannot write ", (out / "status.csv").string()));
  status_csv << "t_ns,status,valid,overlap,x,y,yaw,frontend_ms,localize_ms\n";

  // The hint: the only ground truth the localizer is given.
  auto first_gt = GroundTruthPose(*ds, ds->frame_timestamps()[0]);
  if (!first_gt.ok()) return first_gt.status();
  const SE2 gt0 = first_gt->Planar();
  const SE2 hint(gt0.translation() + offset->translation(), gt0.yaw() + offset->yaw());

  LocalizerOptions options;
  options.window_size = a.window;
  options.min_overlap = a.min_overlap;
  options.odometry.wheel_scale = options.odometry.wheel_scale.WithAxles(ds->rig().track_m, ds->rig().wheelbase_m);
  Localizer localizer(source.get(), options);
  localizer.SetInitialHint(hint);

  std::vector<StampedPose> trajectory;
  std::vector<double> fe_ms, loc_ms;
  int counts[4] = {0, 0, 0, 0};
  int from_cache_frames = 0;  // server source unreachable at that frame
  SensorCursor sensors(*ds), fe_sensors(*ds);
  const size_t n = a.max_frames > 0 ? std::min<size_t>(a.max_frames, ds->num_frames()) : ds->num_frames();
  const auto start = std::chrono::steady_clock::now();
  for (size_t i = 0; i < n; ++i) {
    const int64_t t = ds->frame_timestamps()[i];
    sensors.FeedUntil(t, localizer);
    fe_sensors.FeedUntil(t, *fe);  // the front end's body attitude
    auto images = ds->LoadImages(i);
    if (!images.ok()) return images.status();
    const auto t0 = std::chrono::steady_clock::now();
    auto features = fe->Process(*images, t);
    if (!features.ok()) return features.status();
    const auto t1 = std::chrono::steady_clock::now();
    auto r = localizer.ProcessFrame(*features);
    if (!r.ok()) return r.status();
    const auto t2 = std::chrono::steady_clock::now();
    fe_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    loc_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
    ++counts[static_cast<int>(r->status)];
    from_cache_frames += server_source != nullptr && !server_source->server_reachable();
    const SE2& p = r->world_from_body;
    char row[256];
    std::snprintf(row, sizeof(row), "%lld,%s,%d,%.4f,%.4f,%.4f,%.5f,%.2f,%.2f\n", static_cast<long long>(t),
                  LocalizationStatusName(r->status), r->valid ? 1 : 0, r->overlap, p.x(), p.y(), p.yaw(),
                  fe_ms.back(), loc_ms.back());
    status_csv << row;
    if (r->status != LocalizationStatus::kInitializing) {
      StampedPose sp;
      sp.timestamp_ns = t;
      sp.world_from_body = p.ToIsometry3();
      trajectory.push_back(sp);
    }
    if ((i + 1) % 25 == 0 || i + 1 == n) {
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::fprintf(stderr, "\rlocalize: frame %zu/%zu  localized %d  %.1f s", i + 1, n,
                   counts[static_cast<int>(LocalizationStatus::kLocalized)], s);
    }
  }
  std::fprintf(stderr, "\n");
  status_csv.close();
  if (!status_csv) return absl::DataLossError("failed writing status.csv");
  if (absl::Status st = WriteTum(trajectory, (out / "trajectory.tum").string()); !st.ok()) return st;

  std::printf("map: %s\n", source->Describe().c_str());
  if (server_source) {
    const net::FetchStats fs = server_source->stats();
    std::printf("server: site %s version %lld, %lld GetTiles (%lld failed), %lld tiles / %lld bytes received, "
                "%zu tiles cached, %d frames from the cache only%s%s\n",
                a.site.c_str(), static_cast<long long>(fs.site_version), static_cast<long long>(fs.requests),
                static_cast<long long>(fs.failures), static_cast<long long>(fs.tiles_received),
                static_cast<long long>(fs.bytes_received), server_source->cache().size(), from_cache_frames,
                fs.last_error.empty() ? "" : "; last error: ", fs.last_error.c_str());
  }
  std::printf("frames %zu: LOCALIZED %d, ODOMETRY_ONLY %d, LOST %d, INITIALIZING %d\n", n,
              counts[static_cast<int>(LocalizationStatus::kLocalized)],
              counts[static_cast<int>(LocalizationStatus::kOdometryOnly)],
              counts[static_cast<int>(LocalizationStatus::kLost)],
              counts[static_cast<int>(LocalizationStatus::kInitializing)]);
  // Evaluation only: the map is in the ground-truth world frame, so no alignment.
  TrajectoryEvalOptions eval;
  eval.align = false;
  auto err = EvaluateTrajectory(trajectory, ds->ground_truth(), eval);
  if (err.ok()) {
    std::printf("error vs ground truth (%zu poses, no alignment): RMSE %.3f m, max %.3f m, yaw RMSE %.2f deg\n",
                err->matched, err->ate_rmse_m, err->ate_max_m, err->yaw_rmse_rad * 180.0 / M_PI);
    if (server_source) {
      // A fleet-built map lives in its own frame (anchored at its first vehicle's hint).
      eval.align = true;
      if (auto aligned = EvaluateTrajectory(trajectory, ds->ground_truth(), eval); aligned.ok())
        std::printf("error vs ground truth (map frame aligned once): RMSE %.3f m, max %.3f m\n",
                    aligned->ate_rmse_m, aligned->ate_max_m);
    }
  } else {
    std::printf("error vs ground truth: %s\n", std::string(err.status().message()).c_str());
  }
  std::printf("time per frame, median: front end %.1f ms, localization %.1f ms\n", Median(fe_ms), Median(loc_ms));
  std::printf("wrote %s/{trajectory.tum,status.csv}\n", a.out.c_str());
  return absl::OkStatus();
}

void RegisterGtMap(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "gtmap",
      "Build the evaluation map of a data set from its GROUND-TRUTH poses (oracle map builder: "
      "front end + keyframes at the true poses + global merge; for evaluating localization only)");
  auto args = std::make_shared<GtMapArgs>();
  cmd->add_option("dataset", args->dataset, "Data set directory (needs groundtruth.tum)")->required();
  cmd->add_option("--out", args->out, "Output map file (.lmap)")->required();
  cmd->add_option("--site", args->site, "Site name stored in the map file");
  cmd->add_option("--tile-size", args->tile_size_m, "Tile size in metres")->check(CLI::Range(4.0, 1024.0));
  cmd->add_option("--max-frames", args->max_frames, "Only the first N frames (0 = all)")->check(CLI::NonNegativeNumber);
  AddFrontEndFlags(cmd, &args->fe);
  cmd->callback([args] {
    const absl::Status st = RunGtMap(*args);
    if (!st.ok()) {
      std::cerr << "lessmap gtmap: " << st.message() << "\n";
      throw CLI::RuntimeError(kExitFailure);
    }
  });
}

void RegisterLocalize(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "localize",
      "Localize a data set's drive in a prior map (front end + localizer). The initial hint is "
      "the first ground-truth pose moved by --hint-from-gt-offset: the only ground truth the "
      "localizer sees; the printed errors use the rest of it for evaluation only");
  auto args = std::make_shared<LocalizeArgs>();
  cmd->add_option("dataset", args->dataset, "Data set directory")->required();
  cmd->add_option("--map", args->map, "Prior map file (.lmap), e.g. from `lessmap map` or `lessmap gtmap`");
  cmd->add_option("--server", args->server,
                  "Map server HOST:PORT instead of --map: tiles fetched differentially into the SDK's tile cache");
  cmd->add_option("--token", args->token, "Vehicle token for --server (lessmap-server --create-token vehicle)");
  cmd->add_option("--site", args->site, "Site on the server")->capture_default_str();
  cmd->add_option("--level", args->level, "Level (garage floor) on the server")->capture_default_str();
  cmd->add_option("--cache-dir", args->cache_dir,
                  "Tile cache directory for --server (persisted; a later run localizes offline from it)");
  cmd->add_option("--out", args->out, "Output directory (trajectory.tum, status.csv)")->required();
  cmd->add_option("--hint-from-gt-offset", args->hint_offset,
                  "Initial hint = first ground-truth pose + (DX m, DY m, DYAW deg)")
      ->capture_default_str();
  cmd->add_option("--window", args->window, "Sliding-window size (valid results)")
      ->check(CLI::Range(1, 100))->capture_default_str();
  cmd->add_option("--min-overlap", args->min_overlap, "Overlap ratio a registration needs to be used")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  cmd->add_option("--max-frames", args->max_frames, "Only the first N frames (0 = all)")->check(CLI::NonNegativeNumber);
  AddFrontEndFlags(cmd, &args->fe);
  cmd->callback([args] {
    const absl::Status st = RunLocalize(*args);
    if (!st.ok()) {
      std::cerr << "lessmap localize: " << st.message() << "\n";
      throw CLI::RuntimeError(kExitFailure);
    }
  });
}

}  // namespace

void RegisterLocalizationCommands(CLI::App& app) {
  RegisterGtMap(app);
  RegisterLocalize(app);
}

}  // namespace lessmap::tools
