// `lessmap-fleet`: simulated vehicles against a running lessmap-server (tests/fleet/fleet.h).
//
//   lessmap-fleet --server 127.0.0.1:50051 --operator-token OP
//       --vehicle car-0=TOKEN0 --vehicle car-1=TOKEN1 --vehicle car-2=TOKEN2
//       --work-dir out/fleet --png out/fleet_map.png
//
// Prints progress on stderr and, at the end, the per-vehicle and per-round table and the
// figures on stdout. Exit 0 on success, 1 on a failed run, 2 on bad flags.
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "absl/strings/str_split.h"
#include "tests/fleet/fleet.h"

int main(int argc, char** argv) {
  lessmap::fleet::FleetOptions o;
  std::vector<std::string> vehicles;
  std::string presets = "sunny,dusk,cloudy,night_indoor";
  std::string outage_stop, outage_start;
  double hint_dx = o.hint_offset.x(), hint_dy = o.hint_offset.y(), hint_dyaw_deg = o.hint_offset.yaw() * 180 / M_PI;
  bool quiet = false;

  CLI::App app{
      "lessmap-fleet: simulated vehicles (SDK sessions from rendered pixels) map, localize and update one "
      "parking lot on a running lessmap-server. Round 1: the first vehicle maps the empty site; later rounds: "
      "every vehicle localizes under its own lighting with map update on, the last of 3+ vehicles drives an "
      "aisle nobody mapped, and from --repaint-round on the lot is repainted. Ground truth scores the result "
      "(after aligning the map frame once); the sessions never see it beyond their initial hint."};
  app.add_option("--server", o.server, "map server HOST:PORT")->required();
  app.add_option("--operator-token", o.operator_token, "operator token (site creation, stats, diffs)")->required();
  app.add_option("--vehicle", vehicles, "ID=TOKEN of one vehicle (vehicle token bound to ID); repeat per vehicle")
      ->required();
  app.add_option("--site", o.site, "site name (created when missing)")->capture_default_str();
  app.add_option("--tile-size", o.tile_size_m, "tile size of a created site, metres (0 = server default)")
      ->check(CLI::Range(0.0, 1024.0));
  app.add_option("--seed", o.seed, "seed of the simulated lot")->capture_default_str();
  app.add_option("--car-density", o.car_density, "parked-car probability per slot")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--rounds", o.rounds, "rounds (round 1: first visit by the first vehicle)")
      ->check(CLI::Range(1, 50))->capture_default_str();
  app.add_option("--repaint-round", o.repaint_round, "the lot is repainted before this round (0 = never)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--repaint-variant", o.repaint_variant, "change variant: removed, added, moved, worn, dirt")
      ->capture_default_str();
  app.add_option("--repaint-fraction", o.repaint_fraction, "fraction of the markings changed")
      ->check(CLI::Range(0.01, 1.0))->capture_default_str();
  app.add_option("--laps", o.laps, "route length in loops of the lot's south half (~130 m each)")
      ->check(CLI::Range(0.1, 20.0))->capture_default_str();
  app.add_option("--max-frames", o.max_frames, "cap on frames per drive (0 = the whole route)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--presets", presets, "lighting presets, comma-separated; vehicle i in round r uses "
                                       "preset (i + r - 1) mod n")->capture_default_str();
  app.add_option("--width", o.width, "image width")->check(CLI::Range(64, 4096))->capture_default_str();
  app.add_option("--height", o.height, "image height")->check(CLI::Range(48, 4096))->capture_default_str();
  app.add_option("--bev-cell", o.bev_cell_m, "bird's-eye cell size, metres")
      ->check(CLI::Range(0.005, 0.2))->capture_default_str();
  app.add_option("--hint-dx", hint_dx, "initial hint offset from the true start, metres (not vehicle 0's "
                                       "first visit)")->capture_default_str();
  app.add_option("--hint-dy", hint_dy, "initial hint offset, metres")->capture_default_str();
  app.add_option("--hint-dyaw", hint_dyaw_deg, "initial hint offset, degrees")->capture_default_str();
  app.add_option("--work-dir", o.work_dir, "tile caches, upload queues, calibration and routes per vehicle")
      ->required();
  app.add_option("--png", o.png, "PNG of the evolving map with the routes (per round: NAME_r<k>.png too)");
  app.add_option("--outage-round", o.outage_round, "stop the server during this round (0 = none)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--outage-stop", outage_stop, "shell command that stops the server");
  app.add_option("--outage-start", outage_start, "shell command that starts it again (same address)");
  app.add_option("--outage-from", o.outage_from, "fraction of the first vehicle's drive at which to stop")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--outage-to", o.outage_to, "fraction at which to restart")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_flag("--self-calibrate,!--no-self-calibrate", o.self_calibrate,
               "refine each vehicle's camera rotations and heights on its first drive (default on)");
  app.add_flag("--deterministic", o.deterministic,
               "vehicles take their frames in turn and fetch/upload on sensor time: the same report "
               "on every run");
  app.add_flag("--quiet", quiet, "no progress lines");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "lessmap-fleet: %s (see --help)\n", e.what());
    return 2;
  }
  for (const std::string& v : vehicles) {
    std::vector<std::string> kv = absl::StrSplit(v, absl::MaxSplits('=', 1));
    if (kv.size() != 2 || kv[0].empty() || kv[1].empty()) {
      std::fprintf(stderr, "lessmap-fleet: --vehicle wants ID=TOKEN, got '%s' (see --help)\n", v.c_str());
      return 2;
    }
    o.vehicles.push_back({kv[0], kv[1]});
  }
  o.presets = absl::StrSplit(presets, ',', absl::SkipEmpty());
  o.hint_offset = lessmap::SE2(hint_dx, hint_dy, hint_dyaw_deg * M_PI / 180.0);
  if (o.outage_round > 0) {
    if (outage_stop.empty() || outage_start.empty()) {
      std::fprintf(stderr, "lessmap-fleet: --outage-round needs --outage-stop and --outage-start (see --help)\n");
      return 2;
    }
    o.stop_server = [outage_stop] { (void)std::system(outage_stop.c_str()); };
    o.start_server = [outage_start] { (void)std::system(outage_start.c_str()); };
  }
  if (!quiet) {
    o.progress = [](const std::string& line) {
      std::fprintf(stderr, "%s\n", line.c_str());
      std::fflush(stderr);
    };
  }
  auto report = lessmap::fleet::RunFleet(o);
  if (!report.ok()) {
    std::fprintf(stderr, "lessmap-fleet: %s\n", std::string(report.status().message()).c_str());
    return 1;
  }
  std::printf("%s", lessmap::fleet::FormatReport(*report, o).c_str());
  if (!o.png.empty()) std::printf("wrote %s (and per round)\n", o.png.c_str());
  return 0;
}
