// Vehicle routes: a continuous, dynamically plausible trajectory of the body frame B
// (rear-axle centre on the ground, x forward, y left, z up) through a World.
//
// The planar motion comes from a kinematic bicycle model (wheelbase L, steering limited to
// kMaxSteeringRad and its rate) tracking a path with pure pursuit at kInternalRateHz. The
// path follows the aisle network (or given waypoints) with rounded corners. Speed slows for
// curvature, varies smoothly and stops now and then. Pitch, roll and heave are damped
// oscillators driven by braking, lateral acceleration and random bumps, so the cameras see
// the ground a little off the flat-ground assumption.
//
// A Trajectory is an immutable value; its const methods are safe to call concurrently.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "common/geometry/se2.h"
#include "tests/sim/world.h"

namespace lessmap::sim {

inline constexpr double kMaxSteeringRad = 0.6;       // ~34 deg at the road wheels
inline constexpr double kMaxSteeringRateRadps = 0.6;
inline constexpr double kInternalRateHz = 200.0;
// Body outline used for clearance checks: rear overhang, front overhang past the front axle,
// half width (metres, B).
inline constexpr double kBodyRearOverhangM = 1.0;
inline constexpr double kBodyFrontOverhangM = 0.9;
inline constexpr double kBodyHalfWidthM = 0.95;

struct VehicleState {
  int64_t timestamp_ns = 0;
  // Includes pitch/roll wobble and the small z (suspension heave) of the body origin.
  Eigen::Isometry3d world_from_body = Eigen::Isometry3d::Identity();
  Eigen::Vector3d velocity_world = Eigen::Vector3d::Zero();        // of the body origin, m/s
  Eigen::Vector3d angular_velocity_body_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_world_mps2 = Eigen::Vector3d::Zero();      // of the body origin
  double speed_mps = 0.0;       // signed forward speed of the rear-axle centre
  double yaw_rate_radps = 0.0;  // planar yaw rate (about world z)
  double steering_rad = 0.0;    // road-wheel angle of the bicycle model, + = left
};

class Trajectory {
 public:
  Trajectory() = default;
  // From states sampled on a uniform grid (at least two, strictly increasing timestamps).
  // Used by PlanRoute and by tests that need a hand-made trajectory (e.g. standing still).
  // `stops` fills stop_intervals().
  static absl::StatusOr<Trajectory> FromStates(
      std::vector<VehicleState> states, std::vector<std::pair<int64_t, int64_t>> stops = {});

  // Interpolated state; t is clamped to [start_ns, end_ns].
  VehicleState StateAt(int64_t t_ns) const;
  int64_t start_ns() const { return states_.empty() ? 0 : states_.front().timestamp_ns; }
  int64_t end_ns() const { return states_.empty() ? 0 : states_.back().timestamp_ns; }
  // Distance driven by the body origin (planar), metres.
  double length_m() const { return length_m_; }
  // Planar pose (x, y, yaw) of world_from_body at t.
  SE2 PlanarPoseAt(int64_t t_ns) const;
  // The internal samples (kInternalRateHz for planned routes).
  const std::vector<VehicleState>& states() const { return states_; }
  // Time intervals in which the vehicle brakes to a stop, stands, and pulls away again.
  const std::vector<std::pair<int64_t, int64_t>>& stop_intervals() const { return stops_; }

 private:
  std::vector<VehicleState> states_;
  std::vector<double> yaw_unwrapped_;
  std::vector<double> pitch_, roll_;
  std::vector<std::pair<int64_t, int64_t>> stops_;
  double length_m_ = 0.0;
};

struct RouteOptions {
  uint64_t seed = 1;
  double length_m = 320;  // distance to drive (a waypoint route that is not closed ends sooner)
  double min_speed_mps = 0.5, max_speed_mps = 4.0;  // cruise between; stops go below
  int64_t start_ns = 1'700'000'000'000'000'000;
  // Wobble amplitudes: braking pitches the nose down, bumps excite both, 1-3 Hz, damped.
  double wobble_pitch_deg = 0.4, wobble_roll_deg = 0.3;
  // Optional path (W, metres); else the route is chosen through world.aisles.
  std::vector<Eigen::Vector2d> waypoints;
  double start_offset_m = 0;  // start this far along the chosen path
  double wheelbase_m = 2.7;
  // Mean distance between stop-and-go events (at least one on routes over 150 m).
  double mean_stop_spacing_m = 120.0;
};

// Aisle routes of 250 m or more always revisit an earlier place (within 1 m of the path
// after >= 50 m of driving: a loop-closure opportunity); routes of 120-250 m try to.
// Turns at junctions are chosen by seed; routes never U-turn in an aisle.
// Errors: InvalidArgument for bad lengths, speeds or wheelbase, or fewer than two waypoints;
// FailedPrecondition for a world with no aisles and no waypoints, or an aisle network
// without a loop.
// The route never brings the body outline (above) into an occluder's footprint: a route that
// would is re-planned (aisle routes) or refused (FailedPrecondition for waypoint routes).
absl::StatusOr<Trajectory> PlanRoute(const World& world, const RouteOptions& options);

// The body outline at a planar pose, four corners counter-clockwise (W).
std::vector<Eigen::Vector2d> BodyFootprint(const SE2& world_from_body, double wheelbase_m);

// Reads a waypoint file: one `x,y` pair (metres, W) per line; an optional header line,
// blank lines and `#` comments are skipped. Errors: NotFound for a missing file,
// InvalidArgument naming the line for a malformed or non-finite value.
absl::StatusOr<std::vector<Eigen::Vector2d>> ReadWaypointsCsv(const std::string& path);

}  // namespace lessmap::sim
