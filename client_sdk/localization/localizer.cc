#include "client_sdk/localization/localizer.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "client_sdk/mapping/pose_graph.h"
#include "common/registration/alignment_search.h"

namespace lessmap {
namespace {
constexpr int64_t kMaxYawFactorNs = 1'500'000'000;
}  // namespace

const char* LocalizationStatusName(LocalizationStatus s) {
  switch (s) {
    case LocalizationStatus::kInitializing: return "INITIALIZING";
    case LocalizationStatus::kLocalized: return "LOCALIZED";
    case LocalizationStatus::kOdometryOnly: return "ODOMETRY_ONLY";
    case LocalizationStatus::kLost: return "LOST";
  }
  return "?";
}

Localizer::Localizer(MapSource* map, LocalizerOptions options)
    : map_(map), options_(options), odometry_(options.odometry) {}

void Localizer::LearnYawRate(int64_t t, const SE2& fix, const Eigen::Matrix3d& cov, const OdometryResult& odom) {
  if (!options_.yaw_rate_from_fixes) return;
  const double var = std::max(cov(2, 2), 1e-8);
  const YawFix now{t, fix.yaw(), odom.odom_from_body.yaw(), var, odom.gyro_bias_radps};
  // One measurement per baseline: the fix a baseline ago is the reference, then this one is.
  if (!yaw_ref_) {
    yaw_ref_ = now;
    return;
  }
  const YawFix ref = *yaw_ref_;
  const double dt = 1e-9 * static_cast<double>(t - ref.t);
  if (dt < options_.yaw_rate_baseline_s) return;
  yaw_ref_ = now;
  if (dt > 10 * options_.yaw_rate_baseline_s) return;  // a long gap: start again from here
  // The odometry turned by d_odom where the map says d_world: its bias is off by the
  // difference over dt. The gyro's white noise over dt is in d_odom as well.
  const double d_world = SE2(0, 0, fix.yaw() - ref.world_yaw).yaw();
  const double d_odom = SE2(0, 0, now.odom_yaw - ref.odom_yaw).yaw();
  const double q = options_.odometry.noise.gyro_noise_density * options_.odometry.noise.gyro_noise_density;
  const double r = (var + ref.var) / (dt * dt) + q / dt;
  odometry_.ObserveYawRateError(SE2(0, 0, d_odom - d_world).yaw() / dt, 0.5 * (ref.bias + now.bias), r);
}

bool Localizer::Relocalize(const FrameFeatures& frame, const OdometryResult& odom, const SE2& predicted,
                           bool registered, RegistrationResult* r, double* overlap) {
  if (reloc_candidate_) {
    // Confirm: the candidate carried by the odometry registers again, valid and constrained.
    const SE2 pred = *reloc_candidate_ * (reloc_candidate_odom_.inverse() * odom.odom_from_body);
    double ov = 0.0;
    const RegistrationResult rr = RegisterToMap(frame, pred, nullptr, &ov);
    const SE2 corr = pred.inverse() * rr.target_from_source;
    const bool ok = rr.converged && ov >= options_.min_overlap && corr.translation().norm() <= 0.3 &&
                    std::abs(corr.yaw()) <= 0.03 && Constrained(rr);
    if (!ok) {
      reloc_candidate_.reset();
      return false;
    }
    reloc_candidate_ = rr.target_from_source;
    reloc_candidate_odom_ = odom.odom_from_body;
    if (++reloc_confirmed_ < options_.relocalize_confirm) return false;
    reloc_candidate_.reset();
    *r = rr;
    *overlap = ov;
    return true;
  }
  if (!registered && ++reloc_frames_ < options_.relocalize_every) return false;
  reloc_frames_ = 0;
  if (static_cast<int>(target_.lines().size()) < 6) return false;
  AlignmentSearchOptions so = options_.init_search;
  // The carried pose is no measurement of where the vehicle is.
  so.hint_sigma_m = so.hint_yaw_sigma_rad = 0.0;
  so.radius_m = std::clamp(options_.relocalize_radius_per_m * since_fix_m_, options_.relocalize_min_radius_m,
                           options_.relocalize_max_radius_m);
  // Checking a registration: any place that overlaps as well as the validity gate asks.
  if (registered) so.min_overlap = std::min(so.min_overlap, options_.min_overlap);
  const auto found = SearchAlignment(frame.points, frame.lines, target_, *overlap_index_, predicted, so,
                                     options_.registration);
  if (registered) {
    // The registration stands unless the search finds a different place that overlaps better.
    if (!found || found->overlap <= *overlap ||
        (found->registration.target_from_source.translation() - r->target_from_source.translation()).norm() <=
            so.distinct_m) {
      return true;
    }
  }
  // As at start-up: a place another one within the radius matches nearly as well is no
  // answer yet (after a long stretch the radius spans slots that look alike).
  if (!found || !Constrained(found->registration) || found->Ambiguous(options_.init_max_ambiguity)) return false;
  reloc_candidate_ = found->registration.target_from_source;
  reloc_candidate_odom_ = odom.odom_from_body;
  reloc_confirmed_ = 0;
  return false;
}

void Localizer::SetInitialHint(const SE2& hint) {
  hint_ = hint;
  hint_odom_.reset();
  ResetTracking();
}

void Localizer::ResetTracking() {
  initialized_ = false;
  candidate_.reset();
  window_.clear();
  fixes_.clear();
  reloc_candidate_.reset();
  yaw_ref_.reset();
}

absl::Status Localizer::RefreshMap(const Eigen::Vector2d& center) {
  // Query again only after moving a quarter of the radius; the tile set rarely changes.
  if (have_map_ && (center - map_center_).norm() < 0.25 * options_.map_radius_m) return absl::OkStatus();
  auto view = map_->Query(center, options_.map_radius_m);
  if (!view.ok()) return view.status();
  map_center_ = center;
  if (have_map_ && view->signature == map_signature_) return absl::OkStatus();
  std::vector<LineFeature> lines;
  lines.reserve(view->lines.size());
  for (const MapLine& l : view->lines) lines.push_back(ToLineFeature(l));
  target_ = RegistrationTarget::FromLines(lines);
  overlap_index_ = std::make_unique<OverlapIndex>(std::move(lines));
  map_signature_ = view->signature;
  have_map_ = true;
  return absl::OkStatus();
}

RegistrationResult Localizer::RegisterToMap(const FrameFeatures& frame, const SE2& initial,
                                            const RegistrationPrior* prior, double* overlap) const {
  RegistrationResult r = Register(frame.points, target_, initial, options_.registration, prior);
  *overlap = r.converged ? overlap_index_->Ratio(TransformLines(frame.lines, r.target_from_source)) : 0.0;
  return r;
}

bool Localizer::Constrained(const RegistrationResult& r) const {
  if (!r.converged || r.degenerate || r.information.determinant() <= 0.0) return false;
  const Eigen::Matrix3d cov = r.information.inverse();
  const double max_var = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov.topLeftCorner<2, 2>())
                             .eigenvalues()
                             .maxCoeff();
  return std::sqrt(std::max(0.0, max_var)) <= options_.init_max_sigma_m;
}

