// Localization bench (DESIGN.md section 17): ours (map lines + Localizer) against the
// RoadMap-style baseline (probability grid map + ICP, tests/bench/grid_map_localizer.h), on
// the same frames in one run.
//
//   build/bin/localization_bench --map-dataset PASS1 [--dataset PASS2] [--segmenter classical]
//
// Protocol: the front end runs over the mapping pass once; both maps are built from those
// frames at the GROUND-TRUTH poses (ours: keyframes + global merge, KnownPoseMapper; the
// baseline: 5 cm probability grid of the contour points). Both localizers then run over the
// localization pass (a second drive through the same world, or the mapping pass itself when
// --dataset is not given: optimistic, said in the output) with the same front-end frames, the
// same odometry and the same hint (first ground-truth pose + --hint-offset). Ground truth is
// used for the maps, the hint and the printed errors only.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "client_sdk/calibration/self_calibration.h"
#include "client_sdk/localization/localizer.h"
#include "client_sdk/mapping/global_map.h"
#include "client_sdk/odometry/odometry.h"
#include "common/eval/trajectory_metrics.h"
#include "common/frontend/front_end.h"
#include "common/io/dataset.h"
#include "common/io/sensor_cursor.h"
#include "common/map/map_file.h"
#include "common/map/tile_codec.h"
#include "tests/bench/grid_map_localizer.h"

