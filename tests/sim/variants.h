// Change variants of a world for map-update work (DESIGN.md section 4): the same lot after
// repainting, damage or dirt. Markings that a variant does not change keep their ids;
// markings it creates (added, and moved ones, which are new paint elsewhere) get fresh ids
// above the base's largest.
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "tests/sim/world.h"

namespace lessmap::sim {

enum class Variant { kNone, kRemoved, kAdded, kMoved, kWorn, kDirt };

// Names "none", "removed", "added", "moved", "worn", "dirt"; anything else is
// InvalidArgument listing the valid names.
absl::StatusOr<Variant> ParseVariant(const std::string& name);
const char* VariantName(Variant v);

// `fraction` of the markings (at least one) is changed:
//   removed: dropped;  added: that many new slot lines and arrows on free ground, clear of
//   paint and occluders by 0.3 m;  moved: shifted 0.3-1 m (clear of other paint and
//   occluders);  worn: wear set to 0.3-0.8;  dirt: markings unchanged, four times the stains.
// The result is re-rasterized with the base's raster seed when the base has a raster, so
// ground texture and the stains of the base stay where they were.
// Errors: InvalidArgument for fraction outside (0, 1]; FailedPrecondition when the world has
// no markings to change (or, for added, no free ground).
absl::StatusOr<World> ApplyVariant(const World& base, Variant v, uint64_t seed,
                                   double fraction = 0.15);

}  // namespace lessmap::sim
