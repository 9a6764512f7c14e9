// GeoJSON FeatureCollections in a site's local metric frame (x east, y north, metres), as
// GIS tools read them. Used for ground truth worlds, maps and extracted lines.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"

namespace lessmap {

struct GeoFeature {
  enum class Type { kPoint, kLineString, kPolygon };
  Type type = Type::kLineString;
  // Point: one ring with one point; LineString: one ring; Polygon: outer ring then holes
  // (rings stored closed or open; written closed as GeoJSON requires).
  std::vector<std::vector<Eigen::Vector2d>> rings;
  nlohmann::json properties = nlohmann::json::object();
};

absl::StatusOr<std::vector<GeoFeature>> ReadGeoJson(const std::string& path);
absl::Status WriteGeoJson(const std::vector<GeoFeature>& features, const std::string& path);
// In-memory forms (used by the server's export and by tests).
absl::StatusOr<std::vector<GeoFeature>> ParseGeoJson(const std::string& text);
std::string SerializeGeoJson(const std::vector<GeoFeature>& features);

}  // namespace lessmap
