#include "server/merge/keyframe_registration.h"

#include <cmath>

#include "common/fusion/log_odds.h"

#include "common/registration/overlap.h"
#include "common/registration/point_to_line.h"

namespace lessmap::server {

KeyframeRegistration RegisterKeyframeToMap(const MapKeyframe& kf,
                                           const std::vector<LineFeature>& map_lines,
                                           const MergeOptions& options) {
  KeyframeRegistration out;
  out.world_from_keyframe = kf.world_from_keyframe;
  if (!options.register_keyframes ||
      static_cast<int>(map_lines.size()) < options.registration_min_map_lines) {
    return out;
  }
  // Source points: samples along the keyframe's lines, keyframe frame K.
  std::vector<ContourPoint> points;
  std::vector<LineFeature> kf_lines;
  for (size_t i = 0; i < kf.lines.size(); ++i) {
    const LineFeature& l = kf.lines[i].line;
    LineFeature f = l;
    f.confidence = static_cast<float>(ProbabilityFromLogOdds(kf.lines[i].log_odds));
    kf_lines.push_back(f);
    const int n = std::max(2, static_cast<int>(l.Length() / options.registration_point_spacing_m) + 1);
    for (int k = 0; k < n; ++k) {
      ContourPoint p;
      p.position = l.p0 + (l.p1 - l.p0) * (static_cast<double>(k) / (n - 1));
      p.normal = l.normal;
      p.contour_id = static_cast<int32_t>(i);
      p.line_id = static_cast<int32_t>(i);
      p.confidence = f.confidence;
      points.push_back(p);
    }
  }
  const RegistrationTarget target = RegistrationTarget::FromLines(map_lines);
  RegistrationPrior prior;
  prior.target_from_source = kf.world_from_keyframe;
  const Eigen::Matrix3d cov = kf.covariance;
  if (cov.allFinite() && cov.determinant() > 1e-18) prior.information = cov.inverse();
  const RegistrationResult r = Register(points, target, kf.world_from_keyframe, {},
                                        prior.information.isZero() ? nullptr : &prior);
  if (!r.converged) return out;
  const SE2 correction = kf.world_from_keyframe.inverse() * r.target_from_source;
  if (correction.translation().norm() > options.registration_max_correction_m ||
      std::abs(correction.yaw()) > options.registration_max_correction_rad) {
    return out;
  }
  const double overlap = OverlapRatio(TransformLines(kf_lines, r.target_from_source), map_lines,
                                      options.association);
  out.overlap = overlap;
  if (overlap < options.registration_min_overlap) return out;
  out.world_from_keyframe = r.target_from_source;
  out.applied = true;
  return out;
}

}  // namespace lessmap::server
