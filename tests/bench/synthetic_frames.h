// Realistic frame pairs for the registration bench without the simulator: a procedural
// parking-lot layout of marking polygons (slot stripes, dashed lane lines, arrows, stop
// lines), parked cars that occlude the ground, and frames "seen" from a vehicle pose the way
// the front end would produce them from a 2.5 cm bird's-eye grid: contour points along the
// visible polygon edges with outward normals, noise along the normal growing with range,
// confidence falling with range, dropouts, and one least-squares line per visible edge run.
//
// Frames: layout and poses in the world frame W; frame features in the body frame B.
// Units: metres, radians. Deterministic for a given seed. Not thread-safe (owns an RNG).
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/features.h"
#include "common/geometry/se2.h"

namespace lessmap::bench {

struct MarkingPolygon {
  std::vector<Eigen::Vector2d> vertices;  // counter-clockwise, world frame
  Label label = Label::kWhitePaint;
};

// An axis-aligned-in-its-own-frame box that hides the ground (a parked car).
struct Occluder {
  SE2 world_from_box;
  Eigen::Vector2d half_extent;
};

struct ParkingLot {
  std::vector<MarkingPolygon> markings;
  std::vector<Occluder> occluders;
  double aisle_half_length_m = 0.0;  // the aisle runs along world x in [-L, L] at y = 0
};

struct LotOptions {
  int slots_per_row = 24;
  double stripe_width_m = 0.15;
  double occupied_fraction = 0.4;  // slots with a parked car
};

struct FrameOptions {
  double max_range_m = 8.0;
  double spacing_m = 0.025;      // contour point spacing (BEV cell size)
  double body_half_length_m = 2.6;  // the ego car hides the ground under it
  double body_half_width_m = 1.1;
  double noise_near_m = 0.01;    // normal noise sigma at the vehicle ...
  double noise_per_m = 0.0015;   // ... growing with range
  double dropout = 0.05;         // random point loss (segmentation misses)
  double min_run_m = 0.2;        // shorter visible edge runs give no line
  double run_gap_m = 0.3;        // a gap this long splits an edge into two lines
};

struct FramePair {
  FrameFeatures target, source;  // each in its own body frame
  SE2 world_from_target, world_from_source;
  SE2 target_from_source;        // ground truth
  SE2 initial_target_from_source;  // noisy guess (odometry-like)
};

struct PairOptions {
  double min_step_m = 0.1, max_step_m = 0.4;          // frame interval motion
  double min_turn_rad = 0.0175, max_turn_rad = 0.0873;  // 1-5 deg
  double initial_sigma_m = 0.05;      // initial-guess error, per axis
  double initial_sigma_rad = 0.0175;  // 1 deg
};

class SyntheticFrames {
 public:
  explicit SyntheticFrames(uint32_t seed, const LotOptions& lot = {},
                           const FrameOptions& frame = {});

  const ParkingLot& lot() const { return lot_; }
  // The features seen from `world_from_body` (body frame).
  FrameFeatures See(const SE2& world_from_body);
  // A random pose along the aisle, then a second one a frame interval later.
  FramePair NextPair(const PairOptions& options = {});

 private:
  bool Occluded(const Eigen::Vector2d& eye, const Eigen::Vector2d& p) const;

  std::mt19937 rng_;
  ParkingLot lot_;
  FrameOptions frame_;
};

// Generates the parking-lot layout alone (used by SyntheticFrames).
ParkingLot MakeParkingLot(std::mt19937* rng, const LotOptions& options);

}  // namespace lessmap::bench
