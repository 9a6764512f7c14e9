// The fleet driver (DESIGN.md sections 1, 4, 12-14): N simulated vehicles drive their own
// routes and lighting presets through one simulated lot against a running lessmap-server,
// each through the SDK Session from rendered pixels (SimVehicle in-memory streams, no data
// set files). Rounds:
//   round 1   vehicle 0 alone, on an empty site: the session maps the first visit from its own
//             sensors (map_first_visit) and uploads the keyframes;
//   round 2+  every vehicle localizes with map update on (uploads refine the map); the last
//             vehicle (with 3 or more) also drives the north aisle nobody mapped;
//   repaint   from `repaint_round` on, the lot is a change variant (tests/sim/variants.h):
//             markings removed, added or moved.
// Evaluation only (never fed to a session): ground-truth poses score localization after the
// map frame is aligned ONCE to the world (one SE(2) from the first localization round's
// LOCALIZED frames), and the variant's changed markings define the regions the update
// changed. The vehicle's only ground truth is its initial hint: vehicle 0's first-visit
// hint is its exact start (the site's surveyed entrance defines the map frame), every other
// hint is the true start moved by `hint_offset`, as GNSS or an entrance would give it.
//
// Thread safety: RunFleet runs one thread per vehicle inside a round (taking turns when
// deterministic); callbacks are called from those threads (progress under a lock, one line
// at a time).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/geometry/se2.h"

namespace lessmap::fleet {

struct FleetVehicle {
  std::string id;     // bound to its token on the server
  std::string token;  // vehicle role
};

struct FleetOptions {
  // Server.
  std::string server;  // HOST:PORT
  std::string operator_token;
  std::vector<FleetVehicle> vehicles;  // vehicle 0 maps first; with >= 3 the last explores
  std::string site = "lot";
  double tile_size_m = 0.0;  // for a site the fleet creates (0 = the server's default)
  // World and drives.
  uint64_t seed = 3;  // one lot for all vehicles
  double car_density = 0.2;
  int rounds = 4;
  int repaint_round = 3;  // the lot is repainted before this round; 0 = never
  std::string repaint_variant = "moved";
  double repaint_fraction = 0.2;
  double laps = 1.0;    // route length in loops of the lot's south half (~130 m a loop)
  int max_frames = 0;   // per drive (0 = whole route); for quick tests
  std::vector<std::string> presets = {"sunny", "dusk", "cloudy", "night_indoor"};
  int width = 640, height = 480;
  double bev_cell_m = 0.025;
  // Each vehicle refines its written camera rotations and heights once, from the frames of its
  // first drive (client_sdk/calibration), and keeps the result for every later drive, as a
  // vehicle keeps its calibration; first visits then take heading from registration.
  bool self_calibrate = true;
  SE2 hint_offset = SE2(0.8, -0.6, 0.035);  // metres, metres, radians
  // Deterministic: the vehicles of a round take their frames in turn (vehicle 0, 1, ... for
  // every frame index) and each session fetches and uploads on its own thread on sensor time
  // (SessionOptions::synchronous_network), so a run gives the same report on every machine.
  // Off: the vehicles run concurrently with background network threads, as on the road,
  // and the figures vary from run to run by thread timing.
  bool deterministic = false;
  // Outputs: caches, queues, routes under work_dir; the map PNG (per round: _r<k> added).
  std::string work_dir;
  std::string png;
  // Fault injection: in round `outage_round` (0 = none) `stop_server` runs when vehicle 0
  // has driven `outage_from` of its frames and `start_server` at `outage_to`.
  int outage_round = 0;
  double outage_from = 0.3, outage_to = 0.6;
  std::function<void()> stop_server, start_server;
  // One line of progress (may be empty).
  std::function<void(const std::string&)> progress;
};

// Status counts in PoseStatus order: INITIALIZING, LOCALIZED, ODOMETRY_ONLY, LOST.
using StatusCounts = std::array<int, 4>;

struct Errors {
  int n = 0;
  double rmse_m = 0.0, max_m = 0.0;
};

struct DriveReport {
  int round = 0;
  std::string vehicle_id, preset, role;  // role: "first visit", "localize", "explore"
  int frames = 0;
  StatusCounts status{};
  int from_cache_frames = 0;        // map_from_cache_only
  int from_cache_localized = 0;     // of those, LOCALIZED
  double route_m = 0.0;
  Errors all;                       // LOCALIZED frames (every frame for the first visit)
  Errors changed_region;            // LOCALIZED frames near repainted markings
  Errors unmapped_aisle;            // LOCALIZED frames in the north aisle (explorer)
  StatusCounts unmapped_status{};   // frames in the north aisle
  int64_t keyframes = 0, uploads_enqueued = 0, uploads_acked = 0, uploads_pending = 0;
  double frame_ms_median = 0.0;
  bool first_visit = false;
};

struct RoundReport {
  int round = 0;
  bool repainted = false;
  int64_t version = 0, tiles = 0, tile_bytes = 0, published_lines = 0, server_uploads = 0;
  int64_t lines_added = 0, lines_removed = 0;  // Diff over the round
  int64_t uploads_landed = 0;                  // server uploads during the round
  double mapped_route_km = 0.0;                // distinct ground the fleet drove so far
  // Repaint tracking (after the repaint): map lines still on removed paint, new markings
  // (in view of the routes) that have a map line.
  int stale_lines = -1;
  int new_markings_seen = 0, new_markings_mapped = 0;
  std::vector<DriveReport> drives;
  std::string png;
};

// Where the error against the fleet's merged map comes from (LOCALIZED frames of the rounds
// before the repaint, map frame aligned): the part every drive shares at a place (the mean
// error vector of the 4 m cell of ground, over all drives there: the map's own distortion)
// and what is left per drive (localization noise, a vehicle's calibration).
struct ErrorSplit {
  int frames = 0, cells = 0;
  double total_rmse_m = 0.0;
  double shared_rmse_m = 0.0;    // of the cells' mean error vectors, per frame
  double residual_rmse_m = 0.0;  // of frame error minus its cell's mean
  // The map's scale against the truth: a similarity fit of the same estimates (after the one
  // alignment) onto the true positions; > 1 means the map is too small. Evaluation only.
  double scale = 1.0;
  double similarity_rmse_m = 0.0;  // left after that fit
};

struct FleetReport {
  SE2 world_from_map;  // the one alignment, applied to every estimate before scoring
  bool aligned = false;
  std::vector<RoundReport> rounds;
  ErrorSplit split;
};

// Checks the options (InvalidArgument naming the bad one), creates the site when missing,
// runs the rounds. Errors: the first failing drive's or RPC's status.
absl::StatusOr<FleetReport> RunFleet(const FleetOptions& options);

// The per-vehicle and per-round table and the update, repaint, aisle and fault figures.
std::string FormatReport(const FleetReport& report, const FleetOptions& options);

}  // namespace lessmap::fleet