absl::StatusOr<LocalizationResult> Localizer::Initialize(const FrameFeatures& frame,
                                                         const OdometryResult& odom) {
  LocalizationResult out;
  out.timestamp_ns = frame.timestamp_ns;
  out.status = LocalizationStatus::kInitializing;
  if (!hint_) return out;
  if (!hint_odom_) hint_odom_ = odom.odom_from_body;
  const SE2 hint = *hint_ * (hint_odom_->inverse() * odom.odom_from_body);
  out.world_from_body = hint;
  RegistrationResult r;
  double overlap = 0.0;
  if (!candidate_) {
    absl::Status st = RefreshMap(hint.translation());
    if (!st.ok()) return st;
    const auto found = SearchAlignment(frame.points, frame.lines, target_, *overlap_index_, hint,
                                       options_.init_search, options_.registration);
    out.map_lines = static_cast<int>(target_.lines().size());
    if (!found) return out;
    r = found->registration;
    overlap = found->overlap;
    candidate_wait_m_ = 0.0;
    candidate_frames_ = 0;
    candidate_ambiguous_ = found->Ambiguous(options_.init_max_ambiguity);
  } else {
    // Follow the candidate with the odometry and register again without a prior: the
    // directions this view observes are corrected, an unobservable one keeps the guess.
    const SE2 rel = candidate_odom_.inverse() * odom.odom_from_body;
    const SE2 predicted = *candidate_ * rel;
    candidate_wait_m_ += rel.translation().norm();
    absl::Status st = RefreshMap(predicted.translation());
    if (!st.ok()) return st;
    out.map_lines = static_cast<int>(target_.lines().size());
    r = target_.empty() ? RegistrationResult{} : RegisterToMap(frame, predicted, nullptr, &overlap);
    const SE2 corr = predicted.inverse() * r.target_from_source;
    if (!r.converged || overlap < options_.min_overlap ||
        corr.translation().norm() > options_.max_correction_m ||
        std::abs(corr.yaw()) > options_.max_correction_rad) {
      // The view does not confirm the candidate: carry it on, or search again once it has
      // been unconfirmed for as far as the start-up may wait.
      candidate_ = predicted;
      candidate_odom_ = odom.odom_from_body;
      if (candidate_wait_m_ > options_.init_max_wait_m) candidate_.reset();
      out.world_from_body = predicted;
      return out;
    }
    // Still unconstrained: search again around the carried hint now and then. A constrained
    // answer at the candidate's place replaces it; one elsewhere only when it scores better
    // by the search's own measure (overlap times HintWeight: distance and heading from the
    // hint) than the candidate registered in the same view: the search refines only its best
    // grid cells, and a look-alike one slot along a row can lead the grid while the true
    // place, found earlier, overlaps as well or better and lies nearer the hint.
    if ((candidate_ambiguous_ || !Constrained(r)) && ++candidate_frames_ >= options_.init_research_every) {
      candidate_frames_ = 0;
      const auto found = SearchAlignment(frame.points, frame.lines, target_, *overlap_index_, hint,
                                         options_.init_search, options_.registration);
      if (found && Constrained(found->registration)) {
        const SE2& answer = found->registration.target_from_source;
        auto hint_weighted = [&](const SE2& pose, double ov) {
          return ov * HintWeight(pose, hint, options_.init_search);
        };
        const bool same_place =
            (answer.translation() - r.target_from_source.translation()).norm() <= options_.init_search.distinct_m;
        if (same_place || hint_weighted(answer, found->overlap) >= hint_weighted(r.target_from_source, overlap)) {
          r = found->registration;
          overlap = found->overlap;
          candidate_ambiguous_ = found->Ambiguous(options_.init_max_ambiguity);
        }
      }
    }
  }
  candidate_ = r.target_from_source;
  candidate_odom_ = odom.odom_from_body;
  out.world_from_body = *candidate_;
  out.overlap = overlap;
  const bool constrained = Constrained(r) && !candidate_ambiguous_;
  if (!constrained && candidate_wait_m_ <= options_.init_max_wait_m) return out;

  // Start the window at the constrained (or, after waiting, the best available) fix, with
  // the registration's own covariance so an unobservable direction stays loose.
  initialized_ = true;
  Eigen::Matrix3d cov = Eigen::Vector3d(0.02 * 0.02, 0.02 * 0.02, 0.003 * 0.003).asDiagonal();
  if (r.information.determinant() > 0) {
    const Eigen::Vector3d m = options_.min_localization_sigma;
    cov = Eigen::Matrix3d(r.information.inverse()) +
          Eigen::Matrix3d(Eigen::Vector3d(m.x() * m.x(), m.y() * m.y(), m.z() * m.z()).asDiagonal());
  }
  State s{frame.timestamp_ns, odom.odom_from_body, *candidate_, true, *candidate_, cov, false, SE2(), 0.0};
  window_.push_back(s);
  last_odom_ = odom.odom_from_body;
  last_ns_ = frame.timestamp_ns;
  last_world_ = *candidate_;
  since_fix_m_ = 0.0;
  start_tracked_m_ = 0.0;
  ++start_id_;
  candidate_.reset();
  out.start_id = start_id_;
  out.start_confirmed = start_tracked_m_ >= options_.start_confirm_m;
  out.covariance = cov;
  out.status = LocalizationStatus::kLocalized;
  out.valid = true;
  return out;
}

