#include "tests/sim/world_gen.h"

#include <map>
#include <numeric>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace lessmap::sim {
namespace {

using Eigen::Vector2d;

WorldOptions VectorOnly(uint64_t seed, bool indoor = false) {
  WorldOptions o;
  o.seed = seed;
  o.indoor = indoor;
  o.rasterize = false;
  return o;
}

// True if the interiors overlap: a proper edge crossing, or a vertex strictly inside.
bool InteriorsOverlap(const std::vector<Vector2d>& a, const std::vector<Vector2d>& b) {
  auto cross = [](const Vector2d& u, const Vector2d& v) { return u.x() * v.y() - u.y() * v.x(); };
  for (size_t i = 0; i < a.size(); ++i)
    for (size_t j = 0; j < b.size(); ++j) {
      const Vector2d &p1 = a[i], &p2 = a[(i + 1) % a.size()];
      const Vector2d &q1 = b[j], &q2 = b[(j + 1) % b.size()];
      const double d1 = cross(p2 - p1, q1 - p1), d2 = cross(p2 - p1, q2 - p1);
      const double d3 = cross(q2 - q1, p1 - q1), d4 = cross(q2 - q1, p2 - q1);
      constexpr double kEps = 1e-9;
      if (((d1 > kEps && d2 < -kEps) || (d1 < -kEps && d2 > kEps)) &&
          ((d3 > kEps && d4 < -kEps) || (d3 < -kEps && d4 > kEps)))
        return true;
    }
  for (const auto& p : a)
    if (PointInPolygon(b, p) && DistanceToPolygonBoundary(b, p) > 1e-6) return true;
  for (const auto& p : b)
    if (PointInPolygon(a, p) && DistanceToPolygonBoundary(a, p) > 1e-6) return true;
  return false;
}

Eigen::AlignedBox2d Box(const std::vector<Vector2d>& poly) {
  Eigen::AlignedBox2d b;
  for (const auto& p : poly) b.extend(p);
  return b;
}

TEST(GenerateWorldTest, DeterministicPerSeedAndDifferentAcrossSeeds) {
  WorldOptions opt;
  opt.seed = 5;
  opt.slot_rows = 2;
  opt.slots_per_row = 10;
  auto a = GenerateWorld(opt), b = GenerateWorld(opt);
  opt.seed = 6;
  auto c = GenerateWorld(opt);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  ASSERT_EQ(a->markings.size(), b->markings.size());
  for (size_t i = 0; i < a->markings.size(); ++i) {
    ASSERT_EQ(a->markings[i].polygon.size(), b->markings[i].polygon.size());
    for (size_t k = 0; k < a->markings[i].polygon.size(); ++k)
      EXPECT_EQ(a->markings[i].polygon[k], b->markings[i].polygon[k]);
  }
  ASSERT_EQ(a->occluders.size(), b->occluders.size());
  EXPECT_EQ(cv::norm(a->albedo, b->albedo, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a->labels, b->labels, cv::NORM_INF), 0.0);
  // Another seed changes the geometry (bounds depend on seeded slot and aisle sizes).
  EXPECT_NE(a->bounds.max(), c->bounds.max());
  EXPECT_NE(a->albedo.size(), c->albedo.size());
}

TEST(GenerateWorldTest, MarkingsNeverOverlapOccludersOrEachOther) {
  for (uint64_t seed : {1u, 2u, 3u, 4u}) {
    for (bool indoor : {false, true}) {
      WorldOptions opt = VectorOnly(seed, indoor);
      opt.car_density = 1.0;
      opt.slot_rows = 3;
      opt.slots_per_row = 12;
      auto w = GenerateWorld(opt);
      ASSERT_TRUE(w.ok()) << w.status();
      int cars = 0, pillars = 0;
      std::vector<Eigen::AlignedBox2d> boxes;
      for (const auto& m : w->markings) boxes.push_back(Box(m.polygon));
      for (const auto& o : w->occluders) {
        (o.kind == Occluder::Kind::kCar ? cars : pillars)++;
        const auto fp = OccluderFootprint(o);
        const auto fb = Box(fp);
        for (size_t k = 0; k < w->markings.size(); ++k) {
          if (!fb.intersects(boxes[k])) continue;
          EXPECT_FALSE(PolygonsIntersect(fp, w->markings[k].polygon))
              << "seed " << seed << " indoor " << indoor << " marking " << w->markings[k].id
              << " " << MarkingTypeName(w->markings[k].type);
        }
        // Occluders stand clear of every aisle's drivable corridor (centre +- 2.9 m).
        for (const auto& aisle : w->aisles) {
          const Vector2d a = aisle.front(), b = aisle.back();
          for (const auto& p : fp) {
            const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
            EXPECT_GT((a + t * (b - a) - p).norm(), 2.9) << "occluder in an aisle";
          }
        }
      }
      EXPECT_GT(cars, 20);
      if (indoor) EXPECT_GT(pillars, 0); else EXPECT_EQ(pillars, 0);
      for (size_t i = 0; i < w->markings.size(); ++i)
        for (size_t j = i + 1; j < w->markings.size(); ++j) {
          if (!boxes[i].intersects(boxes[j])) continue;
          EXPECT_FALSE(InteriorsOverlap(w->markings[i].polygon, w->markings[j].polygon))
              << "seed " << seed << " markings " << w->markings[i].id << " ("
              << MarkingTypeName(w->markings[i].type) << ") and " << w->markings[j].id << " ("
              << MarkingTypeName(w->markings[j].type) << ")";
        }
    }
  }
}

TEST(GenerateWorldTest, HasTheMarkingVarietyOfAParkingLot) {
  std::map<MarkingType, int> count;
  std::map<Label, int> colours;
  int polygons = 0;
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    auto w = GenerateWorld(VectorOnly(seed));
    ASSERT_TRUE(w.ok());
    for (const auto& m : w->markings) {
      ++count[m.type];
      ++colours[m.colour];
      EXPECT_GT(SignedArea(m.polygon), 0.0) << "polygons are counter-clockwise";
      ++polygons;
      // Paint is 10-20 cm wide: the thinnest extent of every stripe-like marking.
      if (m.type == MarkingType::kLaneDashed || m.type == MarkingType::kLaneSolid) {
        std::vector<cv::Point2f> pts;
        for (const auto& p : m.polygon) pts.emplace_back(p.x(), p.y());
        const cv::RotatedRect r = cv::minAreaRect(pts);
        const double thin = std::min(r.size.width, r.size.height);
        EXPECT_GE(thin, 0.099);
        EXPECT_LE(thin, 0.201);
      }
    }
  }
  for (MarkingType t : {MarkingType::kSlotLine, MarkingType::kLaneSolid, MarkingType::kLaneDashed,
                        MarkingType::kStopLine, MarkingType::kArrow, MarkingType::kCrosswalk,
                        MarkingType::kSymbol})
    EXPECT_GT(count[t], 0) << MarkingTypeName(t);
  EXPECT_GT(colours[Label::kWhitePaint], 0);
  EXPECT_GT(colours[Label::kYellowPaint], 0);
}

