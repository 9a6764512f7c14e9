#include "tests/sim/world_geojson.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace lessmap::sim {
namespace {

using nlohmann::json;

std::vector<Eigen::Vector2d> OpenRing(std::vector<Eigen::Vector2d> ring) {
  if (ring.size() > 1 && (ring.front() - ring.back()).norm() < 1e-9) ring.pop_back();
  return ring;
}

absl::Status Bad(size_t i, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("world GeoJSON feature ", i, ": ", what));
}

}  // namespace

std::vector<GeoFeature> WorldToGeoJson(const World& w) {
  std::vector<GeoFeature> out;
  if (!w.bounds.isEmpty()) {
    GeoFeature f;
    f.type = GeoFeature::Type::kPolygon;
    const auto& lo = w.bounds.min();
    const auto& hi = w.bounds.max();
    f.rings.push_back({lo, {hi.x(), lo.y()}, hi, {lo.x(), hi.y()}});
    f.properties = {{"kind", "bounds"},
                    {"name", w.name},
                    {"indoor", w.indoor},
                    {"raster_mpp", w.raster_mpp},
                    {"raster_seed", w.raster_seed},
                    {"stain_density_per_100m2", w.stain_density_per_100m2}};
    out.push_back(std::move(f));
  }
  for (const auto& m : w.markings) {
    GeoFeature f;
    f.type = GeoFeature::Type::kPolygon;
    std::vector<Eigen::Vector2d> ring = m.polygon;
    MakeCounterClockwise(&ring);
    f.rings.push_back(std::move(ring));
    f.properties = {{"kind", "marking"},
                    {"id", m.id},
                    {"type", MarkingTypeName(m.type)},
                    {"colour", m.colour == Label::kYellowPaint ? "yellow" : "white"},
                    {"wear", std::round(m.wear * 1000.0) / 1000.0}};
    out.push_back(std::move(f));
  }
  for (const auto& o : w.occluders) {
    GeoFeature f;
    f.type = GeoFeature::Type::kPolygon;
    f.rings.push_back(OccluderFootprint(o));
    f.properties = {{"kind", "occluder"},
                    {"occluder", o.kind == Occluder::Kind::kCar ? "car" : "pillar"},
                    {"height_m", o.height},
                    {"yaw_rad", o.yaw},
                    {"colour_bgr", {o.colour_bgr[0], o.colour_bgr[1], o.colour_bgr[2]}}};
    out.push_back(std::move(f));
  }
  for (const auto& a : w.aisles) {
    GeoFeature f;
    f.type = GeoFeature::Type::kLineString;
    f.rings.push_back(a);
    f.properties = {{"kind", "aisle"}};
    out.push_back(std::move(f));
  }
  return out;
}

absl::StatusOr<World> WorldFromGeoJson(const std::vector<GeoFeature>& features) {
  World w;
  Eigen::AlignedBox2d extent;
  bool have_bounds = false;
  for (size_t i = 0; i < features.size(); ++i) {
    const GeoFeature& f = features[i];
    const json& p = f.properties;
    if (!p.is_object() || !p.contains("kind") || !p["kind"].is_string())
      return Bad(i, "properties.kind is missing");
    const std::string kind = p["kind"];
    for (const auto& ring : f.rings)
      for (const auto& q : ring) extent.extend(q);
    if (kind == "marking") {
      if (f.type != GeoFeature::Type::kPolygon || f.rings.empty())
        return Bad(i, "a marking must be a Polygon");
      Marking m;
      if (!p.contains("id") || !p["id"].is_number_integer()) return Bad(i, "marking id missing");
      m.id = p["id"].get<int32_t>();
      if (!p.contains("type") || !p["type"].is_string() ||
          !MarkingTypeFromName(p["type"].get<std::string>(), &m.type))
        return Bad(i, "unknown marking type");
      const std::string colour = p.value("colour", "");
      if (colour == "white") m.colour = Label::kWhitePaint;
      else if (colour == "yellow") m.colour = Label::kYellowPaint;
      else return Bad(i, "colour must be \"white\" or \"yellow\"");
      m.wear = p.contains("wear") && p["wear"].is_number() ? p["wear"].get<float>() : 0.f;
      if (!(m.wear >= 0.f && m.wear <= 1.f)) return Bad(i, "wear must be in [0, 1]");
      m.polygon = OpenRing(f.rings[0]);
      if (m.polygon.size() < 3) return Bad(i, "a marking polygon needs three corners");
      MakeCounterClockwise(&m.polygon);
      w.markings.push_back(std::move(m));
    } else if (kind == "occluder") {
      if (f.type != GeoFeature::Type::kPolygon || f.rings.empty())
        return Bad(i, "an occluder must be a Polygon");
      const auto ring = OpenRing(f.rings[0]);
      if (ring.size() != 4) return Bad(i, "an occluder footprint has four corners");
      Occluder o;
      const std::string type = p.value("occluder", "");
      if (type == "car") o.kind = Occluder::Kind::kCar;
      else if (type == "pillar") o.kind = Occluder::Kind::kPillar;
      else return Bad(i, "occluder must be \"car\" or \"pillar\"");
      if (!p.contains("height_m") || !p["height_m"].is_number() || !(p["height_m"] > 0.0))
        return Bad(i, "height_m must be a positive number");
      o.height = p["height_m"].get<double>();
      // Footprint corners are (+x,+y), (-x,+y), (-x,-y), (+x,-y) of the box frame.
      o.center = 0.25 * (ring[0] + ring[1] + ring[2] + ring[3]);
      const Eigen::Vector2d ax = ring[0] - ring[1], ay = ring[1] - ring[2];
      o.yaw = std::atan2(ax.y(), ax.x());
      o.half_extent = Eigen::Vector2d(ax.norm() / 2, ay.norm() / 2);
      if (p.contains("colour_bgr") && p["colour_bgr"].is_array() && p["colour_bgr"].size() == 3)
        for (int c = 0; c < 3; ++c) o.colour_bgr[c] = p["colour_bgr"][c].get<uint8_t>();
      w.occluders.push_back(o);
    } else if (kind == "aisle") {
      if (f.type != GeoFeature::Type::kLineString || f.rings.empty() || f.rings[0].size() < 2)
        return Bad(i, "an aisle must be a LineString of two or more points");
      w.aisles.push_back(f.rings[0]);
    } else if (kind == "bounds") {
      if (f.type != GeoFeature::Type::kPolygon || f.rings.empty())
        return Bad(i, "bounds must be a Polygon");
      w.bounds = Eigen::AlignedBox2d();
      for (const auto& q : f.rings[0]) w.bounds.extend(q);
      have_bounds = true;
      w.name = p.value("name", "");
      w.indoor = p.value("indoor", false);
      w.raster_mpp = p.value("raster_mpp", 0.02);
      w.raster_seed = p.value("raster_seed", uint64_t{0});
      w.stain_density_per_100m2 = p.value("stain_density_per_100m2", 1.5);
    }
    // Other kinds are someone else's annotations: ignored.
  }
  if (!have_bounds) {
    if (extent.isEmpty()) return absl::InvalidArgumentError("world GeoJSON has no geometry");
    w.bounds = Eigen::AlignedBox2d(extent.min() - Eigen::Vector2d(2, 2),
                                   extent.max() + Eigen::Vector2d(2, 2));
  }
  return w;
}

}  // namespace lessmap::sim
