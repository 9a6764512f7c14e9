// The ground-truth world as GeoJSON (world.geojson in a data set), in W metres.
//
// Schema (every feature has properties.kind):
//   marking:  Polygon, outer ring counter-clockwise, properties
//             {"kind":"marking","id":int,"type":MarkingTypeName,"colour":"white"|"yellow",
//              "wear":float}
//   occluder: Polygon (the footprint), {"kind":"occluder","occluder":"car"|"pillar",
//             "height_m":h, "yaw_rad":yaw, "colour_bgr":[b,g,r]}
//   aisle:    LineString, {"kind":"aisle"}
//   bounds:   Polygon (the ground rectangle), {"kind":"bounds","name":s,"indoor":bool,
//             "raster_mpp":m,"raster_seed":n,"stain_density_per_100m2":d}
// Readers should select features by kind and ignore kinds they do not know.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "common/io/geojson.h"
#include "tests/sim/world.h"

namespace lessmap::sim {

std::vector<GeoFeature> WorldToGeoJson(const World& world);

// The reverse; the raster is not built (call RasterizeWorld). Without a bounds feature the
// bounds are the extent of all geometry plus 2 m. Errors: InvalidArgument naming the
// feature index and the field that is wrong.
absl::StatusOr<World> WorldFromGeoJson(const std::vector<GeoFeature>& features);

}  // namespace lessmap::sim
