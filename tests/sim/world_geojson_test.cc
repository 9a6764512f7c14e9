#include "tests/sim/world_geojson.h"

#include <gtest/gtest.h>

#include "common/geometry/se2.h"
#include "tests/sim/world_gen.h"

namespace lessmap::sim {
namespace {

TEST(WorldGeoJsonTest, RoundTripsThroughTextWithTheSchema) {
  WorldOptions o;
  o.seed = 9;
  o.indoor = true;
  o.rasterize = false;
  auto w = GenerateWorld(o);
  ASSERT_TRUE(w.ok());
  w->markings[3].wear = 0.4f;
  const auto features = WorldToGeoJson(*w);
  int markings = 0, occluders = 0, aisles = 0, bounds = 0;
  for (const auto& f : features) {
    const std::string kind = f.properties.at("kind");
    if (kind == "marking") {
      ++markings;
      EXPECT_EQ(f.type, GeoFeature::Type::kPolygon);
      EXPECT_GT(SignedArea(f.rings[0]), 0.0);
      EXPECT_TRUE(f.properties.at("id").is_number_integer());
      const std::string colour = f.properties.at("colour");
      EXPECT_TRUE(colour == "white" || colour == "yellow");
      MarkingType t;
      EXPECT_TRUE(MarkingTypeFromName(f.properties.at("type"), &t));
      EXPECT_TRUE(f.properties.at("wear").is_number());
    } else if (kind == "occluder") {
      ++occluders;
      const std::string which = f.properties.at("occluder");
      EXPECT_TRUE(which == "car" || which == "pillar");
      EXPECT_GT(f.properties.at("height_m").get<double>(), 1.0);
    } else if (kind == "aisle") {
      ++aisles;
      EXPECT_EQ(f.type, GeoFeature::Type::kLineString);
    } else if (kind == "bounds") {
      ++bounds;
    }
  }
  EXPECT_EQ(markings, static_cast<int>(w->markings.size()));
  EXPECT_EQ(occluders, static_cast<int>(w->occluders.size()));
  EXPECT_EQ(aisles, static_cast<int>(w->aisles.size()));
  EXPECT_EQ(bounds, 1);

  auto parsed = ParseGeoJson(SerializeGeoJson(features));
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  auto back = WorldFromGeoJson(*parsed);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_TRUE(back->indoor);
  EXPECT_EQ(back->name, w->name);
  EXPECT_TRUE(back->bounds.isApprox(w->bounds, 1e-4));
  ASSERT_EQ(back->markings.size(), w->markings.size());
  for (size_t i = 0; i < w->markings.size(); ++i) {
    const auto &a = w->markings[i], &b = back->markings[i];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.type, b.type);
    EXPECT_EQ(a.colour, b.colour);
    EXPECT_NEAR(a.wear, b.wear, 1e-3);
    ASSERT_EQ(a.polygon.size(), b.polygon.size());
    for (size_t k = 0; k < a.polygon.size(); ++k)
      EXPECT_LT((a.polygon[k] - b.polygon[k]).norm(), 2e-4);  // 0.1 mm file precision
  }
  ASSERT_EQ(back->occluders.size(), w->occluders.size());
  for (size_t i = 0; i < w->occluders.size(); ++i) {
    const auto &a = w->occluders[i], &b = back->occluders[i];
    EXPECT_EQ(a.kind, b.kind);
    EXPECT_LT((a.center - b.center).norm(), 1e-3);
    EXPECT_NEAR(NormalizeAngle(a.yaw - b.yaw), 0.0, 1e-3);
    EXPECT_LT((a.half_extent - b.half_extent).norm(), 1e-3);
    EXPECT_NEAR(a.height, b.height, 1e-9);
    EXPECT_EQ(a.colour_bgr, b.colour_bgr);
  }
  EXPECT_EQ(back->aisles.size(), w->aisles.size());
}

TEST(WorldGeoJsonTest, RejectsMalformedFeatures) {
  GeoFeature f;
  f.type = GeoFeature::Type::kPolygon;
  f.rings = {{{0, 0}, {1, 0}, {1, 1}}};
  f.properties = {{"kind", "marking"}, {"id", 1}, {"type", "zebra"}, {"colour", "white"}};
  auto r = WorldFromGeoJson({f});
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("feature 0"), std::string::npos);
  f.properties["type"] = "arrow";
  f.properties["colour"] = "red";
  EXPECT_EQ(WorldFromGeoJson({f}).status().code(), absl::StatusCode::kInvalidArgument);
  f.properties["colour"] = "yellow";
  auto ok = WorldFromGeoJson({f});
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok->markings[0].colour, Label::kYellowPaint);
  EXPECT_TRUE(ok->bounds.contains(Eigen::Vector2d(-1.5, -1.5)));  // extent plus 2 m
  GeoFeature nokind = f;
  nokind.properties = nlohmann::json::object();
  EXPECT_EQ(WorldFromGeoJson({nokind}).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace lessmap::sim
