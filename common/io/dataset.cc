#include "common/io/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace lessmap {
namespace {

namespace fs = std::filesystem;

std::string CamDir(size_t cam) { return absl::StrCat("cam", cam); }

// Reads a CSV of numbers with a header line; each row must have `cols` fields.
absl::StatusOr<std::vector<std::vector<double>>> ReadCsv(const fs::path& path, size_t cols,
                                                         std::vector<int64_t>* stamps) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("missing ", path.string()));
  std::vector<std::vector<double>> rows;
  std::string line;
  int line_no = 0;
  int64_t last = INT64_MIN;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#' || line[0] == 't') continue;  // comment or header
    std::vector<std::string> f = absl::StrSplit(line, ',');
    if (f.size() != cols)
      return absl::InvalidArgumentError(absl::StrCat(path.string(), ":", line_no, ": expected ",
                                                     cols, " fields, got ", f.size()));
    std::vector<double> row(cols - 1);
    try {
      const int64_t t = std::stoll(f[0]);
      if (t <= last)
        return absl::InvalidArgumentError(
            absl::StrCat(path.string(), ":", line_no, ": timestamps must increase"));
      last = t;
      stamps->push_back(t);
      for (size_t i = 1; i < cols; ++i) {
        row[i - 1] = std::stod(f[i]);
        if (!std::isfinite(row[i - 1])) throw std::invalid_argument("non-finite");
      }
    } catch (const std::exception&) {
      return absl::InvalidArgumentError(
          absl::StrCat(path.string(), ":", line_no, ": not a finite number"));
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace

absl::StatusOr<DatasetWriter> DatasetWriter::Create(const std::string& dir, const Rig& rig) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    return absl::PermissionDeniedError(absl::StrCat("cannot create output directory ", dir,
                                                    ec ? ": " + ec.message() : ""));
  fs::remove(fs::path(dir) / "meta.yaml", ec);
  // Probe writability before doing any work.
  {
    std::ofstream probe(fs::path(dir) / ".write_probe");
    if (!probe) return absl::PermissionDeniedError(absl::StrCat("output directory not writable: ", dir));
  }
  fs::remove(fs::path(dir) / ".write_probe", ec);
  absl::Status st = WriteRig(rig, (fs::path(dir) / "calib").string());
  if (!st.ok()) return st;
  DatasetWriter w;
  w.dir_ = dir;
  w.num_cameras_ = rig.cameras.size();
  for (size_t c = 0; c < w.num_cameras_; ++c) {
    fs::create_directories(fs::path(dir) / CamDir(c), ec);
    if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", CamDir(c)));
  }
  return w;
}

absl::Status DatasetWriter::WriteFrame(int64_t t, const std::vector<cv::Mat>& images,
                                       const std::vector<cv::Mat>& labels) {
  if (images.size() != num_cameras_)
    return absl::InvalidArgumentError(absl::StrCat("WriteFrame: ", images.size(),
                                                   " images for ", num_cameras_, " cameras"));
  if (!labels.empty() && labels.size() != num_cameras_)
    return absl::InvalidArgumentError("WriteFrame: label count differs from camera count");
  const std::vector<int> png = {cv::IMWRITE_PNG_COMPRESSION, 1};
  for (size_t c = 0; c < num_cameras_; ++c) {
    const fs::path base = fs::path(dir_) / CamDir(c);
    if (!cv::imwrite((base / absl::StrCat(t, ".png")).string(), images[c], png))
      return absl::DataLossError(absl::StrCat("failed writing image in ", base.string()));
    if (!labels.empty() &&
        !cv::imwrite((base / absl::StrCat(t, "_label.png")).string(), labels[c], png))
      return absl::DataLossError(absl::StrCat("failed writing label in ", base.string()));
  }
  ++*frames_;
  return absl::OkStatus();
}

absl::Status DatasetWriter::WriteWorldGeoJson(const std::string& text) {
  std::ofstream out(fs::path(dir_) / "world.geojson");
  out << text;
  out.close();
  if (!out) return absl::DataLossError("failed writing world.geojson");
  return absl::OkStatus();
}

