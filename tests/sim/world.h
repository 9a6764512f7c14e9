// The simulated world: painted ground markings, occluders (parked cars, pillars) and a
// ground raster the camera renderer samples. World frame W: metric, z up, ground at z = 0.
//
// A World is a plain value, except that its cv::Mat rasters share pixels between copies
// (cv::Mat semantics); RasterizeWorld always allocates new rasters, so re-rasterizing a copy
// never changes the original. Functions here are thread-compatible (no globals); concurrent
// reads of one World are safe.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "common/geometry/features.h"

namespace lessmap::sim {

enum class MarkingType : uint8_t {
  kSlotLine,     // parking slot boundary (open, T or U ends)
  kLaneSolid,    // solid lane / aisle line
  kLaneDashed,   // one dash of a dashed lane line
  kStopLine,
  kArrow,        // straight, left, right, U-turn, combined
  kCrosswalk,    // one crosswalk bar
  kSymbol,       // other symbols (text blocks, disabled-parking sign, ...)
};
// Stable lower_snake names ("slot_line", "lane_solid", ...), used in GeoJSON.
const char* MarkingTypeName(MarkingType t);
// Inverse of MarkingTypeName; false for an unknown name.
bool MarkingTypeFromName(const std::string& name, MarkingType* type);

// One painted region. Its polygon is simple, counter-clockwise, in W.
struct Marking {
  int32_t id = 0;
  MarkingType type = MarkingType::kSlotLine;
  Label colour = Label::kWhitePaint;  // kWhitePaint or kYellowPaint
  std::vector<Eigen::Vector2d> polygon;
  float wear = 0.f;  // 0 = fresh paint, 1 = gone; worn paint is partly erased in the raster
};

// An axis-aligned (in its own frame) box standing on the ground: a parked car or a pillar.
struct Occluder {
  enum class Kind : uint8_t { kCar, kPillar } kind = Kind::kCar;
  Eigen::Vector2d center = Eigen::Vector2d::Zero();  // W, metres
  double yaw = 0.0;                                  // radians
  Eigen::Vector2d half_extent = Eigen::Vector2d(2.3, 0.9);
  double height = 1.5;  // metres
  cv::Vec3b colour_bgr = {80, 80, 80};
};

struct World {
  std::string name;  // e.g. "outdoor-seed-7"
  bool indoor = false;
  Eigen::AlignedBox2d bounds;  // the ground area that exists
  std::vector<Marking> markings;
  std::vector<Occluder> occluders;
  // Drivable centre lines through the aisles (polylines in W); routes follow them.
  // Polylines meet at shared endpoints (junctions); endpoints closer than 1 m are one node.
  std::vector<std::vector<Eigen::Vector2d>> aisles;

  // Ground raster, built from markings and ground texture by RasterizeWorld():
  // pixel (col, row) covers W point origin + (col + 0.5, row + 0.5) * mpp, x east, y north
  // (row index grows with y).
  double raster_mpp = 0.02;
  Eigen::Vector2d raster_origin = Eigen::Vector2d::Zero();
  cv::Mat albedo;  // CV_8UC3 BGR: asphalt/concrete texture, paint, stains
  cv::Mat labels;  // CV_8U, lessmap::Label values (kGround, kWhitePaint, kYellowPaint)

  // Texture inputs of RasterizeWorld. Stains (oil, dirt, tyre marks) per 100 m^2; a world
  // re-rasterized with the same seed and a higher density keeps its earlier stains and adds
  // more (the "dirt" change variant relies on this).
  double stain_density_per_100m2 = 1.5;
  uint64_t raster_seed = 0;  // the seed of the last RasterizeWorld()
};

// Builds world->albedo and world->labels over world->bounds at world->raster_mpp (raster
// origin = bounds.min()). Ground texture (asphalt outdoors, concrete indoors) with
// low-frequency variation and grain; paint with anti-aliased edges in the albedo and exact
// (pixel centre in polygon) labels; worn paint erased in patches in both consistently;
// stains only in the albedo. Occluders are not drawn (the renderer draws them as boxes).
// Errors: InvalidArgument for empty/non-finite bounds, mpp <= 0, or a raster over 400 Mpx.
absl::Status RasterizeWorld(World* world, uint64_t seed);

// A well-mixed 64-bit seed for an independent random stream `stream` of `seed` (splitmix64),
// so each part of the simulator draws from its own stream and stays stable when others change.
uint64_t DeriveSeed(uint64_t seed, uint64_t stream);

// ---- Small polygon helpers shared by the generator, variants and tests (W, metres). ----

// Shoelace area, positive for counter-clockwise rings (open rings; closing point optional).
double SignedArea(const std::vector<Eigen::Vector2d>& ring);
// Reverses `ring` if it is clockwise.
void MakeCounterClockwise(std::vector<Eigen::Vector2d>* ring);
// Even-odd point-in-polygon test.
bool PointInPolygon(const std::vector<Eigen::Vector2d>& ring, const Eigen::Vector2d& p);
// True if the two simple polygons' interiors or boundaries touch (edge crossing or
// containment).
bool PolygonsIntersect(const std::vector<Eigen::Vector2d>& a,
                       const std::vector<Eigen::Vector2d>& b);
// Distance from p to the polygon's boundary (0 on it), metres.
double DistanceToPolygonBoundary(const std::vector<Eigen::Vector2d>& ring,
                                 const Eigen::Vector2d& p);
// The occluder's ground footprint, four corners, counter-clockwise.
std::vector<Eigen::Vector2d> OccluderFootprint(const Occluder& o);

}  // namespace lessmap::sim
