#include "tests/sim/scenario.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/io/geojson.h"
#include "common/util/status_macros.h"
#include "tests/sim/camera_rig.h"
#include "tests/sim/lighting.h"
#include "tests/sim/motion_sensors.h"
#include "tests/sim/world_gen.h"
#include "tests/sim/variants.h"
#include "tests/sim/floor_world.h"
#include "tests/sim/world_geojson.h"

namespace lessmap::sim {
namespace {

namespace fs = std::filesystem;

absl::Status Invalid(const std::string& what) { return absl::InvalidArgumentError(what); }

bool Finite(double v) { return std::isfinite(v); }

}  // namespace

absl::Status CheckOutputDirectory(const std::string& dir) {
  if (dir.empty()) return Invalid("output directory is empty");
  std::error_code ec;
  fs::path p = fs::absolute(dir, ec);
  if (ec) return Invalid(absl::StrCat("bad output directory ", dir));
  if (fs::exists(p, ec)) {
    if (!fs::is_directory(p, ec))
      return absl::FailedPreconditionError(absl::StrCat("output path exists and is not a directory: ", dir));
    if (::access(p.c_str(), W_OK | X_OK) != 0)
      return absl::PermissionDeniedError(absl::StrCat("output directory not writable: ", dir));
    return absl::OkStatus();
  }
  // Walk up to the nearest existing ancestor: it must be a writable directory.
  for (fs::path a = p.parent_path(); !a.empty(); a = a.parent_path()) {
    if (fs::exists(a, ec)) {
      if (!fs::is_directory(a, ec))
        return absl::FailedPreconditionError(
            absl::StrCat("cannot create output directory ", dir, ": ", a.string(), " is not a directory"));
      if (::access(a.c_str(), W_OK | X_OK) != 0)
        return absl::PermissionDeniedError(
            absl::StrCat("cannot create output directory ", dir, ": ", a.string(), " is not writable"));
      return absl::OkStatus();
    }
    if (a == a.parent_path()) break;
  }
  return absl::PermissionDeniedError(absl::StrCat("cannot create output directory ", dir));
}

absl::Status ValidateScenario(const ScenarioOptions& o) {
  RETURN_IF_ERROR(ParsePreset(o.preset).status());
  RETURN_IF_ERROR(ParseVariant(o.variant).status());
  if (!(o.variant_fraction > 0.0 && o.variant_fraction <= 1.0))
    return Invalid(absl::StrCat("variant fraction must be in (0, 1], got ", o.variant_fraction));
  if (!o.floor_png.empty()) {
    std::ifstream f(o.floor_png, std::ios::binary);
    if (!f) return absl::NotFoundError(absl::StrCat("cannot read floor image ", o.floor_png));
    if (!(o.floor_mpp > 0.0) || !Finite(o.floor_mpp))
      return Invalid(absl::StrCat("floor image needs a positive metres-per-pixel (--mpp), got ",
                                  o.floor_mpp));
  } else if (o.floor_mpp != 0.0) {
    return Invalid("metres per pixel (--mpp) given without a floor image (--floor)");
  }
  if (!o.waypoints_csv.empty()) {
    auto wp = ReadWaypointsCsv(o.waypoints_csv);
    if (!wp.ok()) return wp.status();
    if (wp->size() < 2)
      return Invalid(absl::StrCat(o.waypoints_csv, ": a route needs at least two waypoints"));
  }
  if (!(o.route_length_m > 0.0) || !(o.route_length_m <= 100000.0))
    return Invalid(absl::StrCat("route length must be in (0, 100000] m, got ", o.route_length_m));
  if (!(o.car_density >= 0.0 && o.car_density <= 1.0))
    return Invalid(absl::StrCat("parked-car density must be in [0, 1], got ", o.car_density));
  if (o.width < 32 || o.height < 32 || o.width > 8192 || o.height > 8192)
    return Invalid(absl::StrCat("image size must be 32..8192 px per side, got ", o.width, "x", o.height));
  if (!(o.calib_rotation_error_deg >= 0.0 && o.calib_rotation_error_deg <= 20.0))
    return Invalid(absl::StrCat("calibration rotation error must be in [0, 20] deg, got ",
                                o.calib_rotation_error_deg));
  if (!(o.calib_translation_error_m >= 0.0 && o.calib_translation_error_m <= 1.0))
    return Invalid(absl::StrCat("calibration translation error must be in [0, 1] m, got ",
                                o.calib_translation_error_m));
  if (!(o.wobble_scale >= 0.0 && o.wobble_scale <= 20.0))
    return Invalid(absl::StrCat("wobble scale must be in [0, 20], got ", o.wobble_scale));
  if (!(o.max_range_m > 0.0 && o.max_range_m <= 1000.0))
    return Invalid(absl::StrCat("max range must be in (0, 1000] m, got ", o.max_range_m));
  if (o.render_threads < 1 || o.render_threads > 64)
    return Invalid(absl::StrCat("render threads must be 1..64, got ", o.render_threads));
  if (o.vehicle_id.empty() || o.vehicle_id.size() > 64 ||
      !std::all_of(o.vehicle_id.begin(), o.vehicle_id.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.';
      }))
    return Invalid(absl::StrCat("vehicle id must be 1-64 characters of [A-Za-z0-9._-], got '",
                                o.vehicle_id, "'"));
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<SimVehicle>> SimVehicle::Create(const ScenarioOptions& o) {
  RETURN_IF_ERROR(ValidateScenario(o));
  std::unique_ptr<SimVehicle> v(new SimVehicle());
  v->options_ = o;
  // Each part gets its own stream derived from the one seed.
  const uint64_t seed = o.seed;
  World world;
  if (!o.floor_png.empty()) {
    ASSIGN_OR_RETURN(world, WorldFromFloorImage(o.floor_png, o.floor_mpp, seed));
    v->world_kind_ = absl::StrCat("floor:", fs::path(o.floor_png).filename().string());
  } else {
    WorldOptions wo;
    wo.seed = seed;
    wo.indoor = o.indoor;
    wo.car_density = o.car_density;
    ASSIGN_OR_RETURN(world, GenerateWorld(wo));
    v->world_kind_ = o.indoor ? "procedural-indoor" : "procedural-outdoor";
  }
  {
    ASSIGN_OR_RETURN(const Variant variant, ParseVariant(o.variant));
    if (variant != Variant::kNone) {
      ASSIGN_OR_RETURN(world, ApplyVariant(world, variant, seed + 101, o.variant_fraction));
    }
  }
  v->world_ = std::make_unique<World>(std::move(world));

  const uint64_t rig_seed = o.rig_seed ? o.rig_seed : seed;
  const uint64_t drive_seed = o.drive_seed ? o.drive_seed : seed;
  RouteOptions ro;
  ro.seed = drive_seed + 7;
  ro.length_m = o.route_length_m;
  ro.wobble_pitch_deg *= o.wobble_scale;
  ro.wobble_roll_deg *= o.wobble_scale;
  ro.start_ns += o.start_offset_ns;
  if (!o.waypoints_csv.empty()) {
    ASSIGN_OR_RETURN(ro.waypoints, ReadWaypointsCsv(o.waypoints_csv));
  }
  ASSIGN_OR_RETURN(v->trajectory_, PlanRoute(*v->world_, ro));

  ASSIGN_OR_RETURN(v->true_rig_, MakeSurroundRig(o.width, o.height));
  v->calibration_ = PerturbRig(v->true_rig_, o.calib_rotation_error_deg,
                               o.calib_translation_error_m, rig_seed + 13);
  RenderOptions rop;
  rop.preset = o.preset;
  rop.seed = drive_seed + 17;
  rop.max_range_m = o.max_range_m;
  rop.num_threads = o.render_threads;
  ASSIGN_OR_RETURN(Renderer renderer, Renderer::Create(v->true_rig_, v->world_.get(), rop));
  v->renderer_ = std::make_unique<Renderer>(std::move(renderer));

  const int64_t period = static_cast<int64_t>(std::llround(1e9 / v->true_rig_.camera_rate_hz));
  for (int64_t t = v->trajectory_.start_ns(); t <= v->trajectory_.end_ns(); t += period)
    v->frame_times_.push_back(t);
  ImuConfig imu;
  imu.rate_hz = v->true_rig_.imu_rate_hz;
  v->imu_ = SimulateImu(v->trajectory_, imu, drive_seed + 23);
  WheelConfig wheel;
  wheel.rate_hz = v->true_rig_.wheel_rate_hz;
  wheel.track_m = v->true_rig_.track_m;
  wheel.wheelbase_m = v->true_rig_.wheelbase_m;
  v->wheels_ = SimulateWheels(v->trajectory_, wheel, drive_seed + 29);
  return v;
}

DatasetMeta SimVehicle::Meta() const {
  DatasetMeta m;
  m.seed = options_.seed;
  m.preset = options_.preset;
  m.world = world_kind_;
  m.variant = options_.variant;
  m.vehicle_id = options_.vehicle_id;
  m.route_length_m = trajectory_.length_m();
  m.num_frames = num_frames();
  m.extra["image_size"] = absl::StrCat(options_.width, "x", options_.height);
  m.extra["calib_rotation_error_deg"] = absl::StrCat(options_.calib_rotation_error_deg);
  m.extra["calib_translation_error_m"] = absl::StrCat(options_.calib_translation_error_m);
  m.extra["wobble_scale"] = absl::StrCat(options_.wobble_scale);
  m.extra["car_density"] = absl::StrCat(options_.car_density);
  m.extra["world_name"] = world_->name;
  m.extra["route"] = options_.waypoints_csv.empty() ? "aisles" : options_.waypoints_csv;
  m.extra["labels"] = options_.write_labels ? "true" : "false";
  m.extra["generator"] = "lessmap-sim";
  return m;
}

SimFrame SimVehicle::RenderFrame(int64_t i) const {
  SimFrame f;
  f.index = i;
  f.timestamp_ns = frame_times_[i];
  f.world_from_body = trajectory_.StateAt(f.timestamp_ns).world_from_body;
  renderer_->Render(f.world_from_body, i, &f.images, options_.write_labels ? &f.labels : nullptr);
  return f;
}

bool SimVehicle::NextFrame(SimFrame* frame) {
  if (next_frame_ >= num_frames()) return false;
  *frame = RenderFrame(next_frame_++);
  return true;
}

std::vector<ImuSample> SimVehicle::ImuUntil(int64_t t_ns) {
  std::vector<ImuSample> out;
  while (next_imu_ < imu_.size() && imu_[next_imu_].timestamp_ns <= t_ns) out.push_back(imu_[next_imu_++]);
  return out;
}

std::vector<WheelSample> SimVehicle::WheelsUntil(int64_t t_ns) {
  std::vector<WheelSample> out;
  while (next_wheel_ < wheels_.size() && wheels_[next_wheel_].timestamp_ns <= t_ns)
    out.push_back(wheels_[next_wheel_++]);
  return out;
}

absl::Status WriteDataset(const ScenarioOptions& options, const std::string& out_dir,
                          const std::function<void(double)>& progress) {
  RETURN_IF_ERROR(ValidateScenario(options));
  RETURN_IF_ERROR(CheckOutputDirectory(out_dir));
  // One core renders, the other encodes PNGs: the renderer gets a single thread here.
  ScenarioOptions o = options;
  o.render_threads = 1;
  ASSIGN_OR_RETURN(std::unique_ptr<SimVehicle> vehicle, SimVehicle::Create(o));
  ASSIGN_OR_RETURN(DatasetWriter writer, DatasetWriter::Create(out_dir, vehicle->calibration()));
  RETURN_IF_ERROR(writer.WriteWorldGeoJson(SerializeGeoJson(WorldToGeoJson(vehicle->world()))));

  // Pipeline: one thread renders frames in order into a small queue; two writers (this
  // thread and one more) encode and write them, as PNG encoding costs more than rendering.
  constexpr size_t kQueue = 4;
  std::mutex mu;
  std::condition_variable cv;
  std::deque<SimFrame> queue;
  bool stop = false;
  const int64_t n = vehicle->num_frames();
  int64_t taken = 0;
  std::atomic<int64_t> written{0};
  std::vector<StampedPose> gt(n);
  absl::Status status = absl::OkStatus();
  std::thread producer([&] {
    for (int64_t i = 0; i < n; ++i) {
      SimFrame f = vehicle->RenderFrame(i);
      std::unique_lock<std::mutex> lock(mu);
      cv.wait(lock, [&] { return stop || queue.size() < kQueue; });
      if (stop) return;
      queue.push_back(std::move(f));
      cv.notify_all();
    }
  });
  // Returns false when all frames are taken or writing failed.
  auto write_one = [&]() -> bool {
    SimFrame f;
    {
      std::unique_lock<std::mutex> lock(mu);
      if (taken >= n || !status.ok()) return false;
      ++taken;
      cv.wait(lock, [&] { return !queue.empty() || stop; });
      if (queue.empty()) return false;  // another writer failed
      f = std::move(queue.front());
      queue.pop_front();
      cv.notify_all();
    }
    const absl::Status st = writer.WriteFrame(f.timestamp_ns, f.images, f.labels);
    gt[f.index] = {f.timestamp_ns, f.world_from_body};
    ++written;
    if (!st.ok()) {
      std::lock_guard<std::mutex> lock(mu);
      if (status.ok()) status = st;
      stop = true;
      cv.notify_all();
      return false;
    }
    return true;
  };
  std::thread second_writer([&] {
    while (write_one()) {
    }
  });
  while (write_one())
    if (progress) progress(0.98 * double(written.load()) / double(n));
  second_writer.join();
  {
    std::lock_guard<std::mutex> lock(mu);
    stop = true;
    cv.notify_all();
  }
  producer.join();
  RETURN_IF_ERROR(status);
  for (const StampedPose& p : gt) writer.AddGroundTruth(p);
  for (const ImuSample& s : vehicle->imu()) writer.AddImu(s);
  for (const WheelSample& s : vehicle->wheels()) writer.AddWheel(s);
  RETURN_IF_ERROR(writer.Finish(vehicle->Meta()));
  if (progress) progress(1.0);
  return absl::OkStatus();
}

}  // namespace lessmap::sim
