#include "tests/sim/variants.h"

#include <map>
#include <set>

#include <gtest/gtest.h>

#include "tests/sim/world_gen.h"

namespace lessmap::sim {
namespace {

using Eigen::Vector2d;

World Base(bool raster) {
  WorldOptions o;
  o.seed = 21;
  o.slot_rows = 2;
  o.slots_per_row = 10;
  o.rasterize = raster;
  auto w = GenerateWorld(o);
  EXPECT_TRUE(w.ok());
  return *w;
}

std::map<int32_t, const Marking*> ById(const World& w) {
  std::map<int32_t, const Marking*> m;
  for (const auto& k : w.markings) m[k.id] = &k;
  return m;
}

bool SameMarking(const Marking& a, const Marking& b) {
  if (a.type != b.type || a.colour != b.colour || a.wear != b.wear ||
      a.polygon.size() != b.polygon.size())
    return false;
  for (size_t i = 0; i < a.polygon.size(); ++i)
    if (a.polygon[i] != b.polygon[i]) return false;
  return true;
}

Vector2d Centroid(const std::vector<Vector2d>& p) {
  Vector2d c = Vector2d::Zero();
  for (const auto& q : p) c += q / p.size();
  return c;
}

TEST(VariantTest, ParsesNames) {
  for (Variant v : {Variant::kNone, Variant::kRemoved, Variant::kAdded, Variant::kMoved,
                    Variant::kWorn, Variant::kDirt}) {
    auto p = ParseVariant(VariantName(v));
    ASSERT_TRUE(p.ok());
    EXPECT_EQ(*p, v);
  }
  auto bad = ParseVariant("repainted");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("removed"), std::string::npos);
}

TEST(VariantTest, RemovedDropsAFractionAndKeepsTheRest) {
  const World base = Base(true);
  auto w = ApplyVariant(base, Variant::kRemoved, 3, 0.2);
  ASSERT_TRUE(w.ok());
  const size_t k = static_cast<size_t>(std::lround(0.2 * base.markings.size()));
  EXPECT_EQ(w->markings.size(), base.markings.size() - k);
  const auto before = ById(base);
  for (const auto& m : w->markings) {
    ASSERT_TRUE(before.count(m.id));
    EXPECT_TRUE(SameMarking(m, *before.at(m.id)));
  }
  // Re-rasterized: fewer paint pixels, same ground texture elsewhere.
  EXPECT_LT(cv::countNonZero(w->labels != 1), cv::countNonZero(base.labels != 1));
  EXPECT_EQ(w->raster_seed, base.raster_seed);
}

TEST(VariantTest, AddedPaintsFreeGroundWithFreshIds) {
  const World base = Base(false);
  auto w = ApplyVariant(base, Variant::kAdded, 4, 0.15);
  ASSERT_TRUE(w.ok()) << w.status();
  const size_t k = static_cast<size_t>(std::lround(0.15 * base.markings.size()));
  ASSERT_EQ(w->markings.size(), base.markings.size() + k);
  int32_t max_id = 0;
  for (const auto& m : base.markings) max_id = std::max(max_id, m.id);
  std::set<int32_t> ids;
  for (size_t i = base.markings.size(); i < w->markings.size(); ++i) {
    const auto& m = w->markings[i];
    EXPECT_GT(m.id, max_id);
    EXPECT_TRUE(ids.insert(m.id).second);
    EXPECT_TRUE(m.type == MarkingType::kSlotLine || m.type == MarkingType::kArrow);
    for (const auto& old : base.markings) EXPECT_FALSE(PolygonsIntersect(m.polygon, old.polygon));
    for (const auto& o : base.occluders)
      EXPECT_FALSE(PolygonsIntersect(m.polygon, OccluderFootprint(o)));
  }
  for (size_t i = 0; i < base.markings.size(); ++i)
    EXPECT_TRUE(SameMarking(w->markings[i], base.markings[i]));
  EXPECT_TRUE(w->albedo.empty());  // base had no raster
}

TEST(VariantTest, MovedShiftsSomeMarkings) {
  const World base = Base(false);
  auto w = ApplyVariant(base, Variant::kMoved, 5, 0.15);
  ASSERT_TRUE(w.ok()) << w.status();
  ASSERT_EQ(w->markings.size(), base.markings.size());
  int32_t max_id = 0;
  for (const auto& m : base.markings) max_id = std::max(max_id, m.id);
  int moved = 0;
  for (size_t i = 0; i < base.markings.size(); ++i) {
    const auto &a = base.markings[i], &b = w->markings[i];
    if (b.id == a.id) {
      EXPECT_TRUE(SameMarking(a, b));
      continue;
    }
    ++moved;
    EXPECT_GT(b.id, max_id);
    const double d = (Centroid(b.polygon) - Centroid(a.polygon)).norm();
    EXPECT_GE(d, 0.3 - 1e-9);
    EXPECT_LE(d, 1.0 + 1e-9);
  }
  EXPECT_GT(moved, 0);
  EXPECT_LE(moved, static_cast<int>(std::lround(0.15 * base.markings.size())));
}

TEST(VariantTest, WornErasesPaintAndDirtOnlyDarkens) {
  const World base = Base(true);
  auto worn = ApplyVariant(base, Variant::kWorn, 6, 0.3);
  ASSERT_TRUE(worn.ok());
  int changed = 0;
  for (size_t i = 0; i < base.markings.size(); ++i) {
    EXPECT_EQ(worn->markings[i].id, base.markings[i].id);
    if (worn->markings[i].wear != base.markings[i].wear) {
      ++changed;
      EXPECT_GE(worn->markings[i].wear, 0.3f);
      EXPECT_LE(worn->markings[i].wear, 0.8f);
    }
  }
  EXPECT_EQ(changed, static_cast<int>(std::lround(0.3 * base.markings.size())));
  EXPECT_LT(cv::countNonZero(worn->labels != 1), 0.9 * cv::countNonZero(base.labels != 1));

  auto dirt = ApplyVariant(base, Variant::kDirt, 7);
  ASSERT_TRUE(dirt.ok());
  ASSERT_EQ(dirt->markings.size(), base.markings.size());
  for (size_t i = 0; i < base.markings.size(); ++i)
    EXPECT_TRUE(SameMarking(dirt->markings[i], base.markings[i]));
  EXPECT_EQ(cv::norm(dirt->labels, base.labels, cv::NORM_INF), 0.0);
  cv::Mat darker;
  cv::compare(dirt->albedo, base.albedo, darker, cv::CMP_LT);
  EXPECT_GT(cv::countNonZero(darker.reshape(1)), 10000);
  cv::Mat brighter;
  cv::compare(dirt->albedo, base.albedo, brighter, cv::CMP_GT);
  EXPECT_EQ(cv::countNonZero(brighter.reshape(1)), 0);
}

TEST(VariantTest, RejectsBadFraction) {
  const World base = Base(false);
  EXPECT_EQ(ApplyVariant(base, Variant::kRemoved, 1, 0.0).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ApplyVariant(base, Variant::kRemoved, 1, 1.5).status().code(),
            absl::StatusCode::kInvalidArgument);
  World empty;
  empty.bounds = Eigen::AlignedBox2d(Vector2d(0, 0), Vector2d(5, 5));
  EXPECT_EQ(ApplyVariant(empty, Variant::kWorn, 1).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace lessmap::sim
