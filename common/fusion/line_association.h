// The one association test for line features (DESIGN.md section 8): decides whether two
// lines, expressed in the same frame, are observations of the same marking edge. Used by
// keyframe batching, the overlap ratio of eq. (7)-(8), loop-closure acceptance,
// localization validity and the server's merge.
#pragma once

#include "common/geometry/features.h"

namespace lessmap {

struct AssociationOptions {
  // Contour normals must agree: the two edges of one paint stripe face opposite ways.
  double max_normal_angle_rad = 0.35;      // ~20 deg
  // Line directions (unsigned) must agree.
  double max_direction_angle_rad = 0.175;  // ~10 deg
  // Perpendicular distance of each line's midpoint from the other line.
  double max_perpendicular_m = 0.10;
  // Along-line overlap as a fraction of the shorter line, after projecting onto the longer.
  double min_along_overlap = 0.3;
};

struct AssociationScore {
  bool match = false;
  double normal_angle_rad = 0.0;
  double perpendicular_m = 0.0;   // mean of both midpoints' distances
  double along_overlap = 0.0;     // fraction of the shorter line
};

// Scores `a` against `b` with the gates of `options`; `match` is true when all pass.
AssociationScore ScoreAssociation(const LineFeature& a, const LineFeature& b,
                                  const AssociationOptions& options = {});
inline bool CanMerge(const LineFeature& a, const LineFeature& b,
                     const AssociationOptions& options = {}) {
  return ScoreAssociation(a, b, options).match;
}

}  // namespace lessmap
