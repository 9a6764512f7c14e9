// Map-size bench (DESIGN.md sections 10 and 17): our served tile bytes per km of route
// against an AVP-SLAM-style semantic point map built from the same frames at the same poses:
// every frame's contour points moved into W, voxel (grid) downsampled with their class, stored
// compactly (int16 or float32 x/y + uint8 class, sorted) and zstd-compressed, so the baseline
// gets the same general-purpose compression our tiles get.
//
//   build/bin/map_size_bench --dataset DIR [--map MAPDIR] [--voxel-m 0.05] [--segmenter S]
//
// Poses: MAPDIR/trajectory.tum (the `lessmap map` output, our SLAM trajectory) when --map is
// given, and ours is then MAPDIR/map.lmap as served; otherwise the data set's ground truth
// (oracle poses, as `lessmap gtmap`) and ours is built here with the known-pose mapper.
// Route length: from the same poses.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

#include <CLI/CLI.hpp>
#include <zstd.h>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "client_sdk/mapping/global_map.h"
#include "common/frontend/front_end.h"
#include "common/io/dataset.h"
#include "common/io/sensor_cursor.h"
#include "common/io/tum.h"
#include "common/map/map_file.h"
#include "common/map/tile_codec.h"
#include "tests/bench/grid_map_localizer.h"

namespace lessmap::bench {
namespace {

// The pose nearest in time to `t` (within 60 ms: trajectories are written per frame).
absl::StatusOr<SE2> PoseAt(const std::vector<StampedPose>& poses, int64_t t) {
  const StampedPose* best = NearestPose(poses, t, 60'000'000);
  if (!best)
    return absl::NotFoundError(absl::StrCat("no pose within 60 ms of frame ", t));
  return best->Planar();
}

std::string Zstd(const std::string& raw) {
  std::string out(ZSTD_compressBound(raw.size()), '\0');
  const size_t n = ZSTD_compress(out.data(), out.size(), raw.data(), raw.size(), 19);
  out.resize(ZSTD_isError(n) ? 0 : n);
  return out;
}

template <class T>
void Put(std::string* s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s->append(b, sizeof(T));
}

// The class of a contour point: its line's label, else any line of its contour.
Label PointLabel(const FrameFeatures& f, const ContourPoint& p,
                 const std::unordered_map<int32_t, Label>& contour_label) {
  if (p.line_id >= 0 && p.line_id < static_cast<int32_t>(f.lines.size())) return f.lines[p.line_id].label;
  auto it = contour_label.find(p.contour_id);
  return it != contour_label.end() ? it->second : Label::kWhitePaint;
}

int Main(int argc, char** argv) {
  std::string dataset_dir, map_dir, segmenter = "classical";
  double voxel_m = 0.05;
  int frame_step = 1;
  CLI::App app{"map_size_bench: our tile bytes per km vs a voxel-downsampled semantic point map"};
  app.add_option("--dataset", dataset_dir, "data set the maps are built from")->required()->check(CLI::ExistingDirectory);
  app.add_option("--map", map_dir, "a `lessmap map` output directory (map.lmap + trajectory.tum)")
      ->check(CLI::ExistingDirectory);
  app.add_option("--voxel-m", voxel_m, "voxel (grid) size of the point map")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--segmenter", segmenter, "front end segmenter")
      ->check(CLI::IsMember({"classical", "labels"}))->capture_default_str();
  app.add_option("--frame-step", frame_step, "use every N-th frame")->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);
  auto fail = [](const absl::Status& st) {
    std::fprintf(stderr, "map_size_bench: %s\n", std::string(st.message()).c_str());
    return 1;
  };

  auto ds = Dataset::Open(dataset_dir);
  if (!ds.ok()) return fail(ds.status());
  std::vector<StampedPose> poses = ds->ground_truth();
  std::string pose_source = "ground truth (oracle poses)";
  absl::StatusOr<MapFile> served = absl::NotFoundError("");
  if (!map_dir.empty()) {
    auto traj = ReadTum(map_dir + "/trajectory.tum");
    if (!traj.ok()) return fail(traj.status());
    poses = std::move(*traj);
    pose_source = map_dir + "/trajectory.tum (SLAM)";
    served = ReadMapFile(map_dir + "/map.lmap");
    if (!served.ok()) return fail(served.status());
  }
  if (poses.empty()) return fail(absl::FailedPreconditionError("no poses (no groundtruth.tum and no --map)"));

  SegmenterOptions so;
  so.name = segmenter;
  so.dataset_dir = ds->dir();
  auto seg = CreateSegmenter(so);
  if (!seg.ok()) return fail(seg.status());
  auto fe = FrontEnd::Create(ds->rig(), FrontEndOptions{}, std::move(*seg));
  if (!fe.ok()) return fail(fe.status());

