// Global-map assembly (DESIGN.md section 8-10, paper III-E/F): keyframe batches, moved into
// the world frame by their keyframe poses, merge with the same batch logic as local mapping
// (each keyframe batch is one weighted vote, eq. (6)); batches that pass the confidence and
// length filters become published map lines. Shared by the first-visit MapBuilder (optimized
// keyframe poses) and by map building from known poses (KnownPoseMapper: the ground-truth
// "protocol" map of the evaluation, or poses already in the map frame).
//
// Frames: world W; keyframe batches in their keyframe frame K. Thread safety: none needed
// (free function); KnownPoseMapper is not thread safe.
#pragma once

#include <vector>

#include "client_sdk/mapping/local_mapper.h"
#include "common/fusion/line_association.h"
#include "common/fusion/line_batch.h"
#include "common/geometry/se2.h"
#include "common/map/map_line.h"

namespace lessmap {

struct GlobalMapOptions {
  AssociationOptions association;
  // Lines kept when their log-odds and observations pass these.
  double min_log_odds = 3.0;
  int min_observations = 3;
  double min_line_length_m = 0.15;
  // A map line's geometry averages this many of its keyframe batches, the best-observed (by
  // log-odds). Keyframes see a line from different places and ranges, so the rig's errors
  // (which grow with range) differ between them and average out. 20 rather than the keyframe
  // level's 5: localized against maps from ground-truth poses, RMSE 0.71-2.40 cm instead of
  // 0.73-2.63 cm, 32-62 % below the grid baseline instead of 13-55 % (four presets, two
  // routes; tests/bench/RESULTS.md, session 18).
  int best_members = 20;
};

// One keyframe's batches and its pose in W. `batches` is not owned.
struct PlacedKeyframe {
  SE2 world_from_keyframe;
  const std::vector<LineBatch>* batches = nullptr;
};

// Merged map lines in W, ids 1..n, published (tentative = false).
std::vector<MapLine> AssembleGlobalMap(const std::vector<PlacedKeyframe>& keyframes,
                                       const GlobalMapOptions& options = {});

// Frames with known world poses -> keyframes (LocalMapper) -> global map. No odometry, no
// loop closure: the poses are taken as true.
class KnownPoseMapper {
 public:
  explicit KnownPoseMapper(LocalMapperOptions local = {}, GlobalMapOptions global = {})
      : mapper_(local), global_(global) {}
  void AddFrame(const FrameFeatures& frame, const SE2& world_from_body,
                const std::vector<ObservedCell>& observed_cells = {});
  // Closes the open keyframe and assembles the map; the mapper can take more frames after.
  std::vector<MapLine> Finish();
  size_t num_keyframes() const { return keyframes_.size(); }

 private:
  LocalMapper mapper_;
  GlobalMapOptions global_;
  std::vector<LocalKeyframe> keyframes_;
};

}  // namespace lessmap
