#include "common/fusion/line_association.h"

#include <algorithm>
#include <cmath>

namespace lessmap {

AssociationScore ScoreAssociation(const LineFeature& a, const LineFeature& b,
                                  const AssociationOptions& o) {
  AssociationScore s;
  const double la = a.Length(), lb = b.Length();
  if (la < 1e-6 || lb < 1e-6) return s;
  const double ncos = std::clamp(a.normal.dot(b.normal), -1.0, 1.0);
  s.normal_angle_rad = std::acos(ncos);
  if (s.normal_angle_rad > o.max_normal_angle_rad) return s;
  const Eigen::Vector2d da = a.Direction(), db = b.Direction();
  const double dcos = std::min(1.0, std::abs(da.dot(db)));
  if (std::acos(dcos) > o.max_direction_angle_rad) return s;
  // Perpendicular distances of each midpoint to the other's infinite line.
  const double pa = std::abs(b.SignedDistance(a.Midpoint()));
  const double pb = std::abs(a.SignedDistance(b.Midpoint()));
  s.perpendicular_m = 0.5 * (pa + pb);
  if (std::max(pa, pb) > o.max_perpendicular_m) return s;
  // Along-line overlap: project the shorter line onto the longer one's direction.
  const LineFeature& lng = la >= lb ? a : b;
  const LineFeature& sht = la >= lb ? b : a;
  const Eigen::Vector2d d = lng.Direction();
  const double l0 = 0.0, l1 = lng.Length();
  double s0 = d.dot(sht.p0 - lng.p0), s1 = d.dot(sht.p1 - lng.p0);
  if (s0 > s1) std::swap(s0, s1);
  const double overlap = std::min(l1, s1) - std::max(l0, s0);
  const double shorter = std::max(s1 - s0, 1e-6);
  s.along_overlap = std::max(0.0, overlap) / shorter;
  s.match = s.along_overlap >= o.min_along_overlap;
  return s;
}

}  // namespace lessmap
