#include "client_sdk/net/proto_convert.h"

namespace lessmap::net {

void KeyframeToProto(const MapKeyframe& kf, v1::Keyframe* p) {
  p->set_id(kf.id);
  p->set_timestamp_ns(kf.timestamp_ns);
  p->set_x(kf.world_from_keyframe.x());
  p->set_y(kf.world_from_keyframe.y());
  p->set_yaw(kf.world_from_keyframe.yaw());
  for (int i = 0; i < 9; ++i) p->add_covariance(kf.covariance(i / 3, i % 3));
  p->set_valid(kf.valid);
  for (const KeyframeLine& l : kf.lines) {
    v1::Line* q = p->add_lines();
    q->set_x0(l.line.p0.x());
    q->set_y0(l.line.p0.y());
    q->set_x1(l.line.p1.x());
    q->set_y1(l.line.p1.y());
    q->set_nx(l.line.normal.x());
    q->set_ny(l.line.normal.y());
    q->set_line_class(l.line.label == Label::kYellowPaint ? v1::LINE_CLASS_YELLOW
                                                          : v1::LINE_CLASS_WHITE);
    q->set_log_odds(l.log_odds);
    q->set_observations(l.observations);
  }
  if (!kf.observed.empty()) {
    v1::ObservedMask* m = p->mutable_observed();
    m->set_origin_x(kf.observed.origin.x());
    m->set_origin_y(kf.observed.origin.y());
    m->set_cell_size_m(kf.observed.cell_size_m);
    m->set_width(static_cast<uint32_t>(kf.observed.width));
    m->set_height(static_cast<uint32_t>(kf.observed.height));
    m->set_bits(std::string(kf.observed.bits.begin(), kf.observed.bits.end()));
  }
}

v1::UploadKeyframesRequest MakeUploadRequest(const std::string& upload_id,
                                             const std::string& vehicle_id,
                                             const std::string& site, int32_t level,
                                             const std::vector<MapKeyframe>& keyframes) {
  v1::UploadKeyframesRequest r;
  r.set_upload_id(upload_id);
  r.set_vehicle_id(vehicle_id);
  r.set_site(site);
  r.set_level(level);
  for (const MapKeyframe& kf : keyframes) KeyframeToProto(kf, r.add_keyframes());
  return r;
}

}  // namespace lessmap::net
