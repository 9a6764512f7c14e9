// `lessmap eval ...`: evaluation against ground truth. `eval frontend` scores the front end's
// lines against world.geojson; other evaluations (trajectories, maps) attach to the same
// `eval` parent.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client_sdk/tools/commands.h"
#include "client_sdk/tools/frontend_flags.h"
#include "common/eval/frontend_eval.h"
#include "common/eval/ground_truth.h"

namespace lessmap::tools {
namespace {

struct EvalFrontEndArgs {
  std::string dataset;
  int every = 1;
  std::string json_path;
  // Diagnostic: "truth" projects with the recorded ground-truth pitch/roll instead of the
  // IMU estimate (an upper bound for the attitude compensation; evaluation only).
  std::string attitude = "imu";
  FrontEndFlags fe;
};

// Pitch and roll of a recorded world_from_body (Z-Y-X), for --attitude truth only.
BodyAttitude GroundTruthAttitude(const StampedPose& pose) {
  const Eigen::Matrix3d r = pose.world_from_body.linear();
  BodyAttitude a;
  a.pitch_rad = -std::asin(std::clamp(r(2, 0), -1.0, 1.0));
  a.roll_rad = std::atan2(r(2, 1), r(2, 2));
  return a;
}

absl::Status RunEvalFrontEnd(const EvalFrontEndArgs& a) {
  auto ds = Dataset::Open(a.dataset);
  if (!ds.ok()) return ds.status();
  auto gt = LoadGroundTruth(ds->world_geojson_path());
  if (!gt.ok()) return gt.status();
  auto fe = MakeFrontEnd(*ds, a.fe);
  if (!fe.ok()) return fe.status();
  cv::setNumThreads(1);  // the budget is for one core
  FrontEndEvaluator evaluator(*gt, fe->stitcher(), ds->rig(), fe->options().stitch);
  std::vector<double> ms;
  size_t points = 0, lines = 0;
  SensorCursor sensors(*ds);
  double att_err2[2] = {0, 0};
  int att_n = 0;
  for (size_t i = 0; i < ds->num_frames(); i += static_cast<size_t>(a.every)) {
    auto images = ds->LoadImages(i);
    if (!images.ok()) return images.status();
    const int64_t t = ds->frame_timestamps()[i];
    auto pose = GroundTruthPose(*ds, t);
    if (!pose.ok()) return pose.status();
    if (a.attitude == "imu") sensors.FeedUntil(t, *fe);
    const BodyAttitude truth = GroundTruthAttitude(*pose);
    const BodyAttitude used = a.attitude == "truth" ? truth : fe->EstimatedAttitude(t);
    att_err2[0] += std::pow(used.pitch_rad - truth.pitch_rad, 2);
    att_err2[1] += std::pow(used.roll_rad - truth.roll_rad, 2);
    ++att_n;
    const auto t0 = std::chrono::steady_clock::now();
    auto features = fe->Process(*images, t, used);
    const auto t1 = std::chrono::steady_clock::now();
    if (!features.ok()) return features.status();
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    points += features->points.size();
    lines += features->lines.size();
    evaluator.AddFrame(*features, pose->Planar());
    if (ms.size() % 20 == 0) std::cerr << "\r" << i + 1 << "/" << ds->num_frames() << std::flush;
  }
  std::cerr << "\r";
  if (ms.empty()) return absl::FailedPreconditionError("no frames evaluated");
  std::vector<double> sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted[sorted.size() / 2];
  const double p90 = sorted[std::min(sorted.size() - 1, sorted.size() * 9 / 10)];
  const FrontEndScore& s = evaluator.total();
  const double n = static_cast<double>(s.frames);
  std::printf("front end on %s (preset %s, segmenter %s, %d frames)\n", ds->dir().c_str(),
              ds->meta().preset.c_str(), a.fe.segmenter.c_str(), s.frames);
  std::printf("  %-44s %10s\n", "metric", "value");
  std::printf("  %-44s %9.2f%%\n", "precision (line length within 3 cm, normal ok)", 100 * s.precision());
  std::printf("  %-44s %9.2f%%\n", "recall (visible edge length within 6 m)", 100 * s.recall());
  std::printf("  %-44s %9.2f%%\n", "off edge (line length over 3 cm off any edge)", 100 * s.off_edge_fraction());
  std::printf("  %-44s %9.2f%%\n", "  of it artificial edges (view/occluder cut)", 100 * s.artificial_edge_fraction());
  std::printf("  %-44s %9.2f%%\n", "  of it false lines (over 10 cm from any edge)", 100 * s.false_fraction());
  std::printf("  %-44s %5.1f %5.1f %5.1f\n", "recall by range 0-2, 2-4, 4-6 m [%]", 100 * s.band_recall(0),
              100 * s.band_recall(1), 100 * s.band_recall(2));
  std::string by_camera;
  for (int c = 0; c < fe->stitcher().num_cameras() && c < FrontEndScore::kMaxCameras; ++c)
    by_camera += absl::StrFormat(" %s %.1f", ds->rig().cameras[c].name, 100 * s.camera_precision(c));
  std::printf("  %-44s%s\n", "precision by camera [%]", by_camera.c_str());
  std::printf("  %-44s %10.1f\n", "lines per frame", lines / n);
  std::printf("  %-44s %10.0f\n", "contour points per frame", points / n);
  std::printf("  %-44s %10.2f\n", "extracted line length per frame [m]", s.extracted_m / n);
  std::printf("  %-44s %10.2f\n", "visible true edge length per frame [m]", s.visible_m / n);
  std::printf("  %-44s %6.3f %.3f\n", "attitude error RMS pitch, roll [deg]",
              std::sqrt(att_err2[0] / att_n) * 180 / M_PI, std::sqrt(att_err2[1] / att_n) * 180 / M_PI);
  std::printf("  %-44s %10.2f\n", "time per frame, median [ms, 1 thread]", median);
  std::printf("  %-44s %10.2f\n", "time per frame, p90 [ms, 1 thread]", p90);
  if (!a.json_path.empty()) {
    nlohmann::json j = {{"dataset", ds->dir()}, {"preset", ds->meta().preset},
                        {"segmenter", a.fe.segmenter}, {"frames", s.frames},
                        {"precision", s.precision()}, {"recall", s.recall()},
                        {"off_edge_fraction", s.off_edge_fraction()},
                        {"artificial_edge_fraction", s.artificial_edge_fraction()},
                        {"false_fraction", s.false_fraction()},
                        {"recall_by_range", {s.band_recall(0), s.band_recall(1), s.band_recall(2)}},
                        {"lines_per_frame", lines / n}, {"points_per_frame", points / n},
                        {"extracted_m", s.extracted_m}, {"visible_m", s.visible_m},
                        {"median_ms", median}, {"p90_ms", p90}};
    std::ofstream out(a.json_path);
    out << j.dump(2) << "\n";
    if (!out) return absl::DataLossError(absl::StrCat("cannot write ", a.json_path));
  }
  return absl::OkStatus();
}

}  // namespace

CLI::App* RegisterEvalCommand(CLI::App& app) {
  CLI::App* eval = app.add_subcommand("eval", "Evaluate against a data set's ground truth");
  eval->require_subcommand(1);
  auto args = std::make_shared<EvalFrontEndArgs>();
  CLI::App* fe = eval->add_subcommand(
      "frontend",
      "Score the front end's lines on every N-th frame against world.geojson: precision, "
      "recall of visible edges within 6 m, artificial-edge fraction, time per frame");
  fe->add_option("DATASET", args->dataset, "data set directory")->required();
  fe->add_option("--every", args->every, "use every N-th frame")->check(CLI::PositiveNumber);
  fe->add_option("--json", args->json_path, "also write the figures to this JSON file");
  fe->add_option("--attitude", args->attitude,
                 "body pitch/roll for the projection: imu (estimated from the IMU and wheels, "
                 "default), none (level body), truth (recorded ground truth: diagnostic bound)")
      ->check(CLI::IsMember({"imu", "none", "truth"}));
  AddFrontEndFlags(fe, &args->fe);
  fe->callback([args] {
    const absl::Status st = RunEvalFrontEnd(*args);
    if (!st.ok()) {
      std::cerr << "lessmap eval frontend: " << st.message() << "\n";
      throw CLI::RuntimeError(kExitFailure);
    }
  });
  return eval;
}

}  // namespace lessmap::tools
