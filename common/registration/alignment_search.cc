#include "common/registration/alignment_search.h"

#include <algorithm>
#include <cmath>

namespace lessmap {

double HintWeight(const SE2& pose, const SE2& hint, const AlignmentSearchOptions& o) {
  double e = 0.0;
  if (o.hint_sigma_m > 0.0) {
    const double d = (pose.translation() - hint.translation()).norm() / o.hint_sigma_m;
    e += d * d;
  }
  if (o.hint_yaw_sigma_rad > 0.0) {
    const double d = NormalizeAngle(pose.yaw() - hint.yaw()) / o.hint_yaw_sigma_rad;
    e += d * d;
  }
  return std::exp(-0.5 * e);
}

std::optional<AlignmentSearchResult> SearchAlignment(const std::vector<ContourPoint>& points,
                                                     const std::vector<LineFeature>& lines,
                                                     const RegistrationTarget& target,
                                                     const OverlapIndex& overlap_index,
                                                     const SE2& hint, const AlignmentSearchOptions& o,
                                                     const RegistrationOptions& registration) {
  if (points.empty() || target.empty()) return std::nullopt;
  std::vector<const ContourPoint*> sample;
  const size_t stride = std::max<size_t>(1, points.size() / std::max(1, o.score_points));
  for (size_t i = 0; i < points.size(); i += stride) sample.push_back(&points[i]);
  const double min_cos = std::cos(registration.max_normal_angle_rad);
  struct Candidate {
    double score;
    SE2 pose;
  };
  std::vector<Candidate> candidates;
  const int nr = static_cast<int>(std::round(o.radius_m / o.step_m));
  const int ny = static_cast<int>(std::round(o.yaw_range_rad / o.yaw_step_rad));
  std::vector<Eigen::Vector2d> rp(sample.size()), rn(sample.size());
  for (int iy = -ny; iy <= ny; ++iy) {
    const double yaw = hint.yaw() + iy * o.yaw_step_rad;
    const SE2 rot(0.0, 0.0, yaw);
    for (size_t k = 0; k < sample.size(); ++k) {
      rp[k] = rot * sample[k]->position;
      rn[k] = rot.Rotate(sample[k]->normal);
    }
    for (int ix = -nr; ix <= nr; ++ix)
      for (int jy = -nr; jy <= nr; ++jy) {
        const Eigen::Vector2d t = hint.translation() + o.step_m * Eigen::Vector2d(ix, jy);
        if ((t - hint.translation()).norm() > o.radius_m + 1e-9) continue;
        int hits = 0;
        for (size_t k = 0; k < sample.size(); ++k)
          hits += target.Associate(rp[k] + t, rn[k], 0.5 * o.step_m + 0.05, min_cos) >= 0;
        candidates.push_back({static_cast<double>(hits) / sample.size(), SE2(t, yaw)});
      }
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  // The best `refine` grid poses (at least `distinct_m` apart when the hint is weighed).
  std::vector<const Candidate*> to_refine;
  for (const Candidate& c : candidates) {
    if (static_cast<int>(to_refine.size()) >= o.refine) break;
    bool far = true;
    if (o.hint_sigma_m > 0.0)
      for (const Candidate* k : to_refine) far = far && (c.pose.translation() - k->pose.translation()).norm() > o.distinct_m;
    if (far) to_refine.push_back(&c);
  }
  RegistrationOptions wide = registration;
  wide.initial_gate_m = std::max(wide.initial_gate_m, o.step_m);
  struct Refined {
    RegistrationResult r;
    double overlap, score;
  };
  std::vector<Refined> refined;
  for (const Candidate* c : to_refine) {
    const RegistrationResult r = Register(points, target, c->pose, wide, nullptr);
    if (!r.converged) continue;
    refined.push_back({r, overlap_index.Ratio(TransformLines(lines, r.target_from_source)), c->score});
  }
  auto posterior = [&](const Refined& c) { return c.overlap * HintWeight(c.r.target_from_source, hint, o); };
  const Refined* win = nullptr;
  for (const Refined& c : refined)
    if (c.overlap >= o.min_overlap && (win == nullptr || posterior(c) > posterior(*win))) win = &c;
  if (win == nullptr) return std::nullopt;
  AlignmentSearchResult best{win->r, win->overlap, win->score};
  for (const Refined& c : refined)
    if ((c.r.target_from_source.translation() - win->r.target_from_source.translation()).norm() > o.distinct_m)
      best.runner_up_overlap = std::max(best.runner_up_overlap, c.overlap);
  for (const Candidate& c : candidates) {
    const bool near = (c.pose.translation() - win->r.target_from_source.translation()).norm() <= o.distinct_m;
    double& slot = near ? best.winner_score : best.runner_up_score;
    slot = std::max(slot, c.score);
  }
  return best;
}

}  // namespace lessmap
