// `lessmap calib`: extrinsic self-calibration of a data set's rig from its own driving
// (client_sdk/calibration), written as a calibration directory; and `lessmap eval calib`,
// which compares two rigs (for evaluation against an oracle rig only).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

#include <nlohmann/json.hpp>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "client_sdk/tools/commands.h"
#include "client_sdk/tools/frontend_flags.h"
#include "common/eval/calibration_eval.h"
#include "common/io/dataset.h"

namespace lessmap::tools {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

struct CalibArgs {
  std::string dataset;
  std::string out_dir;
  std::string json_path;
  FrontEndFlags fe;
};

absl::Status RunCalib(const CalibArgs& a) {
  auto ds = Dataset::Open(a.dataset);
  if (!ds.ok()) return ds.status();
  auto r = SelfCalibrate(*ds, a.fe);
  if (!r.ok()) return r.status();
  std::cout << CalibrationSummary(*r) << "\n";
  std::printf("%-8s %9s %28s %10s %9s\n", "camera", "angle_deg", "rotation_vector_deg (camera)", "height_cm",
              "residuals");
  for (const CameraCorrection& c : r->cameras)
    std::printf("%-8s %9.3f   [%7.3f %7.3f %7.3f] %10.2f %12d%s\n", c.name.c_str(), c.angle_deg,
                c.rotation_rad.x() * kRadToDeg, c.rotation_rad.y() * kRadToDeg,
                c.rotation_rad.z() * kRadToDeg, 100.0 * c.height_m, c.num_residuals,
                c.estimated ? "" : " held");
  if (auto st = WriteRig(r->rig, a.out_dir); !st.ok()) return st;
  std::cout << "wrote " << a.out_dir << "/rig.yaml ("
            << (r->accepted() ? "refined rig" : "written rig unchanged") << ")\n";
  if (!a.json_path.empty()) {
    nlohmann::json j;
    j["quality"] = CalibrationQualityName(r->quality);
    j["message"] = r->message;
    j["rms_before_m"] = r->rms_before_m;
    j["rms_after_m"] = r->rms_after_m;
    j["inliers_before"] = r->inliers_before;
    j["inliers_after"] = r->inliers_after;
    j["cost_before"] = r->cost_before;
    j["cost_after"] = r->cost_after;
    j["frames"] = r->frames_used;
    j["gyro_bias_radps"] = r->gyro_bias_radps;
    j["seconds"] = r->solve_seconds;
    for (const CameraCorrection& c : r->cameras)
      j["cameras"].push_back({{"name", c.name},
                              {"angle_deg", c.angle_deg},
                              {"height_m", c.height_m},
                              {"rotation_rad", {c.rotation_rad.x(), c.rotation_rad.y(), c.rotation_rad.z()}},
                              {"residuals", c.num_residuals},
                              {"estimated", c.estimated}});
    std::ofstream f(a.json_path);
    f << j.dump(2) << "\n";
    if (!f) return absl::InternalError(absl::StrCat("cannot write ", a.json_path));
  }
  return absl::OkStatus();
}

// A calibration directory, or the path of its rig.yaml.
std::string CalibDir(const std::string& path) {
  if (absl::EndsWith(path, ".yaml")) {
    const size_t slash = path.find_last_of('/');
    return slash == std::string::npos ? "." : path.substr(0, slash);
  }
  return path;
}

struct EvalCalibArgs {
  std::string est, gt;
};

absl::Status RunEvalCalib(const EvalCalibArgs& a) {
  auto est = ReadRig(CalibDir(a.est));
  if (!est.ok()) return est.status();
  auto gt = ReadRig(CalibDir(a.gt));
  if (!gt.ok()) return gt.status();
  if (est->cameras.size() != gt->cameras.size())
    return absl::InvalidArgumentError(absl::StrCat("rigs differ in camera count: ", est->cameras.size(),
                                                   " vs ", gt->cameras.size()));
  std::printf("%-8s %13s %15s %18s %14s %14s\n", "camera", "rot_error_deg", "trans_error_cm", "ground_rms_cm",
              "scale_x_pct", "scale_y_pct");
  double worst = 0.0, sum = 0.0, ground_sum = 0.0, scale_sum = 0.0;
  for (size_t c = 0; c < gt->cameras.size(); ++c) {
    const auto& e = est->cameras[c].body_from_camera;
    const auto& g = gt->cameras[c].body_from_camera;
    const double rot = RotationAngleBetween(e.linear(), g.linear()) * kRadToDeg;
    const double trans = (e.translation() - g.translation()).norm() * 100.0;
    const GroundProjectionError ge = GroundProjection(g, e);
    const double ground = ge.rms_m * 100.0;
    std::printf("%-8s %13.3f %15.2f %18.2f %+14.2f %+14.2f\n", gt->cameras[c].name.c_str(), rot, trans, ground,
                100.0 * ge.scale_x, 100.0 * ge.scale_y);
    worst = std::max(worst, rot);
    sum += rot;
    ground_sum += ground;
    scale_sum += 0.5 * (ge.scale_x + ge.scale_y);
  }
  const double n = static_cast<double>(gt->cameras.size());
  std::printf("mean %.3f deg, max %.3f deg; mean ground error %.2f cm; mean ground scale %+.2f %%\n", sum / n, worst,
              ground_sum / n, 100.0 * scale_sum / n);
  return absl::OkStatus();
}

}  // namespace

void RegisterCalibCommands(CLI::App& app, CLI::App* eval) {
  auto args = std::make_shared<CalibArgs>();
  CLI::App* cmd = app.add_subcommand(
      "calib", "estimate camera rotation corrections from the data set's own driving (no ground truth)");
  cmd->add_option("dataset", args->dataset, "data set directory")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--out", args->out_dir, "output calibration directory (rig.yaml + OCamCalib files)")
      ->required();
  cmd->add_option("--json", args->json_path, "also write the result as JSON");
  AddFrontEndFlags(cmd, &args->fe);
  cmd->callback([args]() {
    if (auto st = RunCalib(*args); !st.ok()) {
      std::cerr << "lessmap calib: " << st.message() << "\n";
      throw CLI::RuntimeError(kExitFailure);
    }
  });

  auto eargs = std::make_shared<EvalCalibArgs>();
  CLI::App* ecmd = eval->add_subcommand(
      "calib", "per-camera rotation and translation error of a rig against an oracle rig (evaluation only)");
  ecmd->add_option("--est", eargs->est, "estimated calibration directory or its rig.yaml")->required();
  ecmd->add_option("--gt", eargs->gt, "ground-truth calibration directory or its rig.yaml")->required();
  ecmd->callback([eargs]() {
    if (auto st = RunEvalCalib(*eargs); !st.ok()) {
      std::cerr << "lessmap eval calib: " << st.message() << "\n";
      throw CLI::RuntimeError(kExitFailure);
    }
  });
}

}  // namespace lessmap::tools
