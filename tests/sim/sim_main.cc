// lessmap-sim: writes a simulated drive as a data set directory (DESIGN.md sections 4, 15).
//
//   lessmap-sim --out DIR                       # 320 m sunny outdoor drive with loops
//   lessmap-sim --out DIR --preset night_indoor --indoor --seed 4 --contact-sheet s.png
//
// Bad input: one line naming the problem on stderr, exit code 2.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>

#include "absl/strings/str_join.h"
#include "tests/sim/contact_sheet.h"
#include "tests/sim/lighting.h"
#include "tests/sim/scenario.h"

namespace {

int Fail(const absl::Status& st) {
  std::fprintf(stderr, "lessmap-sim: %s\n", std::string(st.message()).c_str());
  const bool input = st.code() == absl::StatusCode::kInvalidArgument ||
                     st.code() == absl::StatusCode::kNotFound ||
                     st.code() == absl::StatusCode::kPermissionDenied ||
                     st.code() == absl::StatusCode::kFailedPrecondition;
  return input ? 2 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  using lessmap::sim::ScenarioOptions;
  ScenarioOptions o;
  std::string out, sheet;
  int64_t sheet_frame = -1;
  bool no_labels = false;
  CLI::App app{"lessmap-sim: simulate a drive through a parking lot and write it as a data set"};
  app.add_option("--out", out, "output data set directory")->required();
  app.add_option("--seed", o.seed, "seed of world, route, noise and calibration error")->capture_default_str();
  app.add_option("--preset", o.preset,
                 "lighting preset: " + absl::StrJoin(lessmap::sim::PresetNames(), ", "))
      ->capture_default_str();
  app.add_flag("--indoor", o.indoor, "procedural garage (concrete, pillars) instead of an outdoor lot");
  app.add_option("--floor", o.floor_png, "top-down floor image (PNG) as the world");
  app.add_option("--mpp", o.floor_mpp, "metres per pixel of --floor");
  app.add_option("--waypoints", o.waypoints_csv, "route waypoints CSV (x,y metres, world frame)");
  app.add_option("--variant", o.variant, "change variant: none, removed, added, moved, worn, dirt")
      ->capture_default_str();
  app.add_option("--length", o.route_length_m, "route length, metres")->capture_default_str();
  app.add_option("--cars", o.car_density, "parked-car density per slot, 0..1")->capture_default_str();
  app.add_option("--width", o.width, "image width, px")->capture_default_str();
  app.add_option("--height", o.height, "image height, px")->capture_default_str();
  app.add_option("--calib-rot-error-deg", o.calib_rotation_error_deg,
                 "rotation error of the written calibration, degrees")->capture_default_str();
  app.add_option("--calib-trans-error-m", o.calib_translation_error_m,
                 "translation error of the written calibration, metres")->capture_default_str();
  app.add_option("--wobble", o.wobble_scale, "scale of the body pitch/roll wobble")->capture_default_str();
  app.add_flag("--no-labels", no_labels, "do not write label masks");
  app.add_option("--vehicle-id", o.vehicle_id, "vehicle id recorded in meta.yaml")->capture_default_str();
  app.add_option("--contact-sheet", sheet, "also write a contact sheet PNG of one frame");
  app.add_option("--sheet-frame", sheet_frame, "frame index of the contact sheet (default: middle)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "lessmap-sim: %s (see --help)\n", e.what());
    return 2;
  }
  o.write_labels = !no_labels;

  if (absl::Status st = lessmap::sim::ValidateScenario(o); !st.ok()) return Fail(st);
  if (absl::Status st = lessmap::sim::CheckOutputDirectory(out); !st.ok()) return Fail(st);
  if (!sheet.empty()) {
    if (absl::Status st = lessmap::sim::CheckOutputDirectory(
            std::filesystem::path(sheet).parent_path().empty()
                ? "."
                : std::filesystem::path(sheet).parent_path().string());
        !st.ok())
      return Fail(st);
  }

  const auto t0 = std::chrono::steady_clock::now();
  int last_percent = -1;
  absl::Status st = lessmap::sim::WriteDataset(o, out, [&](double f) {
    const int p = static_cast<int>(f * 100.0);
    if (p != last_percent) {
      last_percent = p;
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::fprintf(stderr, "\rlessmap-sim: %3d%%  %.0f s", p, s);
    }
  });
  std::fprintf(stderr, "\n");
  if (!st.ok()) return Fail(st);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  if (!sheet.empty()) {
    // Rebuilds the same scenario (deterministic) to render the chosen frame.
    auto vehicle = lessmap::sim::SimVehicle::Create(o);
    if (!vehicle.ok()) return Fail(vehicle.status());
    const auto& v = **vehicle;
    const int64_t k = sheet_frame < 0 ? v.num_frames() / 2 : sheet_frame;
    if (k >= v.num_frames())
      return Fail(absl::InvalidArgumentError("--sheet-frame " + std::to_string(k) +
                                             " is past the last frame " +
                                             std::to_string(v.num_frames() - 1)));
    lessmap::sim::SimFrame f = v.RenderFrame(k);
    lessmap::sim::ContactSheetInput in;
    in.images = f.images;
    in.labels = f.labels;
    for (const auto& c : v.true_rig().cameras) in.names.push_back(c.name);
    for (const auto& s : v.trajectory().states()) in.route.push_back(s.world_from_body.translation().head<2>());
    in.world_from_body = lessmap::SE2::FromIsometry3(f.world_from_body);
    in.caption = "seed " + std::to_string(o.seed) + ", " + o.preset + ", " + v.Meta().world +
                 ", frame " + std::to_string(k) + " of " + std::to_string(v.num_frames());
    if (absl::Status s2 = lessmap::sim::WriteContactSheet(sheet, v.world(), in); !s2.ok())
      return Fail(s2);
  }
  auto vehicle_meta = lessmap::Dataset::Open(out);
  if (!vehicle_meta.ok()) return Fail(vehicle_meta.status());
  std::fprintf(stderr, "lessmap-sim: wrote %s: %zu frames, %.1f m route, %zu IMU and %zu wheel samples in %.1f s\n",
               out.c_str(), vehicle_meta->num_frames(), vehicle_meta->meta().route_length_m,
               vehicle_meta->imu().size(), vehicle_meta->wheel().size(), secs);
  if (!sheet.empty()) std::fprintf(stderr, "lessmap-sim: contact sheet %s\n", sheet.c_str());
  return 0;
}
