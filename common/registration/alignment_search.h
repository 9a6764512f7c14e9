// Global alignment search: when the initial guess may be metres and degrees off (a coarse
// localization hint, a loop closure after drift), registration alone does not converge.
// A grid over position and yaw around the hint is scored cheaply (the fraction of a point
// subsample that associates with an agreeing normal), the best candidates are refined by the
// registration engine, and the refined pose with the highest overlap ratio (eq. (7)-(8))
// wins. Used by localization start-up and loop closure.
#pragma once

#include <optional>
#include <vector>

#include "common/geometry/features.h"
#include "common/geometry/se2.h"
#include "common/registration/overlap.h"
#include "common/registration/point_to_line.h"

namespace lessmap {

struct AlignmentSearchOptions {
  double radius_m = 4.0;
  double step_m = 0.4;
  double yaw_range_rad = 0.25;
  double yaw_step_rad = 0.025;
  int score_points = 250;
  int refine = 8;
  double min_overlap = 0.6;
  double distinct_m = 0.6;  // refined poses farther apart than this are different answers
  // The hint as a measurement: when `hint_sigma_m` > 0 the winner maximizes overlap times
  // exp(-d^2 / (2 sigma^2)), d its distance from the hint, instead of the overlap alone, and
  // the coarse candidates handed to refinement are at least `distinct_m` apart (non-maximum
  // suppression), so a place near the hint is refined even when a far one scores higher.
  // Where the map is still sparse (a short first visit's first metres are tentative) the
  // true place can overlap less than a place metres ahead.
  double hint_sigma_m = 0.0;
  // The hint's heading as a measurement as well: the weight also has exp(-dyaw^2 / (2
  // sigma^2)), dyaw the pose's heading from the hint's (0 = heading not weighed). Where a
  // repaint moved the markings at the start, the stale map can overlap a pose 2.5 m along a
  // slot row and 5.7 deg from the hint's heading better than the true place 2 deg from it.
  double hint_yaw_sigma_rad = 0.0;
};

// The hint's weight of a pose under `o`: exp(-d^2 / (2 hint_sigma_m^2)) with d the distance
// from the hint, times exp(-dyaw^2 / (2 hint_yaw_sigma_rad^2)); a sigma of 0 leaves its
// factor out (both 0: 1).
double HintWeight(const SE2& pose, const SE2& hint, const AlignmentSearchOptions& o);

struct AlignmentSearchResult {
  RegistrationResult registration;
  double overlap = 0.0;
  double score = 0.0;  // coarse score of the winning candidate
  // Best overlap among refined candidates that converged more than `distinct_m` away from the
  // winner: close to `overlap` means the scene repeats (a row of identical slots) and the
  // winner is a guess.
  double runner_up_overlap = 0.0;
  // The same on the coarse grid, which covers the whole window: the best score of a grid
  // pose more than `distinct_m` from the winner, and the best score within it.
  double runner_up_score = 0.0;
  double winner_score = 0.0;

  // Another refined place overlaps at least `ratio` as well as the winner.
  bool Ambiguous(double ratio) const { return runner_up_overlap >= ratio * overlap; }
};

// `source_points`/`source_lines` in the source frame; `target` and `overlap_index` hold the
// same target lines. Returns nullopt when no refined candidate reaches `min_overlap`.
std::optional<AlignmentSearchResult> SearchAlignment(const std::vector<ContourPoint>& source_points,
                                                     const std::vector<LineFeature>& source_lines,
                                                     const RegistrationTarget& target,
                                                     const OverlapIndex& overlap_index,
                                                     const SE2& hint_target_from_source,
                                                     const AlignmentSearchOptions& options,
                                                     const RegistrationOptions& registration);

}  // namespace lessmap