void Localizer::SolveWindow() {
  PoseGraph graph;
  for (const State& s : window_) graph.AddNode(s.world_pose);
  for (size_t i = 0; i < window_.size(); ++i) {
    const State& s = window_[i];
    if (s.fixed) graph.SetConstant(static_cast<int>(i));
    if (s.has_fix) graph.AddPrior(static_cast<int>(i), s.fix, s.fix_covariance);
    if (i == 0) continue;
    const SE2& rel = s.motion_from_prev;
    const double d = std::max(0.02, s.path_from_prev_m);
    const double st = options_.odometry_sigma_per_m * d, sy = options_.odometry_yaw_sigma_per_m * d + 1e-4;
    graph.AddOdometry(static_cast<int>(i) - 1, static_cast<int>(i), rel,
                      Eigen::Vector3d(st * st, st * st, sy * sy).asDiagonal());
    if (s.has_gyro_yaw) graph.AddYaw(static_cast<int>(i) - 1, static_cast<int>(i), s.gyro_yaw_from_prev, s.gyro_yaw_sigma);
  }
  graph.Optimize();
  for (size_t i = 0; i < window_.size(); ++i) window_[i].world_pose = graph.node(static_cast<int>(i));
}

absl::StatusOr<LocalizationResult> Localizer::ProcessFrame(const FrameFeatures& frame) {
  LocalizationResult out;
  out.timestamp_ns = frame.timestamp_ns;
  const OdometryResult odom = odometry_.ProcessFrame(frame);

  if (!initialized_) return Initialize(frame, odom);

  // Predict from the last estimate with the odometry increment.
  const SE2 rel = last_odom_.inverse() * odom.odom_from_body;
  const SE2 predicted = last_world_ * rel;
  absl::Status st = RefreshMap(predicted.translation());
  if (!st.ok()) return st;
  since_fix_m_ += rel.translation().norm();
  path_m_ += rel.translation().norm();

  RegistrationPrior prior;
  prior.target_from_source = predicted;
  {
    const double d = std::max(0.05, since_fix_m_);
    const double s = options_.odometry_sigma_per_m * d + 0.02, sy = options_.odometry_yaw_sigma_per_m * d + 0.003;
    prior.information = Eigen::Vector3d(1 / (s * s), 1 / (s * s), 1 / (sy * sy)).asDiagonal();
  }
  double overlap = 0.0;
  RegistrationResult r = target_.empty() ? RegistrationResult{} : RegisterToMap(frame, predicted, &prior, &overlap);
  out.map_lines = static_cast<int>(target_.lines().size());
  const SE2 corr = predicted.inverse() * r.target_from_source;
  bool valid = r.converged && overlap >= options_.min_overlap &&
               corr.translation().norm() <= options_.max_correction_m &&
               std::abs(corr.yaw()) <= options_.max_correction_rad;
  // Far from the last fix the prior is weak and the odometry has drifted: a registration
  // that converged near the carried pose may sit on a look-alike next to the true place, so
  // the relocalization search checks it.
  const bool far = since_fix_m_ >= options_.relocalize_after_m;
  if (far) fixes_.clear();
  if (valid && options_.map_moved_baseline_m > 0.0) {
    // The reference: the newest fix at least the baseline back, if the fixes reach that far
    // (none after a gap: `far` cleared them).
    while (fixes_.size() > 1 && path_m_ - fixes_[1].path_m >= options_.map_moved_baseline_m) fixes_.pop_front();
    if (!fixes_.empty() && path_m_ - fixes_.front().path_m >= options_.map_moved_baseline_m) {
      const PastFix& ref = fixes_.front();
      const SE2 by_odometry = ref.odom.inverse() * odom.odom_from_body;
      const SE2 by_map = ref.world.inverse() * r.target_from_source;
      if ((by_odometry.inverse() * by_map).translation().norm() > options_.map_moved_max_m) {
        valid = false;
        out.map_moved = true;
      }
    }
  }
  if (valid && !far) {
    reloc_candidate_.reset();
    reloc_frames_ = 0;
  } else if (far && !target_.empty()) {
    valid = Relocalize(frame, odom, predicted, valid, &r, &overlap);
    out.relocalized = valid;
  }
  out.overlap = overlap;
  out.predicted = predicted;
  out.since_fix_m = valid ? 0.0 : since_fix_m_;
  if (valid) {
    start_tracked_m_ += since_fix_m_;
  } else if (start_tracked_m_ < options_.start_confirm_m && since_fix_m_ >= options_.start_lost_m) {
    // The start-up did not hold: withdraw it and search again around the hint.
    ResetTracking();
    return Initialize(frame, odom);
  }

  State s;
  s.timestamp_ns = frame.timestamp_ns;
  s.odom_pose = odom.odom_from_body;
  s.world_pose = valid ? r.target_from_source : predicted;
  if (valid) {
    s.has_fix = true;
    s.fix = r.target_from_source;
    Eigen::Matrix3d cov = r.information.determinant() > 0 ? Eigen::Matrix3d(r.information.inverse()) : r.covariance;
    const Eigen::Vector3d m = options_.min_localization_sigma;
    cov += Eigen::Vector3d(m.x() * m.x(), m.y() * m.y(), m.z() * m.z()).asDiagonal();
    s.fix_covariance = cov;
    since_fix_m_ = 0.0;
    LearnYawRate(frame.timestamp_ns, s.fix, cov, odom);
    if (options_.map_moved_baseline_m > 0.0) fixes_.push_back({path_m_, odom.odom_from_body, s.fix});
  }
  // The window holds the last `window_size` fixes plus the current state; invalid frames in
  // between are not kept (their motion is in the odometry factor of the next state).
  s.motion_from_prev = rel;
  s.path_from_prev_m = rel.translation().norm();
  if (!window_.empty() && !window_.back().has_fix) {
    s.motion_from_prev = window_.back().motion_from_prev * rel;
    s.path_from_prev_m += window_.back().path_from_prev_m;
    window_.pop_back();
  }
  // The gyro's yaw since the previous state, integrated now while the odometry still holds
  // the samples (it keeps about 2 s), and only over intervals it holds: across a longer gap
  // the odometry factor carries the yaw. Its sigma holds the bias's uncertainty as well as the
  // white noise: a consumer gyro's white noise is so small that an unlearned bias would
  // otherwise hold the window.
  if (!window_.empty() && s.timestamp_ns - window_.back().timestamp_ns <= kMaxYawFactorNs) {
    const PreintegratedMotion pre = odometry_.Preintegrated(window_.back().timestamp_ns, s.timestamp_ns);
    const double var = pre.CovarianceWithBias(odometry_.gyro_bias_variance())(2, 2);
    s.has_gyro_yaw = true;
    s.gyro_yaw_from_prev = pre.delta.yaw();
    s.gyro_yaw_sigma = std::sqrt(std::max(var, 1e-8));
  }
  window_.push_back(s);
  int fixes = 0;
  for (const State& w : window_) fixes += w.has_fix;
  while (fixes > options_.window_size) {
    fixes -= window_.front().has_fix;
    window_.pop_front();
  }
  window_.front().fixed = window_.size() > 1 && fixes >= options_.window_size;
  if (window_.size() > 1) SolveWindow();

  last_odom_ = odom.odom_from_body;
  last_ns_ = frame.timestamp_ns;
  last_world_ = window_.back().world_pose;
  out.world_from_body = last_world_;
  out.valid = valid;
  out.start_id = start_id_;
  out.start_confirmed = start_tracked_m_ >= options_.start_confirm_m;
  if (valid) {
    out.covariance = s.fix_covariance;
    out.status = LocalizationStatus::kLocalized;
  } else {
    const double sd = options_.odometry_sigma_per_m * since_fix_m_ + 0.02;
    const double sy = options_.odometry_yaw_sigma_per_m * since_fix_m_ + 0.003;
    out.covariance = Eigen::Vector3d(sd * sd, sd * sd, sy * sy).asDiagonal();
    out.status = since_fix_m_ > options_.lost_after_m ? LocalizationStatus::kLost
                                                       : LocalizationStatus::kOdometryOnly;
  }
  return out;
}

}  // namespace lessmap
