#include "common/camera/rig.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <yaml-cpp/yaml.h>

#include "absl/strings/str_cat.h"

namespace lessmap {
namespace {

namespace fs = std::filesystem;

YAML::Node PoseToYaml(const Eigen::Isometry3d& pose) {
  const Eigen::Quaterniond q(pose.linear());
  YAML::Node n;
  n["translation_m"] = std::vector<double>{pose.translation().x(), pose.translation().y(),
                                           pose.translation().z()};
  n["rotation_xyzw"] = std::vector<double>{q.x(), q.y(), q.z(), q.w()};
  n["translation_m"].SetStyle(YAML::EmitterStyle::Flow);
  n["rotation_xyzw"].SetStyle(YAML::EmitterStyle::Flow);
  return n;
}

absl::StatusOr<Eigen::Isometry3d> PoseFromYaml(const YAML::Node& n, const std::string& what) {
  if (!n || !n["translation_m"] || !n["rotation_xyzw"])
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": needs translation_m [x, y, z] and rotation_xyzw [x, y, z, w]"));
  const auto t = n["translation_m"].as<std::vector<double>>();
  const auto q = n["rotation_xyzw"].as<std::vector<double>>();
  if (t.size() != 3 || q.size() != 4)
    return absl::InvalidArgumentError(absl::StrCat(what, ": translation needs 3 and rotation 4 values"));
  for (double v : t)
    if (!std::isfinite(v)) return absl::InvalidArgumentError(absl::StrCat(what, ": non-finite"));
  Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
  if (!(std::abs(quat.norm() - 1.0) < 1e-3))
    return absl::InvalidArgumentError(absl::StrCat(what, ": rotation quaternion is not unit"));
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = quat.normalized().toRotationMatrix();
  pose.translation() << t[0], t[1], t[2];
  return pose;
}

absl::StatusOr<double> PositiveRate(const YAML::Node& n, const char* key, double def) {
  if (!n[key]) return def;
  const double v = n[key].as<double>();
  if (!(v > 0.0) || !std::isfinite(v))
    return absl::InvalidArgumentError(absl::StrCat("rig.yaml: ", key, " must be positive"));
  return v;
}

}  // namespace

absl::StatusOr<Rig> ReadRig(const std::string& calib_dir) {
  const fs::path yaml_path = fs::path(calib_dir) / "rig.yaml";
  if (!fs::exists(yaml_path))
    return absl::NotFoundError(absl::StrCat("missing rig calibration ", yaml_path.string()));
  try {
    const YAML::Node root = YAML::LoadFile(yaml_path.string());
    Rig rig;
    auto rate = [&](const char* key, double def, double* out) -> absl::Status {
      auto r = PositiveRate(root, key, def);
      if (!r.ok()) return r.status();
      *out = *r;
      return absl::OkStatus();
    };
    for (auto [key, out] : {std::pair<const char*, double*>{"camera_rate_hz", &rig.camera_rate_hz},
                            {"imu_rate_hz", &rig.imu_rate_hz},
                            {"wheel_rate_hz", &rig.wheel_rate_hz},
                            {"wheelbase_m", &rig.wheelbase_m},
                            {"track_m", &rig.track_m}}) {
      absl::Status st = rate(key, *out, out);
      if (!st.ok()) return st;
    }
    if (root["body_from_imu"]) {
      auto p = PoseFromYaml(root["body_from_imu"], "rig.yaml body_from_imu");
      if (!p.ok()) return p.status();
      rig.body_from_imu = *p;
    }
    const YAML::Node cams = root["cameras"];
    if (!cams || !cams.IsSequence() || cams.size() == 0)
      return absl::InvalidArgumentError("rig.yaml: 'cameras' must be a non-empty list");
    for (const auto& c : cams) {
      CameraInfo info;
      if (!c["name"] || !c["calib"])
        return absl::InvalidArgumentError("rig.yaml: each camera needs 'name' and 'calib'");
      info.name = c["name"].as<std::string>();
      info.calib_file = c["calib"].as<std::string>();
      auto pose = PoseFromYaml(c["body_from_camera"],
                               absl::StrCat("rig.yaml camera ", info.name, " body_from_camera"));
      if (!pose.ok()) return pose.status();
      info.body_from_camera = *pose;
      auto model = ReadOCamCalib((fs::path(calib_dir) / info.calib_file).string());
      if (!model.ok()) return model.status();
      info.model = *model;
      rig.cameras.push_back(std::move(info));
    }
    return rig;
  } catch (const YAML::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(yaml_path.string(), ": ", e.what()));
  }
}

absl::Status WriteRig(const Rig& rig, const std::string& calib_dir) {
  std::error_code ec;
  fs::create_directories(calib_dir, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", calib_dir, ": ", ec.message()));
  YAML::Node root;
  root["camera_rate_hz"] = rig.camera_rate_hz;
  root["imu_rate_hz"] = rig.imu_rate_hz;
  root["wheel_rate_hz"] = rig.wheel_rate_hz;
  root["wheelbase_m"] = rig.wheelbase_m;
  root["track_m"] = rig.track_m;
  root["body_from_imu"] = PoseToYaml(rig.body_from_imu);
  for (const auto& cam : rig.cameras) {
    const std::string file = cam.calib_file.empty() ? cam.name + "_calib_results.txt" : cam.calib_file;
    absl::Status st = WriteOCamCalib(cam.model, (fs::path(calib_dir) / file).string());
    if (!st.ok()) return st;
    YAML::Node c;
    c["name"] = cam.name;
    c["calib"] = file;
    c["body_from_camera"] = PoseToYaml(cam.body_from_camera);
    root["cameras"].push_back(c);
  }
  std::ofstream out(fs::path(calib_dir) / "rig.yaml");
  YAML::Emitter em;
  em.SetDoublePrecision(17);
  em << root;
  out << "# LESS-Map rig: body frame x forward, y left, z up; camera frame x right, y down, z forward\n"
      << em.c_str() << "\n";
  out.close();
  if (!out) return absl::DataLossError(absl::StrCat("failed writing rig.yaml in ", calib_dir));
  return absl::OkStatus();
}

}  // namespace lessmap
