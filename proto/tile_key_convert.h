// TileKey <-> lessmap.v1.TileKey: the one conversion the vehicle (client_sdk/net) and the
// server (server/service) share. Header-only: both link lessmap::proto already.
// Thread safety: pure functions.
#pragma once

#include "common/map/map_line.h"
#include "lessmap/v1/map.pb.h"

namespace lessmap {

inline TileKey TileKeyFromProto(const v1::TileKey& p) { return {p.site(), p.level(), p.ix(), p.iy()}; }

inline void TileKeyToProto(const TileKey& k, v1::TileKey* p) {
  p->set_site(k.site);
  p->set_level(k.level);
  p->set_ix(k.ix);
  p->set_iy(k.iy);
}

}  // namespace lessmap
