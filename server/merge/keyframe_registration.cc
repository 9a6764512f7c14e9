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
  // Source points: samples along the keyframe's lines, keyframe frame K, with the batches'
  // confidence.
  std::vector<LineFeature> kf_lines;
  for (const KeyframeLine& kl : kf.lines) {
    LineFeature f = kl.line;
    f.confidence = static_cast<float>(ProbabilityFromLogOdds(kl.log_odds));
    kf_lines.push_back(f);
  }
  const std::vector<ContourPoint> points = PointsAlongLines(kf_lines, options.registration_point_spacing_m);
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
  Eigen::Vector3d d = r.target_from_source.ToVector() - kf.world_from_keyframe.ToVector();
  d.z() = std::remainder(d.z(), 2 * M_PI);
  Eigen::Matrix3d combined = cov.allFinite() ? cov : Eigen::Matrix3d::Identity() * 1e6;
  if (r.information.determinant() > 0) combined += r.information.inverse();
  if (!(d.dot(combined.ldlt().solve(d)) <= options.registration_max_chi2)) return out;
  const double overlap = OverlapRatio(TransformLines(kf_lines, r.target_from_source), map_lines,
                                      options.association);
  out.overlap = overlap;
  if (overlap < options.registration_min_overlap) return out;
  out.world_from_keyframe = r.target_from_source;
  out.applied = true;
  return out;
}

}  // namespace lessmap::server