namespace lessmap::bench {
namespace {

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// A data set's frames through the front end, with the ground-truth pose of each (evaluation).
struct Pass {
  std::string dir;
  Dataset ds;
  std::vector<FrameFeatures> frames;
  std::vector<std::vector<ObservedCell>> observed;  // mapping pass: per frame, for negative evidence
  std::vector<SE2> gt;
  std::vector<double> frontend_ms;
};

absl::StatusOr<SE2> NearestGroundTruth(const Dataset& ds, int64_t t) {
  const StampedPose* best = NearestPose(ds.ground_truth(), t, 5'000'000);
  if (best == nullptr)
    return absl::NotFoundError(absl::StrCat(ds.dir(), ": no ground-truth pose within 5 ms of ", t));
  return best->Planar();
}

absl::StatusOr<FrontEnd> MakeFrontEnd(const Dataset& ds, const Rig& rig, const std::string& segmenter) {
  SegmenterOptions so;
  so.name = segmenter;
  so.dataset_dir = ds.dir();
  auto seg = CreateSegmenter(so);
  if (!seg.ok()) return seg.status();
  return FrontEnd::Create(rig, FrontEndOptions{}, std::move(*seg));
}

// The rig a vehicle drives with: the written one, or (`self_calibrate`) the written one
// refined from the drive's own first frames, as `lessmap localize` and the fleet's vehicles do
// (client_sdk/calibration/self_calibration.h).
absl::StatusOr<Rig> DriveRig(const Dataset& ds, const std::string& segmenter, bool self_calibrate) {
  if (!self_calibrate) return ds.rig();
  auto fe = MakeFrontEnd(ds, ds.rig(), segmenter);
  if (!fe.ok()) return fe.status();
  auto r = SelfCalibrateDrive(ds.rig(), *fe, ds.frame_timestamps(), ds.imu(), ds.wheel(),
                              [&ds](size_t i) { return ds.LoadImages(i); });
  if (!r.ok()) return r.status();
  std::fprintf(stderr, "self-calibration %s: %s: %s\n", ds.dir().c_str(), CalibrationQualityName(r->quality),
               r->message.c_str());
  return r->rig;
}

// `mapping`: also each frame's observed cells, which only the map's keyframes use.
absl::StatusOr<Pass> RunFrontEnd(const std::string& dir, const std::string& segmenter, int max_frames,
                                 bool mapping, bool self_calibrate) {
  auto ds = Dataset::Open(dir);
  if (!ds.ok()) return ds.status();
  auto rig = DriveRig(*ds, segmenter, self_calibrate);
  if (!rig.ok()) return rig.status();
  auto fe = MakeFrontEnd(*ds, *rig, segmenter);
  if (!fe.ok()) return fe.status();
  Pass pass{dir, std::move(*ds), {}, {}, {}, {}};
  const size_t n = max_frames > 0 ? std::min<size_t>(max_frames, pass.ds.num_frames()) : pass.ds.num_frames();
  SensorCursor sensors(pass.ds);
  for (size_t i = 0; i < n; ++i) {
    const int64_t t = pass.ds.frame_timestamps()[i];
    auto gt = NearestGroundTruth(pass.ds, t);
    if (!gt.ok()) return gt.status();
    auto images = pass.ds.LoadImages(i);
    if (!images.ok()) return images.status();
    // The front end's body attitude from the IMU and wheels up to the frame.
    sensors.FeedUntil(t, *fe);
    const auto t0 = Clock::now();
    auto f = fe->Process(*images, t);
    if (!f.ok()) return f.status();
    pass.frontend_ms.push_back(Ms(t0, Clock::now()));
    pass.frames.push_back(std::move(*f));
    if (mapping) pass.observed.push_back(ObservedCells(*fe, LocalMapperOptions{}));
    pass.gt.push_back(*gt);
    if ((i + 1) % 25 == 0 || i + 1 == n) std::fprintf(stderr, "\rfront end %s: %zu/%zu", dir.c_str(), i + 1, n);
  }
  std::fprintf(stderr, "\n");
  return pass;
}

struct Run {
  std::vector<StampedPose> trajectory;  // frames after initialization
  std::vector<double> ms;               // per frame, localization incl. odometry
  int valid = 0;
  absl::StatusOr<TrajectoryErrors> errors = absl::UnknownError("not run");
};

void Evaluate(const Dataset& ds, Run* run) {
  TrajectoryEvalOptions eval;
  eval.align = false;  // both maps are in the ground-truth world frame
  run->errors = EvaluateTrajectory(run->trajectory, ds.ground_truth(), eval);
}

StampedPose Stamped(int64_t t, const SE2& p) {
  StampedPose s;
  s.timestamp_ns = t;
  s.world_from_body = p.ToIsometry3();
  return s;
}

int Main(int argc, char** argv) {
  std::string map_dir, loc_dir, segmenter = "classical", hint_text = "2.0,-1.5,3.0";
  int max_frames = 0;
  CLI::App app{"localization_bench: ours (map lines + localizer) vs probability grid map + ICP"};
  app.add_option("--map-dataset", map_dir, "data set the maps are built from (ground-truth poses)")->required();
  app.add_option("--dataset", loc_dir, "data set to localize (default: the mapping pass itself)");
  app.add_option("--segmenter", segmenter, "front end segmenter")
      ->check(CLI::IsMember({"classical", "labels"}))->capture_default_str();
  app.add_option("--hint-offset", hint_text, "hint = first ground-truth pose + DX m,DY m,DYAW deg")
      ->capture_default_str();
  app.add_option("--max-frames", max_frames, "only the first N frames of each pass (0 = all)");
  bool self_calibrate = true;
  app.add_flag("--self-calibrate,!--no-self-calibrate", self_calibrate,
               "each pass refines its camera rotations and heights from its own first frames, as a vehicle does "
               "(default on; off: the written rig)");
  bool wheel_scale = true;
  app.add_flag("--wheel-scale,!--no-wheel-scale", wheel_scale,
               "both odometries learn the wheels' scale from the gyro in turns (default on)");
  std::string errors_csv;
  app.add_option("--errors-csv", errors_csv,
                 "write per-frame errors vs ground truth to this file: t_ns, status, the position error of ours and "
                 "the grid, then each one's error along and across the true body and in yaw");
  CLI11_PARSE(app, argc, argv);
  double off[3];
  if (std::sscanf(hint_text.c_str(), "%lf,%lf,%lf", &off[0], &off[1], &off[2]) != 3) {
    std::fprintf(stderr, "localization_bench: --hint-offset wants DX,DY,DYAW_DEG, got '%s'\n", hint_text.c_str());
    return 2;
  }
  const bool same_pass = loc_dir.empty() || loc_dir == map_dir;

  auto map_pass = RunFrontEnd(map_dir, segmenter, max_frames, true, self_calibrate);
  if (!map_pass.ok()) {
    std::fprintf(stderr, "localization_bench: %s\n", std::string(map_pass.status().message()).c_str());
    return 1;
  }
  absl::StatusOr<Pass> other = absl::UnknownError("");
  if (!same_pass) {
    other = RunFrontEnd(loc_dir, segmenter, max_frames, false, self_calibrate);
    if (!other.ok()) {
      std::fprintf(stderr, "localization_bench: %s\n", std::string(other.status().message()).c_str());
      return 1;
    }
  }
  const Pass& loc = same_pass ? *map_pass : *other;

  // Both maps from the mapping pass's frames at the ground-truth poses.
  const auto m0 = Clock::now();
  KnownPoseMapper ours_mapper;
  for (size_t i = 0; i < map_pass->frames.size(); ++i)
    ours_mapper.AddFrame(map_pass->frames[i], map_pass->gt[i], map_pass->observed[i]);
  const std::vector<MapLine> lines = ours_mapper.Finish();
  size_t tile_bytes = 0;
  const MapFile map = MapFileFromLines(lines, "bench", 0, kDefaultTileSizeM, 1, &tile_bytes);
  // Through the file encoding, as `lessmap gtmap` + `lessmap localize` would see it.
  auto parsed = ParseMapFile(SerializeMapFile(map));
  if (!parsed.ok()) {
    std::fprintf(stderr, "localization_bench: %s\n", std::string(parsed.status().message()).c_str());
    return 1;
  }
  std::unique_ptr<MapSource> source = CreateFileMapSource(std::move(*parsed));
  const auto m1 = Clock::now();
  ProbabilityGridMap grid;
  for (size_t i = 0; i < map_pass->frames.size(); ++i) grid.AddFrame(map_pass->frames[i], map_pass->gt[i]);
  grid.Finish();
  const auto m2 = Clock::now();

  // Same hint, same frames, same odometry (ours runs its own Odometry inside the Localizer;
  // the baseline gets an identical one fed the same samples).
  const SE2 gt0 = loc.gt.front();
  const SE2 hint(gt0.translation() + Eigen::Vector2d(off[0], off[1]), gt0.yaw() + off[2] * M_PI / 180.0);
  LocalizerOptions options;
  options.odometry.wheel_scale.enabled = wheel_scale;
  options.odometry.wheel_scale = options.odometry.wheel_scale.WithAxles(loc.ds.rig().track_m, loc.ds.rig().wheelbase_m);
  Localizer ours(source.get(), options);
  ours.SetInitialHint(hint);
  Odometry odometry(options.odometry);
  GridMapLocalizer baseline(&grid);
  baseline.SetInitialHint(hint);
  Run ours_run, grid_run, grid_same;  // grid_same: the baseline on the frames ours reports
  // Start-up: frames (and metres driven) before each method reports its first pose.
  int ours_startup_frames = -1, grid_startup_frames = -1;
  std::FILE* csv = errors_csv.empty() ? nullptr : std::fopen(errors_csv.c_str(), "w");
  if (csv)
    std::fprintf(csv, "t_ns,status,ours_err_m,grid_err_m,ours_along_m,ours_across_m,ours_yaw_rad,grid_along_m,"
                      "grid_across_m,grid_yaw_rad\n");
  // The error of `est` in the true body frame: along and across the vehicle, and in yaw.
  auto body_error = [](const SE2& truth, const SE2& est) { return truth.inverse() * est; };
  const auto& imu = loc.ds.imu();
  const auto& wheel = loc.ds.wheel();
  size_t imu_i = 0, wheel_i = 0;
  for (size_t i = 0; i < loc.frames.size(); ++i) {
    const FrameFeatures& f = loc.frames[i];
    while (imu_i < imu.size() && imu[imu_i].timestamp_ns <= f.timestamp_ns) {
      ours.AddImu(imu[imu_i]);
      odometry.AddImu(imu[imu_i++]);
    }
    while (wheel_i < wheel.size() && wheel[wheel_i].timestamp_ns <= f.timestamp_ns) {
      ours.AddWheel(wheel[wheel_i]);
      odometry.AddWheel(wheel[wheel_i++]);
    }
    const auto t0 = Clock::now();
    auto r = ours.ProcessFrame(f);
    const auto t1 = Clock::now();
    const OdometryResult odom = odometry.ProcessFrame(f);
    const GridLocalizationResult g = baseline.ProcessFrame(f, odom.odom_from_body);
    const auto t2 = Clock::now();
    if (!r.ok()) {
      std::fprintf(stderr, "localization_bench: %s\n", std::string(r.status().message()).c_str());
      return 1;
    }
    if (csv) {
      // Before the grid has a pose its error is -1 and its signed errors are left empty.
      const SE2 eo = body_error(loc.gt[i], r->world_from_body);
      const SE2 eg = g.initialized ? body_error(loc.gt[i], g.world_from_body) : SE2();
      std::fprintf(csv, "%lld,%s,%.4f,%.4f,%.4f,%.4f,%.5f", static_cast<long long>(f.timestamp_ns),
                   LocalizationStatusName(r->status), eo.translation().norm(),
                   g.initialized ? eg.translation().norm() : -1.0, eo.translation().x(), eo.translation().y(),
                   eo.yaw());
      if (g.initialized)
        std::fprintf(csv, ",%.4f,%.4f,%.5f\n", eg.translation().x(), eg.translation().y(), eg.yaw());
      else
        std::fprintf(csv, ",,,\n");
    }
    if (r->status != LocalizationStatus::kInitializing && ours_startup_frames < 0)
      ours_startup_frames = static_cast<int>(i);
    if (g.initialized && grid_startup_frames < 0) grid_startup_frames = static_cast<int>(i);
    // Every frame from the first reported pose on counts, whatever its status.
    if (ours_startup_frames >= 0) {
      ours_run.trajectory.push_back(Stamped(f.timestamp_ns, r->world_from_body));
      ours_run.ms.push_back(Ms(t0, t1));
      ours_run.valid += r->valid;
    }
    if (g.initialized && ours_startup_frames >= 0)
      grid_same.trajectory.push_back(Stamped(f.timestamp_ns, g.world_from_body));
    if (g.initialized) {
      grid_run.trajectory.push_back(Stamped(f.timestamp_ns, g.world_from_body));
      grid_run.ms.push_back(Ms(t1, t2));
      grid_run.valid += g.valid;
    }
  }
  if (csv) std::fclose(csv);
  Evaluate(loc.ds, &ours_run);
  Evaluate(loc.ds, &grid_run);
  Evaluate(loc.ds, &grid_same);
  auto startup_m = [&](int frames) {
    double m = 0.0;
    for (int k = 1; k <= frames && k < static_cast<int>(loc.gt.size()); ++k)
      m += (loc.gt[k].translation() - loc.gt[k - 1].translation()).norm();
    return m;
  };

  std::printf("mapping pass: %s (%zu frames, preset %s); localization pass: %s (%zu frames)%s\n",
              map_dir.c_str(), map_pass->frames.size(), map_pass->ds.meta().preset.c_str(), loc.dir.c_str(),
              loc.frames.size(),
              same_pass ? "  [SAME pass as the map: optimistic, no second drive]" : "");
  std::printf("hint: first ground-truth pose + (%.2f m, %.2f m, %.1f deg); front end %s, %s rig, median %.1f "
              "ms/frame\n",
              off[0], off[1], off[2], segmenter.c_str(), self_calibrate ? "self-calibrated" : "written",
              Median(loc.frontend_ms));
  std::printf("maps from ground-truth poses: ours %zu lines, %zu tile bytes (%.0f ms); grid %zu marking cells of "
              "%.0f cm, %zu dense bytes (%.0f ms)\n",
              lines.size(), tile_bytes, Ms(m0, m1), grid.marking_cells().size(), 100 * grid.options().cell_m,
              grid.dense_bytes(), Ms(m1, m2));
  auto row = [](const char* name, const Run& ours_r, const Run& grid_r, auto value, const char* fmt) {
    std::printf("  %-28s", name);
    for (const Run* r : {&ours_r, &grid_r}) {
      if (r->errors.ok()) std::printf(fmt, value(*r));
      else std::printf("%14s", "n/a");
    }
    std::printf("\n");
  };
  std::printf("  %-28s%14s%14s\n", "", "ours", "grid+ICP");
  row("ATE RMSE [m]", ours_run, grid_run, [](const Run& r) { return r.errors->ate_rmse_m; }, "%14.4f");
  row("ATE max [m]", ours_run, grid_run, [](const Run& r) { return r.errors->ate_max_m; }, "%14.4f");
  row("yaw RMSE [deg]", ours_run, grid_run, [](const Run& r) { return r.errors->yaw_rmse_rad * 180 / M_PI; }, "%14.3f");
  row("poses evaluated", ours_run, grid_run, [](const Run& r) { return static_cast<double>(r.errors->matched); }, "%14.0f");
  row("frames with a valid fix", ours_run, grid_run, [](const Run& r) { return static_cast<double>(r.valid); }, "%14.0f");
  std::printf("  %-28s%14d%14d\n", "frames before first pose", ours_startup_frames, grid_startup_frames);
  std::printf("  %-28s%14.2f%14.2f\n", "metres before first pose", startup_m(ours_startup_frames),
              startup_m(grid_startup_frames));
  row("median ms/frame (loc+odom)", ours_run, grid_run, [](const Run& r) { return Median(r.ms); }, "%14.2f");
  if (grid_same.errors.ok())
    std::printf("  grid+ICP on the same %zu frames as ours: ATE RMSE %.4f m, max %.4f m\n",
                grid_same.errors->matched, grid_same.errors->ate_rmse_m, grid_same.errors->ate_max_m);
  if (ours_run.errors.ok() && grid_run.errors.ok() && grid_run.errors->ate_rmse_m > 0) {
    const double ratio = ours_run.errors->ate_rmse_m / grid_run.errors->ate_rmse_m;
    std::printf("RMSE ratio ours/grid %.3f (ours %.0f%% lower)\n", ratio, 100.0 * (1.0 - ratio));
  }
  for (const auto* p : {&ours_run, &grid_run})
    if (!p->errors.ok()) std::printf("%s: %s\n", p == &ours_run ? "ours" : "grid", std::string(p->errors.status().message()).c_str());
  return 0;
}

}  // namespace
}  // namespace lessmap::bench

int main(int argc, char** argv) { return lessmap::bench::Main(argc, argv); }