absl::Status DatasetWriter::Finish(DatasetMeta meta) {
  {
    std::ofstream out(fs::path(dir_) / "imu.csv");
    out << "t_ns,gx_radps,gy_radps,gz_radps,ax_mps2,ay_mps2,az_mps2\n";
    char buf[256];
    for (const auto& s : imu_) {
      std::snprintf(buf, sizeof(buf), "%lld,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n",
                    static_cast<long long>(s.timestamp_ns), s.gyro_radps.x(), s.gyro_radps.y(),
                    s.gyro_radps.z(), s.accel_mps2.x(), s.accel_mps2.y(), s.accel_mps2.z());
      out << buf;
    }
    if (!out) return absl::DataLossError("failed writing imu.csv");
  }
  {
    std::ofstream out(fs::path(dir_) / "wheel.csv");
    out << "t_ns,fl_mps,fr_mps,rl_mps,rr_mps\n";
    char buf[256];
    for (const auto& s : wheel_) {
      std::snprintf(buf, sizeof(buf), "%lld,%.9g,%.9g,%.9g,%.9g\n",
                    static_cast<long long>(s.timestamp_ns), s.speed_mps[0], s.speed_mps[1],
                    s.speed_mps[2], s.speed_mps[3]);
      out << buf;
    }
    if (!out) return absl::DataLossError("failed writing wheel.csv");
  }
  absl::Status st = WriteTum(gt_, (fs::path(dir_) / "groundtruth.tum").string());
  if (!st.ok()) return st;

  meta.num_frames = frames_->load();
  YAML::Node n;
  n["format"] = "lessmap-dataset-1";
  n["seed"] = meta.seed;
  n["preset"] = meta.preset;
  n["world"] = meta.world;
  n["variant"] = meta.variant;
  n["vehicle_id"] = meta.vehicle_id;
  n["route_length_m"] = meta.route_length_m;
  n["num_frames"] = meta.num_frames;
  for (const auto& [k, v] : meta.extra) n["extra"][k] = v;
  // Written to a temporary name and renamed: meta.yaml appears complete or not at all.
  const fs::path tmp = fs::path(dir_) / "meta.yaml.tmp";
  {
    std::ofstream out(tmp);
    out << n << "\n";
    out.close();
    if (!out) return absl::DataLossError("failed writing meta.yaml");
  }
  std::error_code ec;
  fs::rename(tmp, fs::path(dir_) / "meta.yaml", ec);
  if (ec) return absl::DataLossError(absl::StrCat("failed finishing meta.yaml: ", ec.message()));
  return absl::OkStatus();
}

