// Registration bench (DESIGN.md section 17): ours (normal-assisted point-to-line, against a
// frame target and against a lines-only target) vs plain point-to-point ICP on the same
// frame pairs in one run. Prints time, error and iteration statistics and the speed ratio.
//
//   build/bin/registration_bench [--pairs 200] [--seed 1] [--init-sigma-m 0.05]
//                                [--init-sigma-deg 1] [--icp-max-iterations 20]
//   build/bin/registration_bench --dataset DIR [--segmenter classical|labels] [--frame-step 1]
// The second form runs the real front end on a simulated data set's consecutive frames and
// takes the truth from its groundtruth.tum.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <ctime>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

#include "absl/status/statusor.h"
#include "common/frontend/front_end.h"
#include "common/io/dataset.h"
#include "common/io/sensor_cursor.h"
#include "common/registration/point_to_line.h"
#include "tests/bench/point_icp.h"
#include "tests/bench/synthetic_frames.h"

namespace lessmap::bench {
namespace {

// Thread CPU time by default: the bench machine is shared, and preemption by other jobs
// would otherwise show up as registration time. --wall-clock switches to steady_clock.
bool g_wall_clock = false;
double NowMs() {
  if (g_wall_clock) {
    return std::chrono::duration<double, std::milli>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
  }
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}
struct Stopwatch {
  double t0 = NowMs();
  double Ms() const { return NowMs() - t0; }
};

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(std::floor(q * (v.size() - 1) + 0.5)));
  return v[k];
}

struct Series {
  explicit Series(std::string n) : name(std::move(n)) {}
  std::string name;
  std::vector<double> build_ms, reg_ms, trans_err_m, yaw_err_rad, iterations;
  int converged = 0;

  void Add(double build, double reg, const SE2& est, const SE2& truth, int iters, bool conv) {
    build_ms.push_back(build);
    reg_ms.push_back(reg);
    trans_err_m.push_back((est.translation() - truth.translation()).norm());
    yaw_err_rad.push_back(std::abs(NormalizeAngle(est.yaw() - truth.yaw())));
    iterations.push_back(iters);
    converged += conv;
  }
  void Print() const {
    std::printf("| %-24s | %6.3f | %6.3f | %6.3f | %5.1f | %6.2f | %6.2f | %6.3f | %6.3f | %5.1f |\n",
                name.c_str(), Percentile(build_ms, 0.5), Percentile(reg_ms, 0.5),
                Percentile(reg_ms, 0.9), Percentile(iterations, 0.5),
                100.0 * Percentile(trans_err_m, 0.5), 100.0 * Percentile(trans_err_m, 0.9),
                Percentile(yaw_err_rad, 0.5) * 180.0 / M_PI,
                Percentile(yaw_err_rad, 0.9) * 180.0 / M_PI,
                100.0 * converged / std::max<size_t>(1, reg_ms.size()));
  }
};

// The planar ground-truth pose nearest to `t` (within 5 ms).
absl::StatusOr<SE2> TruthAt(const Dataset& ds, int64_t t) {
  const StampedPose* best = NearestPose(ds.ground_truth(), t, 5'000'000);
  if (!best)
    return absl::NotFoundError("no ground-truth pose within 5 ms of frame " + std::to_string(t));
  return best->Planar();
}

// Consecutive frame pairs of a data set through the real front end.
absl::StatusOr<std::vector<FramePair>> DatasetPairs(const std::string& dir,
                                                    const std::string& segmenter_name,
                                                    int frame_step, int max_pairs,
                                                    const PairOptions& po, uint32_t seed) {
  auto ds = Dataset::Open(dir);
  if (!ds.ok()) return ds.status();
  SegmenterOptions so;
  so.name = segmenter_name;
  so.dataset_dir = ds->dir();
  auto segmenter = CreateSegmenter(so);
  if (!segmenter.ok()) return segmenter.status();
  auto fe = FrontEnd::Create(ds->rig(), FrontEndOptions{}, std::move(*segmenter));
  if (!fe.ok()) return fe.status();
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::vector<FramePair> pairs;
  FrameFeatures prev;
  SE2 prev_pose;
  bool have_prev = false;
  SensorCursor sensors(*ds);
  for (size_t f = 0; f < ds->num_frames() && static_cast<int>(pairs.size()) < max_pairs;
       f += frame_step) {
    const int64_t t = ds->frame_timestamps()[f];
    std::vector<cv::Mat> images;
    for (size_t c = 0; c < ds->rig().cameras.size(); ++c) {
      auto img = ds->LoadImage(f, c);
      if (!img.ok()) return img.status();
      images.push_back(std::move(*img));
    }
    // The front end's body attitude from the IMU and wheels up to the frame.
    sensors.FeedUntil(t, *fe);
    auto features = fe->Process(images, t);
    if (!features.ok()) return features.status();
    auto pose = TruthAt(*ds, t);
    if (!pose.ok()) return pose.status();
    if (have_prev) {
      FramePair p;
      p.target = std::move(prev);
      p.source = *features;
      p.world_from_target = prev_pose;
      p.world_from_source = *pose;
      p.target_from_source = prev_pose.inverse() * *pose;
      p.initial_target_from_source =
          p.target_from_source * SE2(po.initial_sigma_m * gauss(rng), po.initial_sigma_m * gauss(rng),
                                     po.initial_sigma_rad * gauss(rng));
      pairs.push_back(std::move(p));
    }
    prev = std::move(*features);
    prev_pose = *pose;
    have_prev = true;
  }
  if (pairs.empty()) return absl::InvalidArgumentError("data set " + dir + " has fewer than two frames");
  return pairs;
}