TEST(GenerateWorldTest, ArrowPolygonsAreRealArrows) {
  for (ArrowShape s : {ArrowShape::kStraight, ArrowShape::kLeft, ArrowShape::kRight,
                       ArrowShape::kUTurn, ArrowShape::kStraightLeft,
                       ArrowShape::kStraightRight}) {
    auto poly = ArrowPolygon(s, 0.15);
    ASSERT_GE(poly.size(), 7u);
    const double area = std::abs(SignedArea(poly));
    EXPECT_GT(area, 0.3);
    EXPECT_LT(area, 1.5);
    // Simple polygon: no two non-adjacent edges touch.
    for (size_t i = 0; i < poly.size(); ++i)
      for (size_t j = i + 2; j < poly.size(); ++j) {
        if (i == 0 && j + 1 == poly.size()) continue;
        std::vector<Vector2d> e1 = {poly[i], poly[(i + 1) % poly.size()], poly[i]};
        std::vector<Vector2d> e2 = {poly[j], poly[(j + 1) % poly.size()], poly[j]};
        EXPECT_FALSE(PolygonsIntersect(e1, e2)) << static_cast<int>(s) << " " << i << " " << j;
      }
    // Lateral reach stays within a lane (|y| <= 1.0 m).
    for (const auto& p : poly) EXPECT_LE(std::abs(p.y()), 1.0);
  }
}

int CountComponents(const std::vector<std::vector<Vector2d>>& aisles) {
  std::vector<Vector2d> nodes;
  std::vector<int> parent;
  auto node = [&](const Vector2d& p) {
    for (size_t i = 0; i < nodes.size(); ++i)
      if ((nodes[i] - p).norm() < 1.0) return static_cast<int>(i);
    nodes.push_back(p);
    parent.push_back(static_cast<int>(parent.size()));
    return static_cast<int>(nodes.size() - 1);
  };
  std::function<int(int)> find = [&](int i) { return parent[i] == i ? i : parent[i] = find(parent[i]); };
  for (const auto& a : aisles) {
    const int u = node(a.front()), v = node(a.back());
    parent[find(u)] = find(v);
  }
  int roots = 0;
  for (size_t i = 0; i < parent.size(); ++i) roots += find(static_cast<int>(i)) == static_cast<int>(i);
  return roots;
}

TEST(GenerateWorldTest, SizesFromOneAisleToHectares) {
  WorldOptions small = VectorOnly(3);
  small.slot_rows = 1;
  small.slots_per_row = 6;
  auto s = GenerateWorld(small);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(CountComponents(s->aisles), 1);
  EXPECT_GE(s->aisles.size(), 4u);  // a ring: two aisles and two ends
  EXPECT_LT(s->bounds.volume(), 800.0);

  WorldOptions big = VectorOnly(4);
  big.slot_rows = 14;
  big.slots_per_row = 90;
  auto b = GenerateWorld(big);
  ASSERT_TRUE(b.ok());
  EXPECT_GT(b->bounds.volume(), 25000.0);  // > 2.5 ha
  EXPECT_EQ(CountComponents(b->aisles), 1);
  EXPECT_GT(b->markings.size(), 1500u);
}

TEST(GenerateWorldTest, RejectsBadOptions) {
  WorldOptions o;
  o.slot_rows = 0;
  EXPECT_EQ(GenerateWorld(o).status().code(), absl::StatusCode::kInvalidArgument);
  o = WorldOptions();
  o.car_density = 1.5;
  EXPECT_EQ(GenerateWorld(o).status().code(), absl::StatusCode::kInvalidArgument);
  o = WorldOptions();
  o.slots_per_row = 100000;
  EXPECT_EQ(GenerateWorld(o).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace lessmap::sim
