// Step 1 of the merge: register an uploaded keyframe to the published map around it with the
// project's one registration engine (common/registration/point_to_line.h), so vehicle drift
// does not smear the map. The correction is accepted only when registration converged, the
// correction is small and the overlap ratio (eq. (7)) after it passes its threshold.
// Thread safety: pure function.
#pragma once

#include <vector>

#include "common/geometry/features.h"
#include "common/geometry/se2.h"
#include "common/map/keyframe.h"
#include "server/merge/merge_engine.h"

namespace lessmap::server {

struct KeyframeRegistration {
  SE2 world_from_keyframe;  // refined pose (the uploaded one when not applied)
  bool applied = false;
  double overlap = 0.0;
};

// `map_lines_world`: published map lines near the keyframe, world frame W.
KeyframeRegistration RegisterKeyframeToMap(const MapKeyframe& keyframe,
                                           const std::vector<LineFeature>& map_lines_world,
                                           const MergeOptions& options);

}  // namespace lessmap::server
