#include "client_sdk/tools/frontend_flags.h"

#include <algorithm>
#include <cstdlib>
#include <iostream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace lessmap::tools {

void AddFrontEndFlags(CLI::App* cmd, FrontEndFlags* flags) {
  cmd->add_option("--segmenter", flags->segmenter,
                  "classical (RGB, default), labels (the data set's label masks) or dnn")
      ->check(CLI::IsMember({"classical", "labels", "dnn"}));
  cmd->add_option("--model", flags->model_path, "ONNX model for --segmenter dnn");
  cmd->add_option("--cell", flags->cell_m, "bird's-eye cell size [m]")->check(CLI::Range(0.005, 0.2));
  cmd->add_option("--min-confidence", flags->min_confidence,
                  "eq. (4) confidence below which a bird's-eye cell is unknown")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_flag("--self-calibrate,!--no-self-calibrate", flags->self_calibrate,
                "refine the camera rotations and heights from the first driving frames (default on)");
  cmd->add_option("--calib-frames", flags->calib_frames, "frames for --self-calibrate")
      ->check(CLI::Range(10, 2000));
  cmd->add_option("--calib-spacing", flags->calib_spacing_m,
                  "least rear-axle travel between two --self-calibrate frames [m]")
      ->check(CLI::Range(0.0, 5.0));
  cmd->add_option("--calib-max-accel", flags->calib_max_accel_mps2,
                  "largest lateral and longitudinal acceleration around a --self-calibrate frame "
                  "[m/s^2]")
      ->check(CLI::Range(0.05, 10.0));
  cmd->add_option("--calib-rotation-sigma", flags->calib_rotation_sigma_deg,
                  "prior on each camera's rotation correction in --self-calibrate [deg]")
      ->check(CLI::Range(0.01, 10.0));
  cmd->add_option("--calib-height-sigma", flags->calib_height_sigma_m,
                  "prior on each camera's height change in --self-calibrate [m]; 0 holds the "
                  "written heights")
      ->check(CLI::Range(0.0, 0.1));
  cmd->add_flag("--imu-attitude,!--no-imu-attitude", flags->imu_attitude,
                "project to the ground with the body pitch/roll estimated from the IMU and "
                "wheels (default on)");
  cmd->add_flag("--calib-imu-attitude,!--no-calib-imu-attitude", flags->calib_imu_attitude,
                "the same in the self-calibration's front end (default on)");
}

namespace {

absl::StatusOr<FrontEnd> MakeFrontEndForRig(const Dataset& dataset, const Rig& rig,
                                            const FrontEndFlags& flags) {
  SegmenterOptions so;
  so.name = flags.segmenter;
  so.dataset_dir = dataset.dir();
  so.dnn.model_path = flags.model_path;
  if (so.name == "labels" && !dataset.has_labels())
    return absl::FailedPreconditionError(
        absl::StrCat("data set ", dataset.dir(), " has no label masks (*_label.png)"));
  auto segmenter = CreateSegmenter(so);
  if (!segmenter.ok()) return segmenter.status();
  FrontEndOptions options;
  options.grid.cell_m = flags.cell_m;
  if (flags.min_confidence >= 0.0) options.stitch.min_confidence = flags.min_confidence;
  options.compensate_attitude = flags.imu_attitude;
  return FrontEnd::Create(rig, options, std::move(*segmenter));
}

}  // namespace

absl::StatusOr<ExtrinsicRefinementResult> SelfCalibrate(const Dataset& dataset,
                                                        const FrontEndFlags& flags) {
  FrontEndFlags calib_flags = flags;
  calib_flags.imu_attitude = flags.calib_imu_attitude;
  auto fe = MakeFrontEndForRig(dataset, dataset.rig(), calib_flags);
  if (!fe.ok()) return fe.status();
  ExtrinsicRefinementOptions options;
  options.max_frames = flags.calib_frames;
  options.min_frame_motion_m = flags.calib_spacing_m;
  options.max_lateral_accel_mps2 = flags.calib_max_accel_mps2;
  options.max_longitudinal_accel_mps2 = flags.calib_max_accel_mps2;
  options.rotation_prior_sigma_rad = flags.calib_rotation_sigma_deg * M_PI / 180.0;
  options.height_prior_sigma_m = flags.calib_height_sigma_m;
  auto result = SelfCalibrateDrive(
      dataset.rig(), *fe, dataset.frame_timestamps(), dataset.imu(), dataset.wheel(),
      [&dataset](size_t i) { return dataset.LoadImages(i); }, options,
      [](size_t done, size_t total) {
        if (done % 20 == 0) std::cerr << "\rself-calibration: frame " << done << "/" << total << std::flush;
      });
  std::cerr << "\r";
  return result;
}

std::string CalibrationSummary(const ExtrinsicRefinementResult& r) {
  std::string s = absl::StrCat("self-calibration ", CalibrationQualityName(r.quality), ": ", r.message,
                               absl::StrFormat(", wheel scale %.5f, %.1f s; correction", r.wheel_scale,
                                               r.solve_seconds));
  for (const CameraCorrection& c : r.cameras)
    absl::StrAppend(&s, absl::StrFormat(" %s %.2f deg%s", c.name, c.angle_deg, c.estimated ? "" : " (held)"));
  return s;
}

absl::StatusOr<FrontEnd> MakeFrontEnd(const Dataset& dataset, const FrontEndFlags& flags) {
  if (!flags.self_calibrate) return MakeFrontEndForRig(dataset, dataset.rig(), flags);
  auto calib = SelfCalibrate(dataset, flags);
  if (!calib.ok()) return calib.status();
  std::cerr << CalibrationSummary(*calib) << "\n";
  return MakeFrontEndForRig(dataset, calib->rig, flags);
}

absl::StatusOr<StampedPose> GroundTruthPose(const Dataset& dataset, int64_t t) {
  const auto& gt = dataset.ground_truth();
  if (gt.empty()) return absl::NotFoundError(absl::StrCat("data set ", dataset.dir(), " has no ground truth"));
  const StampedPose* best = NearestPose(gt, t, 5'000'000);
  if (best == nullptr)
    return absl::NotFoundError(absl::StrCat("no ground-truth pose within 5 ms of ", t));
  return *best;
}

}  // namespace lessmap::tools
