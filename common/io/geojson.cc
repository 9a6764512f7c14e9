#include "common/io/geojson.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace lessmap {
namespace {

using nlohmann::json;

json PointJson(const Eigen::Vector2d& p) {
  // Millimetre precision is plenty for ground markings and keeps files small.
  return json::array({std::round(p.x() * 1e4) / 1e4, std::round(p.y() * 1e4) / 1e4});
}

absl::StatusOr<Eigen::Vector2d> ParsePoint(const json& j) {
  if (!j.is_array() || j.size() < 2 || !j[0].is_number() || !j[1].is_number())
    return absl::InvalidArgumentError("GeoJSON: a position must be [x, y]");
  Eigen::Vector2d p(j[0].get<double>(), j[1].get<double>());
  if (!p.allFinite()) return absl::InvalidArgumentError("GeoJSON: non-finite coordinate");
  return p;
}

absl::StatusOr<std::vector<Eigen::Vector2d>> ParseRing(const json& j) {
  if (!j.is_array()) return absl::InvalidArgumentError("GeoJSON: expected a coordinate list");
  std::vector<Eigen::Vector2d> ring;
  for (const auto& pj : j) {
    auto p = ParsePoint(pj);
    if (!p.ok()) return p.status();
    ring.push_back(*p);
  }
  return ring;
}

}  // namespace

absl::StatusOr<std::vector<GeoFeature>> ParseGeoJson(const std::string& text) {
  json root = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) return absl::InvalidArgumentError("GeoJSON: not valid JSON");
  if (!root.is_object() || root.value("type", "") != "FeatureCollection" ||
      !root.contains("features") || !root["features"].is_array())
    return absl::InvalidArgumentError("GeoJSON: expected a FeatureCollection with 'features'");
  std::vector<GeoFeature> out;
  for (const auto& fj : root["features"]) {
    if (!fj.is_object() || !fj.contains("geometry") || !fj["geometry"].is_object())
      return absl::InvalidArgumentError("GeoJSON: feature without geometry");
    const json& g = fj["geometry"];
    const std::string type = g.value("type", "");
    if (!g.contains("coordinates"))
      return absl::InvalidArgumentError("GeoJSON: geometry without coordinates");
    const json& c = g["coordinates"];
    GeoFeature f;
    if (type == "Point") {
      f.type = GeoFeature::Type::kPoint;
      auto p = ParsePoint(c);
      if (!p.ok()) return p.status();
      f.rings.push_back({*p});
    } else if (type == "LineString") {
      f.type = GeoFeature::Type::kLineString;
      auto r = ParseRing(c);
      if (!r.ok()) return r.status();
      f.rings.push_back(*r);
    } else if (type == "Polygon") {
      f.type = GeoFeature::Type::kPolygon;
      if (!c.is_array()) return absl::InvalidArgumentError("GeoJSON: polygon needs rings");
      for (const auto& rj : c) {
        auto r = ParseRing(rj);
        if (!r.ok()) return r.status();
        f.rings.push_back(*r);
      }
    } else {
      return absl::InvalidArgumentError(absl::StrCat("GeoJSON: unsupported geometry '", type, "'"));
    }
    if (fj.contains("properties") && fj["properties"].is_object()) f.properties = fj["properties"];
    out.push_back(std::move(f));
  }
  return out;
}

std::string SerializeGeoJson(const std::vector<GeoFeature>& features) {
  json fc = {{"type", "FeatureCollection"}, {"features", json::array()}};
  for (const auto& f : features) {
    json g;
    if (f.type == GeoFeature::Type::kPoint) {
      g = {{"type", "Point"},
           {"coordinates", f.rings.empty() || f.rings[0].empty() ? json::array()
                                                                   : PointJson(f.rings[0][0])}};
    } else if (f.type == GeoFeature::Type::kLineString) {
      json coords = json::array();
      if (!f.rings.empty())
        for (const auto& p : f.rings[0]) coords.push_back(PointJson(p));
      g = {{"type", "LineString"}, {"coordinates", coords}};
    } else {
      json rings = json::array();
      for (const auto& r : f.rings) {
        json coords = json::array();
        for (const auto& p : r) coords.push_back(PointJson(p));
        if (!r.empty() && (r.front() - r.back()).norm() > 1e-12) coords.push_back(PointJson(r.front()));
        rings.push_back(coords);
      }
      g = {{"type", "Polygon"}, {"coordinates", rings}};
    }
    fc["features"].push_back({{"type", "Feature"}, {"geometry", g}, {"properties", f.properties}});
  }
  return fc.dump();
}

absl::StatusOr<std::vector<GeoFeature>> ReadGeoJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open GeoJSON ", path));
  std::stringstream ss;
  ss << in.rdbuf();
  auto r = ParseGeoJson(ss.str());
  if (!r.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", r.status().message()));
  return r;
}

absl::Status WriteGeoJson(const std::vector<GeoFeature>& features, const std::string& path) {
  std::ofstream out(path);
  if (!out) return absl::PermissionDeniedError(absl::StrCat("cannot write ", path));
  out << SerializeGeoJson(features) << "\n";
  out.close();
  if (!out) return absl::DataLossError(absl::StrCat("failed writing ", path));
  return absl::OkStatus();
}

}  // namespace lessmap