absl::StatusOr<Dataset> Dataset::Open(const std::string& dir) {
  if (!fs::is_directory(dir)) return absl::NotFoundError(absl::StrCat("no data set directory ", dir));
  const fs::path meta_path = fs::path(dir) / "meta.yaml";
  if (!fs::exists(meta_path))
    return absl::FailedPreconditionError(
        absl::StrCat(dir, ": incomplete data set (no meta.yaml; was the writer interrupted?)"));
  Dataset ds;
  ds.dir_ = dir;
  try {
    const YAML::Node n = YAML::LoadFile(meta_path.string());
    ds.meta_.seed = n["seed"].as<uint64_t>(0);
    ds.meta_.preset = n["preset"].as<std::string>("");
    ds.meta_.world = n["world"].as<std::string>("");
    ds.meta_.variant = n["variant"].as<std::string>("");
    ds.meta_.vehicle_id = n["vehicle_id"].as<std::string>("vehicle-0");
    ds.meta_.route_length_m = n["route_length_m"].as<double>(0.0);
    ds.meta_.num_frames = n["num_frames"].as<int64_t>(0);
    if (n["extra"])
      for (const auto& kv : n["extra"])
        ds.meta_.extra[kv.first.as<std::string>()] = kv.second.as<std::string>();
  } catch (const YAML::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(meta_path.string(), ": ", e.what()));
  }
  auto rig = ReadRig((fs::path(dir) / "calib").string());
  if (!rig.ok()) return rig.status();
  ds.rig_ = *rig;

  // Frames: the timestamps of cam0, which every other camera must also have.
  const fs::path cam0 = fs::path(dir) / CamDir(0);
  if (!fs::is_directory(cam0)) return absl::NotFoundError(absl::StrCat(dir, ": missing cam0/"));
  bool any_label = false;
  for (const auto& entry : fs::directory_iterator(cam0)) {
    const std::string name = entry.path().filename().string();
    if (name.size() < 5 || name.substr(name.size() - 4) != ".png") continue;
    if (name.find("_label") != std::string::npos) {
      any_label = true;
      continue;
    }
    try {
      size_t pos = 0;
      const int64_t t = std::stoll(name, &pos);
      if (pos != name.size() - 4) continue;
      ds.frames_.push_back(t);
    } catch (...) {
      continue;
    }
  }
  std::sort(ds.frames_.begin(), ds.frames_.end());
  if (ds.frames_.empty()) return absl::FailedPreconditionError(absl::StrCat(dir, ": no frames in cam0/"));
  if (ds.meta_.num_frames != 0 && ds.meta_.num_frames != static_cast<int64_t>(ds.frames_.size()))
    return absl::DataLossError(absl::StrCat(dir, ": meta.yaml lists ", ds.meta_.num_frames,
                                            " frames but cam0/ holds ", ds.frames_.size()));
  for (size_t c = 1; c < ds.rig_.cameras.size(); ++c) {
    for (int64_t t : {ds.frames_.front(), ds.frames_.back()})
      if (!fs::exists(fs::path(dir) / CamDir(c) / absl::StrCat(t, ".png")))
        return absl::DataLossError(absl::StrCat(dir, ": ", CamDir(c), " lacks frame ", t));
  }
  ds.has_labels_ = any_label;

  std::vector<int64_t> stamps;
  auto imu = ReadCsv(fs::path(dir) / "imu.csv", 7, &stamps);
  if (!imu.ok()) return imu.status();
  if (imu->empty()) return absl::DataLossError(absl::StrCat(dir, ": imu.csv holds no samples (truncated?)"));
  for (size_t i = 0; i < imu->size(); ++i) {
    const auto& r = (*imu)[i];
    ds.imu_.push_back({stamps[i], {r[0], r[1], r[2]}, {r[3], r[4], r[5]}});
  }
  stamps.clear();
  auto wheel = ReadCsv(fs::path(dir) / "wheel.csv", 5, &stamps);
  if (!wheel.ok()) return wheel.status();
  if (wheel->empty()) return absl::DataLossError(absl::StrCat(dir, ": wheel.csv holds no samples (truncated?)"));
  for (size_t i = 0; i < wheel->size(); ++i) {
    const auto& r = (*wheel)[i];
    ds.wheel_.push_back({stamps[i], {r[0], r[1], r[2], r[3]}});
  }
  const fs::path gt = fs::path(dir) / "groundtruth.tum";
  if (fs::exists(gt)) {
    auto poses = ReadTum(gt.string());
    if (!poses.ok()) return poses.status();
    ds.gt_ = std::move(*poses);
  }
  return ds;
}

std::string Dataset::world_geojson_path() const { return (fs::path(dir_) / "world.geojson").string(); }

std::string Dataset::FramePath(size_t frame, size_t cam, bool label) const {
  return (fs::path(dir_) / CamDir(cam) /
          absl::StrCat(frames_[frame], label ? "_label.png" : ".png"))
      .string();
}

absl::StatusOr<cv::Mat> Dataset::LoadImage(size_t frame, size_t cam) const {
  if (frame >= frames_.size() || cam >= rig_.cameras.size())
    return absl::OutOfRangeError(absl::StrCat("no frame ", frame, " of camera ", cam));
  cv::Mat img = cv::imread(FramePath(frame, cam, false), cv::IMREAD_COLOR);
  if (img.empty()) return absl::DataLossError(absl::StrCat("unreadable image ", FramePath(frame, cam, false)));
  const auto& m = rig_.cameras[cam].model;
  if (img.cols != m.width() || img.rows != m.height())
    return absl::DataLossError(absl::StrCat(FramePath(frame, cam, false), " is ", img.cols, "x",
                                            img.rows, " but the calibration says ", m.width(), "x",
                                            m.height()));
  return img;
}

absl::StatusOr<std::vector<cv::Mat>> Dataset::LoadImages(size_t frame) const {
  std::vector<cv::Mat> images;
  for (size_t c = 0; c < rig_.cameras.size(); ++c) {
    auto img = LoadImage(frame, c);
    if (!img.ok()) return img.status();
    images.push_back(std::move(*img));
  }
  return images;
}

absl::StatusOr<cv::Mat> Dataset::LoadLabel(size_t frame, size_t cam) const {
  if (frame >= frames_.size() || cam >= rig_.cameras.size())
    return absl::OutOfRangeError(absl::StrCat("no frame ", frame, " of camera ", cam));
  cv::Mat img = cv::imread(FramePath(frame, cam, true), cv::IMREAD_GRAYSCALE);
  if (img.empty()) return absl::NotFoundError(absl::StrCat("no label mask ", FramePath(frame, cam, true)));
  return img;
}

}  // namespace lessmap
