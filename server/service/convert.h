// The one place where lessmap.v1 protos meet server domain types (STYLE.md: protos only at
// the edge). Validation of untrusted requests happens here too: every error names the field.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "common/map/keyframe.h"
#include "common/map/map_line.h"
#include "lessmap/v1/admin_service.pb.h"
#include "lessmap/v1/map.pb.h"
#include "proto/tile_key_convert.h"  // TileKeyFromProto / TileKeyToProto
#include "lessmap/v1/map_service.pb.h"
#include "server/config.h"

namespace lessmap::server {

void LineToProto(const MapLine& l, v1::Line* p);

// Validates and converts an upload. INVALID_ARGUMENT (non-finite numbers, coordinates out
// of bounds, bad masks, empty ids) or RESOURCE_EXHAUSTED (too many keyframes / lines / cells).
absl::StatusOr<std::vector<MapKeyframe>> KeyframesFromProto(
    const v1::UploadKeyframesRequest& request, const ServerLimits& limits);

// Checks an id or site name: non-empty, bounded, printable ASCII.
absl::Status ValidateName(const std::string& value, const char* field, const ServerLimits& limits);

}  // namespace lessmap::server
