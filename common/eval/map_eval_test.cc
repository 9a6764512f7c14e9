#include "common/eval/map_eval.h"

#include <cmath>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

MarkingEdge Edge(Eigen::Vector2d a, Eigen::Vector2d b, Eigen::Vector2d normal) {
  MarkingEdge e;
  e.a = a;
  e.b = b;
  e.normal = normal;
  return e;
}

MapLine Line(Eigen::Vector2d a, Eigen::Vector2d b, Eigen::Vector2d normal) {
  MapLine l;
  l.p0 = a;
  l.p1 = b;
  l.normal = normal;
  return l;
}

// A route along the x axis, true edges 1 m and 5 m to its side, a map that holds the near
// edge (2 cm off), the far edge's other side (wrong normal) and a line on bare ground.
TEST(MapEvalTest, ScoresPrecisionRecallAndRecallPerDistanceFromTheRoute) {
  GroundTruth truth;
  truth.edges.push_back(Edge({0, 1}, {10, 1}, {0, -1}));
  truth.edges.push_back(Edge({0, 5}, {10, 5}, {0, -1}));
  truth.edges.push_back(Edge({0, 30}, {10, 30}, {0, -1}));  // beyond reach: not counted
  std::vector<StampedPose> route;
  for (int i = 0; i <= 20; ++i) {
    StampedPose p;
    p.timestamp_ns = i;
    p.world_from_body.translation() = Eigen::Vector3d(0.5 * i, 0, 0);
    route.push_back(p);
  }
  const std::vector<MapLine> map = {Line({0, 0.98}, {10, 0.98}, {0, -1}),  // near edge, 2 cm off
                                    Line({0, 5}, {4, 5}, {0, 1}),          // far edge, wrong side
                                    Line({2, 2.5}, {4, 2.5}, {0, -1})};    // no marking there
  const MapEvalResult r = EvaluateMap(map, truth, SE2(), route);
  EXPECT_NEAR(r.map_length_m, 16.0, 0.05);
  EXPECT_NEAR(r.precision, 10.0 / 16.0, 0.01);
  EXPECT_NEAR(r.rms_m, 0.02, 0.002);
  EXPECT_NEAR(r.reachable_edge_length_m, 20.0, 0.05);
  EXPECT_NEAR(r.recall, 0.5, 0.01);
  EXPECT_NEAR(r.wrong_side_m, 4.0, 0.05);
  // 6 m reach in three bands: the near edge in 0-2 m, the far one in 4-6 m.
  EXPECT_NEAR(r.reachable_band_m[0], 10.0, 0.05);
  EXPECT_NEAR(r.reachable_band_m[1], 0.0, 1e-9);
  EXPECT_NEAR(r.reachable_band_m[2], 10.0, 0.05);
  EXPECT_NEAR(r.band_recall(0), 1.0, 0.01);
  EXPECT_NEAR(r.band_recall(2), 0.0, 1e-9);
  EXPECT_NEAR(r.seen_edge_length_m, 0.0, 1e-9);  // no visibility test given

  // Cameras that see 3 m to the side and 1 m ahead of the vehicle: the far edge is never
  // seen, and the near edge only where the route passes (it ends at x = 10, seen up to 11).
  const VisibilityTest sees = [](const Eigen::Vector2d& p, const SE2& pose) {
    const Eigen::Vector2d b = pose.inverse() * p;
    return std::abs(b.y()) < 3.0 && b.x() > -1.0 && b.x() < 1.0;
  };
  std::vector<StampedPose> half(route.begin(), route.begin() + 11);  // x = 0 .. 5
  const MapEvalResult s = EvaluateMap(map, truth, SE2(), half, {}, sees);
  EXPECT_NEAR(s.seen_edge_length_m, 6.0, 0.05);  // the near edge from x = 0 to 6
  EXPECT_NEAR(s.seen_recall(), 1.0, 0.01);
  // Within 6 m of the half route: the near edge whole, the far one up to x = 5 + sqrt(11).
  EXPECT_NEAR(s.reachable_edge_length_m, 10.0 + 5.0 + std::sqrt(11.0), 0.05);
}

}  // namespace
}  // namespace lessmap
