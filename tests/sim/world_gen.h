// Seeded procedural parking lots (DESIGN.md section 4): rows of slots with open, T and U
// ends, aisles with solid and dashed lane lines, arrows, stop lines, crosswalks and a few
// symbols, parked cars, and indoor pillars. The result is a World in W (metres, x east,
// y north, origin at the lot's south-west corner) with its raster built.
//
// Layout: slot rows run east-west in back-to-back pairs; horizontal aisles run between the
// pairs and along the south and north sides; vertical aisles run at both ends (the ring) and,
// in long rows, every `slots_per_block` slots. world.aisles holds the centre line of every
// aisle segment between two junctions, so the network is a connected grid with loops.
#pragma once

#include <cstdint>

#include "absl/status/statusor.h"
#include "tests/sim/world.h"

namespace lessmap::sim {

struct WorldOptions {
  uint64_t seed = 1;
  bool indoor = false;       // concrete floor, pillars between slot groups
  int slot_rows = 4;         // 1 .. 60
  int slots_per_row = 20;    // 1 .. 400
  double car_density = 0.3;  // probability that a slot holds a parked car, [0, 1]

  // Long rows are cut into blocks by cross aisles after this many slots.
  int slots_per_block = 24;
  // Raster resolution (metres per pixel) and stain density of the ground texture.
  double raster_mpp = 0.02;
  double stain_density_per_100m2 = 1.5;
  // False skips RasterizeWorld (vector-only worlds are quick; routes need no raster).
  bool rasterize = true;
};

// Errors: InvalidArgument naming the option that is out of range.
absl::StatusOr<World> GenerateWorld(const WorldOptions& options);

// Arrow shapes, as painted in aisles. The polygon is in the arrow's own frame: tail centre at
// the origin, pointing +x, y to the left; about 3 m long and at most 1 m to either side.
enum class ArrowShape { kStraight, kLeft, kRight, kUTurn, kStraightLeft, kStraightRight };
std::vector<Eigen::Vector2d> ArrowPolygon(ArrowShape shape, double shaft_width_m);

}  // namespace lessmap::sim
