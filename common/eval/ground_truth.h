// Ground truth of a world (world.geojson, DESIGN.md section 4) for evaluation: marking
// polygons turned into marking edges with outward normals, and occluders. Evaluation only:
// the vehicle pipeline never reads it.
//
// world.geojson: Polygons with properties {"kind": "marking", "colour": "white"|"yellow"}
// (outer ring counter-clockwise, holes allowed) and {"kind": "occluder", "height": h}
// (height in metres, optional: a missing height means "taller than any camera"). World frame
// W, metres.
#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "common/geometry/features.h"
#include "common/io/geojson.h"

namespace lessmap {

// One straight piece of a marking's boundary. Parts of a polygon's boundary that lie inside
// another marking (overlapping or touching paint) are not edges and are left out.
struct MarkingEdge {
  Eigen::Vector2d a = Eigen::Vector2d::Zero(), b = Eigen::Vector2d::Zero();  // W, metres
  Eigen::Vector2d normal = Eigen::Vector2d::UnitY();  // unit, from paint to unpainted ground
  Label colour = Label::kWhitePaint;
  int marking_index = -1;  // into GroundTruth::markings

  double Length() const { return (b - a).norm(); }
  // Distance of `p` from the segment.
  double Distance(const Eigen::Vector2d& p) const;
};

struct GroundTruthMarking {
  std::vector<std::vector<Eigen::Vector2d>> rings;  // outer ring, then holes; open rings
  Label colour = Label::kWhitePaint;
};

struct GroundTruthOccluder {
  std::vector<Eigen::Vector2d> polygon;  // footprint, W, open ring
  double height_m = 1e9;
};

struct GroundTruth {
  std::vector<GroundTruthMarking> markings;
  std::vector<MarkingEdge> edges;
  std::vector<GroundTruthOccluder> occluders;
};

absl::StatusOr<GroundTruth> GroundTruthFromFeatures(const std::vector<GeoFeature>& features);
absl::StatusOr<GroundTruth> LoadGroundTruth(const std::string& world_geojson_path);

// Point-in-polygon (even-odd over all rings).
bool InsideRings(const std::vector<std::vector<Eigen::Vector2d>>& rings, const Eigen::Vector2d& p);

// A uniform-grid index of segments for radius queries (evaluation helper).
class EdgeGridIndex {
 public:
  // `max_query_radius_m`: the largest radius Query() will be asked for.
  EdgeGridIndex(const std::vector<MarkingEdge>& edges, double max_query_radius_m,
               double cell_m = 1.0);
  // Calls `fn(edge_index)` for every edge that may lie within the radius of `p`.
  template <typename Fn>
  void Query(const Eigen::Vector2d& p, Fn&& fn) const {
    const auto it = cells_.find(Key(p));
    if (it == cells_.end()) return;
    for (int i : it->second) fn(i);
  }

 private:
  int64_t Key(const Eigen::Vector2d& p) const;
  double cell_m_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

}  // namespace lessmap