int Run(int argc, char** argv) {
  CLI::App app{"Registration bench: ours vs point-to-point ICP on the same frame pairs"};
  int pairs = 200;
  uint32_t seed = 1;
  double init_sigma_m = 0.05, init_sigma_deg = 1.0;
  int icp_max_iterations = 20;
  double max_range_m = 8.0;
  app.add_option("--pairs", pairs, "number of frame pairs")->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "layout and pose seed");
  app.add_option("--init-sigma-m", init_sigma_m, "initial-guess error per axis (m)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--init-sigma-deg", init_sigma_deg, "initial-guess yaw error (deg)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--icp-max-iterations", icp_max_iterations,
                 "iteration limit of the point-to-point baseline (ours uses the default 20)")
      ->check(CLI::PositiveNumber);
  app.add_option("--max-range-m", max_range_m, "feature range around the vehicle")
      ->check(CLI::PositiveNumber);
  std::string dataset_dir, segmenter_name = "classical";
  int frame_step = 1;
  app.add_option("--dataset", dataset_dir, "use a simulated data set's frames (real front end)")
      ->check(CLI::ExistingDirectory);
  app.add_option("--segmenter", segmenter_name, "front end segmenter for --dataset")
      ->check(CLI::IsMember({"classical", "labels"}));
  app.add_option("--frame-step", frame_step, "pair frame i with frame i + step (--dataset)")
      ->check(CLI::PositiveNumber);
  app.add_flag("--wall-clock", g_wall_clock, "time with the wall clock instead of thread CPU time");
  CLI11_PARSE(app, argc, argv);

  FrameOptions frame_options;
  frame_options.max_range_m = max_range_m;
  SyntheticFrames gen(seed, LotOptions{}, frame_options);
  PairOptions pair_options;
  pair_options.initial_sigma_m = init_sigma_m;
  pair_options.initial_sigma_rad = init_sigma_deg * M_PI / 180.0;

  const RegistrationOptions ours_options;
  RegistrationOptions icp_options;
  icp_options.max_iterations = icp_max_iterations;

  Series ours{"ours (frame, grid NN)"}, ours_kd{"ours (frame, kd-tree NN)"},
      ours_lines{"ours (lines target)"},
      icp{"point-to-point ICP"}, init{"initial guess"};
  std::vector<FramePair> all_pairs;
  if (!dataset_dir.empty()) {
    auto loaded = DatasetPairs(dataset_dir, segmenter_name, frame_step, pairs + 3, pair_options, seed);
    if (!loaded.ok()) {
      std::fprintf(stderr, "registration_bench: %s\n", std::string(loaded.status().message()).c_str());
      return 1;
    }
    all_pairs = std::move(*loaded);
  } else {
    for (int i = 0; i < pairs + 3; ++i) all_pairs.push_back(gen.NextPair(pair_options));
  }
  const int warmup_pairs = std::min<int>(3, static_cast<int>(all_pairs.size()) - 1);
  std::vector<double> source_points, target_points;
  for (size_t i = 0; i < all_pairs.size(); ++i) {
    const FramePair& p = all_pairs[i];
    const bool warmup = static_cast<int>(i) < warmup_pairs;
    Stopwatch sw;
    const RegistrationTarget target = RegistrationTarget::FromFrame(p.target);
    const double build_ours = sw.Ms();
    sw = Stopwatch();
    const RegistrationResult r =
        Register(p.source.points, target, p.initial_target_from_source, ours_options);
    const double reg_ours = sw.Ms();

    RegistrationTargetOptions kd_options;
    kd_options.nearest_index = RegistrationTargetOptions::NearestIndex::kKdTree;
    sw = Stopwatch();
    const RegistrationTarget kd_target = RegistrationTarget::FromFrame(p.target, kd_options);
    const double build_kd = sw.Ms();
    sw = Stopwatch();
    const RegistrationResult rk =
        Register(p.source.points, kd_target, p.initial_target_from_source, ours_options);
    const double reg_kd = sw.Ms();

    sw = Stopwatch();
    const RegistrationTarget line_target = RegistrationTarget::FromLines(p.target.lines);
    const double build_lines = sw.Ms();
    sw = Stopwatch();
    const RegistrationResult rl =
        Register(p.source.points, line_target, p.initial_target_from_source, ours_options);
    const double reg_lines = sw.Ms();

    sw = Stopwatch();
    const PointIcpTarget icp_target(p.target.points);
    const double build_icp = sw.Ms();
    sw = Stopwatch();
    const PointIcpResult ri =
        PointToPointIcp(p.source.points, icp_target, p.initial_target_from_source, icp_options);
    const double reg_icp = sw.Ms();
    if (warmup) continue;
    if (std::getenv("LESSMAP_BENCH_VERBOSE")) {
      const double e = (r.target_from_source.translation() - p.target_from_source.translation()).norm();
      const double e0 =
          (p.initial_target_from_source.translation() - p.target_from_source.translation()).norm();
      std::printf("pair %zu: err %.3f init %.3f icp %.3f degenerate %d inliers %.2f iters %d pts %zu/%zu\n", i,
                  e, e0, (ri.target_from_source.translation() - p.target_from_source.translation()).norm(),
                  r.degenerate, r.inlier_ratio, r.iterations, p.source.points.size(), p.target.points.size());
    }

    source_points.push_back(p.source.points.size());
    target_points.push_back(p.target.points.size());
    ours.Add(build_ours, reg_ours, r.target_from_source, p.target_from_source, r.iterations,
             r.converged);
    ours_kd.Add(build_kd, reg_kd, rk.target_from_source, p.target_from_source, rk.iterations,
                rk.converged);
    ours_lines.Add(build_lines, reg_lines, rl.target_from_source, p.target_from_source,
                   rl.iterations, rl.converged);
    icp.Add(build_icp, reg_icp, ri.target_from_source, p.target_from_source, ri.iterations,
            ri.converged);
    init.Add(0, 0, p.initial_target_from_source, p.target_from_source, 0, false);
  }

  std::printf("source: %s\n", dataset_dir.empty() ? "synthetic frame pairs (tests/bench/synthetic_frames)"
                                                  : ("data set " + dataset_dir + ", front end " +
                                                     segmenter_name).c_str());
  std::printf("registration bench: %zu pairs, seed %u, source points median %.0f (p10 %.0f, p90 %.0f), "
              "target points median %.0f\n",
              ours.reg_ms.size(), seed, Percentile(source_points, 0.5), Percentile(source_points, 0.1),
              Percentile(source_points, 0.9), Percentile(target_points, 0.5));
  std::printf("%s; initial guess sigma %.3f m, %.2f deg; ICP max iterations %d; "
              "times are %s\n\n",
              dataset_dir.empty() ? "motion 0.1-0.4 m, 1-5 deg" : "motion from the data set",
              init_sigma_m, init_sigma_deg, icp_max_iterations,
              g_wall_clock ? "wall clock" : "thread CPU time");
  std::printf("| %-24s | %6s | %6s | %6s | %5s | %6s | %6s | %6s | %6s | %5s |\n", "method",
              "build", "reg", "reg", "iters", "terr", "terr", "yawerr", "yawerr", "conv");
  std::printf("| %-24s | %6s | %6s | %6s | %5s | %6s | %6s | %6s | %6s | %5s |\n", "",
              "ms med", "ms med", "ms p90", "med", "cm med", "cm p90", "deg med", "deg p90", "%");
  std::printf("|%s|\n", std::string(106, '-').c_str());
  ours.Print();
  ours_kd.Print();
  ours_lines.Print();
  icp.Print();
  init.Print();
  const double ratio = Percentile(icp.reg_ms, 0.5) / std::max(1e-9, Percentile(ours.reg_ms, 0.5));
  const double ratio_total =
      (Percentile(icp.reg_ms, 0.5) + Percentile(icp.build_ms, 0.5)) /
      std::max(1e-9, Percentile(ours.reg_ms, 0.5) + Percentile(ours.build_ms, 0.5));
  const double ratio_kd = Percentile(icp.reg_ms, 0.5) / std::max(1e-9, Percentile(ours_kd.reg_ms, 0.5));
  std::printf("\nspeed ratio (ICP / ours, median registration time): %.1fx; with target build: %.1fx; "
              "same kd-tree NN as ICP: %.1fx\n",
              ratio, ratio_total, ratio_kd);
  return 0;
}

}  // namespace
}  // namespace lessmap::bench

int main(int argc, char** argv) { return lessmap::bench::Run(argc, argv); }
