#include "client_sdk/mapping/global_map.h"

#include <algorithm>

namespace lessmap {

std::vector<MapLine> AssembleGlobalMap(const std::vector<PlacedKeyframe>& keyframes,
                                       const GlobalMapOptions& options) {
  // The same batch logic as local mapping, in W: each keyframe batch is one weighted vote.
  BatchOptions batch;
  batch.best_members = std::max(1, options.best_members);  // a batch keeps at least its first member
  KeyframeBatcher global(options.association, batch);
  for (const PlacedKeyframe& kf : keyframes) {
    if (kf.batches == nullptr) continue;
    for (const LineBatch& b : *kf.batches) {
      LineFeature w = b.fused;
      w.p0 = kf.world_from_keyframe * w.p0;
      w.p1 = kf.world_from_keyframe * w.p1;
      w.normal = kf.world_from_keyframe.Rotate(w.normal);
      global.AddWeighted(w, b.log_odds, b.observations);
    }
  }
  std::vector<MapLine> out;
  uint64_t id = 1;
  for (const LineBatch& b : global.batches()) {
    if (b.log_odds < options.min_log_odds || b.observations < options.min_observations ||
        b.fused.Length() < options.min_line_length_m)
      continue;
    MapLine m = FromLineFeature(b.fused, id++, b.log_odds, b.observations);
    m.tentative = false;
    out.push_back(m);
  }
  return out;
}

void KnownPoseMapper::AddFrame(const FrameFeatures& frame, const SE2& world_from_body,
                               const std::vector<ObservedCell>& observed_cells) {
  std::optional<LocalKeyframe> closed = mapper_.AddFrame(frame, world_from_body, observed_cells);
  if (closed) keyframes_.push_back(std::move(*closed));
}

std::vector<MapLine> KnownPoseMapper::Finish() {
  std::optional<LocalKeyframe> last = mapper_.Flush();
  if (last) keyframes_.push_back(std::move(*last));
  std::vector<PlacedKeyframe> placed;
  placed.reserve(keyframes_.size());
  // F of the local mapper is W here, so frame_from_keyframe is the keyframe's world pose.
  for (const LocalKeyframe& kf : keyframes_) placed.push_back({kf.frame_from_keyframe, &kf.batches});
  return AssembleGlobalMap(placed, global_);
}

}  // namespace lessmap
