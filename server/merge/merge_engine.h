// The server's merge by confidence voting (DESIGN.md section 13, paper section III-E applied
// across vehicles). One upload = a list of keyframes; Merge() turns the current tiles around
// them into the next version's tiles:
//   1. register each keyframe to the published map where they overlap (vehicle drift),
//   2. associate its lines with map lines (the one test, CanMerge),
//   3. matched lines gain votes (log-odds) and move as a running mean of the uploads that
//      saw them (one sample per upload),
//   4. unmatched lines enter as tentative map lines,
//   5. negative evidence: map lines inside the observed-area mask that nothing matched lose
//      votes and are removed at a threshold (inside: half of the line, or 8 m of a long
//      one); lines outside the mask (under parked cars) keep their confidence,
//   (a keyframe whose pose is uncertain by its covariance and could not be registered votes
//   less and is no negative evidence),
//   6. tentative lines whose log-odds pass the publish threshold are published.
// Deterministic: the same uploads in the same order give the same map.
// Thread safety: MergeEngine is immutable; Merge() may run concurrently on different sites.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/fusion/line_association.h"
#include "common/map/keyframe.h"
#include "common/map/map_line.h"

namespace lessmap::server {

struct MergeOptions {
  // Association: the project-wide test (common/fusion/line_association.h).
  AssociationOptions association;

  // Votes. One upload adds at most `max_vote_log_odds` to a line, whatever its batch size,
  // so one vehicle cannot outvote the fleet; the total is clamped to `max_log_odds` so
  // negative evidence can always remove a line: with the defaults a fully confirmed line
  // (8) survives two passes that miss it and is gone after the third (8 - 3 * 3 < 0).
  double max_vote_log_odds = 3.0;
  double max_log_odds = 8.0;
  double publish_log_odds = 4.0;   // tentative -> served (needs two agreeing uploads)
  double miss_log_odds = 3.0;      // subtracted per upload that sees the place but not the line
  double remove_log_odds = 0.0;    // removed at or below (even odds: no longer a marking)
  // Geometry: a map line's position is the running mean of the uploads that matched it
  // (one sample per upload, weighted by its vote), over at most this many uploads: a later
  // upload moves a confirmed line by at most 1 / (memory + 1) of its offset. Weighting the
  // map by its log-odds instead (at most 8 against one upload's 3, applied once per
  // keyframe) let every upload move a line by a quarter or more per keyframe: the map
  // followed the latest vehicles' localization errors. A longer memory (10) averages more
  // noise but corrects a line first placed wrong (new paint mapped by a vehicle the stale map
  // misled) more slowly (tests/bench/RESULTS.md, session 13).
  int geometry_memory_uploads = 3;
  // An upload saw the place of a line when this fraction of its length lies inside the
  // union of its keyframes' observed areas, or at least `min_observed_length_m` of it does:
  // one upload (5 keyframes, about 10 m of route) never sees 80 % of a 30 m lane line, and
  // 8 m of a line observed without one piece of it matched is a miss as clear as a short
  // line's. Half: a slot's end mark beside a parked car is seen over half its length at
  // most (the car's side of the mark is "other" in every view), and a view of half of a
  // marking that matches nothing is a miss; a marking still there is matched by that half.
  double min_observed_fraction = 0.5;
  double min_observed_length_m = 8.0;
  double min_line_length_m = 0.05;
  // Keyframe pose uncertainty (its covariance; a vehicle that mapped through an unmapped
  // stretch on odometry uploads a large one): a keyframe the server did not register to the
  // map whose position sigma exceeds `vote_sigma_m` votes scaled by vote_sigma_m / sigma
  // (not below `min_vote_scale`), and above `negative_max_sigma_m` it is no negative
  // evidence (its observed area may be somewhere else).
  double vote_sigma_m = 0.3;
  double min_vote_scale = 0.25;
  double negative_max_sigma_m = 0.3;

  // Registration of keyframes to the map before association (section 6).
  bool register_keyframes = true;
  int registration_min_map_lines = 6;
  double registration_min_overlap = 0.3;      // eq. (7) after registration
  double registration_max_correction_m = 1.0;  // larger corrections are refused
  double registration_max_correction_rad = 0.1;
  // A correction must agree with the keyframe's own covariance (plus the registration's):
  // its squared Mahalanobis distance, 3 DOF, at most this (16.3: the 99.9 % quantile). A
  // keyframe the vehicle placed well is not dragged by wrong matches, for example at the edge
  // of the map where its new markings lie beside mapped ones.
  double registration_max_chi2 = 16.3;
  double registration_point_spacing_m = 0.1;
};

struct MergeStats {
  int keyframes = 0;
  int keyframes_registered = 0;
  int keyframes_uncertain = 0;  // votes scaled down, no negative evidence
  int lines_in = 0;
  int matched = 0;
  int added = 0;
  int removed = 0;
  int penalized = 0;
  int published = 0;
};

// Where the merge reads the current tiles (the store, a fake in tests).
class TileSource {
 public:
  virtual ~TileSource() = default;
  // The current tile or nullopt when it does not exist yet.
  virtual absl::StatusOr<std::optional<Tile>> LoadTile(const TileKey& key) = 0;
};

struct MergeRequest {
  std::string site;
  int32_t level = 0;
  double tile_size_m = kDefaultTileSizeM;
  int64_t new_version = 1;     // the version this merge creates
  uint64_t next_line_id = 1;   // first free line id
  std::vector<MapKeyframe> keyframes;
};

struct MergeResult {
  std::map<TileKey, Tile> changed_tiles;  // full content at new_version (may be empty tiles)
  uint64_t next_line_id = 1;
  MergeStats stats;
};

class MergeEngine {
 public:
  explicit MergeEngine(MergeOptions options = {}) : options_(options) {}
  const MergeOptions& options() const { return options_; }

  absl::StatusOr<MergeResult> Merge(const MergeRequest& request, TileSource& source) const;

 private:
  MergeOptions options_;
};

}  // namespace lessmap::server
