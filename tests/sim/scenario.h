// A complete simulated drive (DESIGN.md section 4): world, route, the true rig that renders,
// the perturbed calibration the vehicle gets, rendered 10 Hz frames, IMU and wheel samples.
// Consumed two ways: as an in-memory stream (SimVehicle, for the fleet driver) or written as
// a data set directory (WriteDataset, DESIGN.md section 15).
//
// Frames: world W, body B (x forward, y left, z up). Units SI, timestamps int64 ns.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/camera/rig.h"
#include "common/io/dataset.h"
#include "common/sensor/samples.h"
#include "tests/sim/renderer.h"
#include "tests/sim/route.h"
#include "tests/sim/world.h"

namespace lessmap::sim {

struct ScenarioOptions {
  uint64_t seed = 1;  // world, route, noise, calibration error: one seed for all
  // A fleet's vehicles share the lot but nothing else. Non-zero, these replace `seed` for the
  // vehicle's calibration error (`rig_seed`) and for one drive's speed profile, wobble, image
  // noise, IMU and wheels (`drive_seed`).
  uint64_t rig_seed = 0;
  uint64_t drive_seed = 0;
  // World: procedural (default) or a top-down floor image with its metres per pixel.
  bool indoor = false;
  std::string floor_png;
  double floor_mpp = 0;
  double car_density = 0.3;    // parked-car probability per slot, [0, 1]
  std::string variant = "none";  // change variant, see variants.h
  double variant_fraction = 0.2;
  // Route: through the aisles, or along a waypoint CSV (x,y metres, W).
  std::string waypoints_csv;
  double route_length_m = 320;
  double wobble_scale = 1.0;   // multiplies the default pitch/roll wobble amplitudes
  // Cameras.
  std::string preset = "sunny";
  int width = 640, height = 480;
  double calib_rotation_error_deg = 0.5, calib_translation_error_m = 0.01;
  double max_range_m = 25.0;
  int render_threads = 2;
  // Output.
  bool write_labels = true;
  std::string vehicle_id = "vehicle-0";
  int64_t start_offset_ns = 0;  // shifts all timestamps (several vehicles, staggered starts)
};

// Checks every option without building anything: unknown preset or variant, missing or
// unreadable floor image or waypoint file, non-positive mpp, out-of-range numbers.
// Errors are InvalidArgument or NotFound and name the option.
absl::Status ValidateScenario(const ScenarioOptions& options);

// One synchronized camera frame.
struct SimFrame {
  int64_t index = 0;
  int64_t timestamp_ns = 0;
  Eigen::Isometry3d world_from_body = Eigen::Isometry3d::Identity();  // ground truth, wobble incl.
  std::vector<cv::Mat> images;  // BGR, one per camera (rig order)
  std::vector<cv::Mat> labels;  // CV_8U Label values, empty when labels are off
};

// The simulated vehicle of one scenario. Owns its world and renderer.
// Thread safety: RenderFrame and the const accessors may be called concurrently; the
// streaming calls (NextFrame, ImuUntil, WheelsUntil) are for one consumer thread.
class SimVehicle {
 public:
  // Validates, then builds world, route, rigs, renderer and the IMU/wheel streams.
  static absl::StatusOr<std::unique_ptr<SimVehicle>> Create(const ScenarioOptions& options);

  const ScenarioOptions& options() const { return options_; }
  const World& world() const { return *world_; }
  const Trajectory& trajectory() const { return trajectory_; }
  const Rig& true_rig() const { return true_rig_; }
  // What the vehicle believes: the true rig with the calibration error applied.
  const Rig& calibration() const { return calibration_; }
  const Renderer& renderer() const { return *renderer_; }
  int64_t num_frames() const { return static_cast<int64_t>(frame_times_.size()); }
  int64_t frame_time_ns(int64_t i) const { return frame_times_[i]; }
  const std::vector<ImuSample>& imu() const { return imu_; }
  const std::vector<WheelSample>& wheels() const { return wheels_; }
  // Meta data for the data set (seed, preset, variant, world kind, route length, ...).
  DatasetMeta Meta() const;

  // Renders frame `i` (0 <= i < num_frames()).
  SimFrame RenderFrame(int64_t i) const;
  // Streaming: the next frame in order; false after the last.
  bool NextFrame(SimFrame* frame);
  // Streaming: samples with timestamp <= t_ns not returned before.
  std::vector<ImuSample> ImuUntil(int64_t t_ns);
  std::vector<WheelSample> WheelsUntil(int64_t t_ns);

 private:
  SimVehicle() = default;
  ScenarioOptions options_;
  std::unique_ptr<World> world_;  // stable address: the renderer points at it
  Trajectory trajectory_;
  Rig true_rig_, calibration_;
  std::unique_ptr<Renderer> renderer_;
  std::vector<int64_t> frame_times_;
  std::vector<ImuSample> imu_;
  std::vector<WheelSample> wheels_;
  std::string world_kind_;
  int64_t next_frame_ = 0;
  size_t next_imu_ = 0, next_wheel_ = 0;
};

// Writes the scenario as a data set in `out_dir`: calib/ (the PERTURBED rig), cam0..3/
// images and labels, imu.csv, wheel.csv, groundtruth.tum (true world_from_body per frame),
// world.geojson, meta.yaml last. All options and the output directory are checked before
// anything is created. Rendering and PNG writing run in a pipeline on two threads.
// `progress` (may be empty) gets the fraction done, from the calling thread.
absl::Status WriteDataset(const ScenarioOptions& options, const std::string& out_dir,
                          const std::function<void(double fraction)>& progress = {});

// Checks that `dir` exists as a writable directory or can be created (its nearest existing
// ancestor is a writable directory). Creates nothing.
absl::Status CheckOutputDirectory(const std::string& dir);

}  // namespace lessmap::sim