  KnownPoseMapper ours_mapper;
  ProbabilityGridMap grid;
  // Voxel map: cell -> class votes (white, yellow); the stored class is the majority.
  struct Votes {
    uint32_t white = 0, yellow = 0;
  };
  std::unordered_map<int64_t, Votes> voxels;
  auto key = [](int64_t ix, int64_t iy) { return (ix << 32) ^ static_cast<uint32_t>(iy); };
  double route_m = 0.0;
  SE2 last_pose;
  bool have_last = false;
  size_t frames = 0, raw_points = 0;
  SensorCursor sensors(*ds);
  for (size_t i = 0; i < ds->num_frames(); i += frame_step) {
    const int64_t t = ds->frame_timestamps()[i];
    auto pose = PoseAt(poses, t);
    if (!pose.ok()) return fail(pose.status());
    std::vector<cv::Mat> images;
    for (size_t c = 0; c < ds->rig().cameras.size(); ++c) {
      auto img = ds->LoadImage(i, c);
      if (!img.ok()) return fail(img.status());
      images.push_back(std::move(*img));
    }
    // The front end's body attitude from the IMU and wheels up to the frame.
    sensors.FeedUntil(t, *fe);
    auto f = fe->Process(images, t);
    if (!f.ok()) return fail(f.status());
    if (map_dir.empty()) ours_mapper.AddFrame(*f, *pose);
    grid.AddFrame(*f, *pose);
    std::unordered_map<int32_t, Label> contour_label;
    for (const LineFeature& l : f->lines) contour_label.emplace(l.contour_id, l.label);
    for (const ContourPoint& p : f->points) {
      const Eigen::Vector2d w = *pose * p.position;
      Votes& v = voxels[key(static_cast<int64_t>(std::floor(w.x() / voxel_m)),
                            static_cast<int64_t>(std::floor(w.y() / voxel_m)))];
      (PointLabel(*f, p, contour_label) == Label::kYellowPaint ? v.yellow : v.white)++;
    }
    raw_points += f->points.size();
    if (have_last) route_m += (last_pose.inverse() * *pose).translation().norm();
    last_pose = *pose;
    have_last = true;
    ++frames;
    if (frames % 25 == 0) std::fprintf(stderr, "\rframes %zu/%zu", i + 1, ds->num_frames());
  }
  std::fprintf(stderr, "\n");
  if (route_m <= 0.0) return fail(absl::FailedPreconditionError("the route has zero length"));
  const double km = route_m / 1000.0;

  // Ours: served tile bytes.
  size_t ours_bytes = 0, ours_lines = 0;
  if (served.ok()) {
    for (const Tile& tile : served->tiles) {
      ours_bytes += EncodeTile(tile).size();
      ours_lines += tile.lines.size();
    }
  } else {
    const std::vector<MapLine> lines = ours_mapper.Finish();
    ours_lines = lines.size();
    MapFileFromLines(lines, "bench", 0, kDefaultTileSizeM, 1, &ours_bytes);
  }

  // Baseline encodings: voxels sorted (row-major), int16 cell indices or float32 centres,
  // one class byte each; then zstd level 19.
  std::vector<std::pair<int64_t, uint8_t>> cells;
  cells.reserve(voxels.size());
  int64_t min_ix = INT64_MAX, min_iy = INT64_MAX;
  for (const auto& [k, v] : voxels) {
    const int64_t ix = k >> 32;
    const int64_t iy = static_cast<int32_t>(static_cast<uint32_t>(k & 0xffffffff));
    min_ix = std::min(min_ix, ix);
    min_iy = std::min(min_iy, iy);
    cells.push_back({k, static_cast<uint8_t>(v.yellow > v.white ? Label::kYellowPaint : Label::kWhitePaint)});
  }
  std::sort(cells.begin(), cells.end());
  std::string raw_i16, raw_f32;
  for (const auto& [k, label] : cells) {
    const int64_t ix = k >> 32;
    const int64_t iy = static_cast<int32_t>(static_cast<uint32_t>(k & 0xffffffff));
    Put<int16_t>(&raw_i16, static_cast<int16_t>(ix - min_ix));
    Put<int16_t>(&raw_i16, static_cast<int16_t>(iy - min_iy));
    Put<uint8_t>(&raw_i16, label);
    Put<float>(&raw_f32, static_cast<float>((ix + 0.5) * voxel_m));
    Put<float>(&raw_f32, static_cast<float>((iy + 0.5) * voxel_m));
    Put<uint8_t>(&raw_f32, label);
  }
  const size_t z_i16 = Zstd(raw_i16).size(), z_f32 = Zstd(raw_f32).size();
  grid.Finish();

  std::printf("data set %s (preset %s), %zu frames, route %.1f m; poses: %s\n", dataset_dir.c_str(),
              ds->meta().preset.c_str(), frames, route_m, pose_source.c_str());
  std::printf("ours: %zu lines, %s\n", ours_lines,
              served.ok() ? ("served tiles of " + map_dir + "/map.lmap").c_str()
                          : "known-pose mapper, tiled with MapFileFromLines");
  std::printf("point map: %zu contour points -> %zu voxels of %.0f cm with class\n\n", raw_points,
              cells.size(), 100.0 * voxel_m);
  std::printf("| %-46s | %12s | %10s | %8s |\n", "map", "bytes", "KB/km", "x ours");
  std::printf("|%s|\n", std::string(87, '-').c_str());
  auto row = [&](const std::string& name, size_t bytes) {
    std::printf("| %-46s | %12zu | %10.1f | %8.1f |\n", name.c_str(), bytes, bytes / 1024.0 / km,
                static_cast<double>(bytes) / std::max<size_t>(1, ours_bytes));
  };
  row("ours: vector line tiles (served bytes)", ours_bytes);
  row("voxel point map int16 x/y + u8 class, zstd", z_i16);
  row("voxel point map float32 x/y + u8 class, zstd", z_f32);
  row("voxel point map int16 x/y + u8 class, raw", raw_i16.size());
  row(absl::StrCat("probability grid ", 100 * grid.options().cell_m, " cm, 1 B/cell, dense"), grid.dense_bytes());
  return 0;
}

}  // namespace
}  // namespace lessmap::bench

int main(int argc, char** argv) { return lessmap::bench::Main(argc, argv); }
