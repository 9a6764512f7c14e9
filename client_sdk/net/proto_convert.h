// The client SDK's one place where lessmap.v1 protos meet domain types (STYLE.md: protos
// only at the edge). Only the directions the vehicle needs: keyframes out, tiles in.
// Thread safety: pure functions.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/map/keyframe.h"
#include "common/map/map_line.h"
#include "lessmap/v1/map.pb.h"
#include "proto/tile_key_convert.h"  // TileKeyFromProto / TileKeyToProto
#include "lessmap/v1/map_service.pb.h"

namespace lessmap::net {


// One keyframe as uploaded: pose and covariance (W), lines in K, observed mask (W).
void KeyframeToProto(const MapKeyframe& kf, v1::Keyframe* p);

// An upload request for `keyframes` of one vehicle on one site level.
v1::UploadKeyframesRequest MakeUploadRequest(const std::string& upload_id,
                                             const std::string& vehicle_id,
                                             const std::string& site, int32_t level,
                                             const std::vector<MapKeyframe>& keyframes);

}  // namespace lessmap::net
