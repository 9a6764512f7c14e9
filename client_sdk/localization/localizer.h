// Frame-to-map localization (DESIGN.md section 11, paper III-G). Two modules run on every
// frame: odometry (section 7) and registration of the frame's contour points to the map lines
// near the predicted pose. A registration is valid when it converged and its overlap ratio
// (eq. (7)-(8)) passes a threshold, so the edge of the map or a repainted area does not pull
// the pose. A sliding-window pose graph keeps the last valid localization results as absolute
// factors, linked by odometry and gyro-yaw factors; states older than the window are fixed.
// Start: from a coarse hint (entrance, GNSS) a search over position and yaw finds the pose;
// until it does, the hint moves with the odometry (a start where the map is thin or tentative
// is left behind and the search goes on where the vehicle is).
// Unmapped stretches: the odometry's gyro bias is learned from the map fixes as well as from
// standstills (the yaw the fixes change by vs the odometry's, over a few seconds, one
// measurement of the odometry's bias filter), so the pose carried through an unmapped aisle
// drifts less in heading; after `relocalize_after_m` without a valid fix the
// vehicle searches again around the carried pose (radius growing with the distance), and a
// candidate found counts only once the next frames confirm it.
//
// Frames: world W of the map; body B. Thread safety: not thread safe; one owner.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "client_sdk/localization/map_source.h"
#include "client_sdk/odometry/odometry.h"
#include "common/geometry/features.h"
#include "common/registration/alignment_search.h"
#include "common/registration/overlap.h"
#include "common/registration/point_to_line.h"

namespace lessmap {

enum class LocalizationStatus { kInitializing, kLocalized, kOdometryOnly, kLost };
const char* LocalizationStatusName(LocalizationStatus s);

struct LocalizerOptions {
  OdometryOptions odometry;
  RegistrationOptions registration;  // frame to map
  // Map around the predicted pose.
  double map_radius_m = 16.0;
  // Validity of one registration.
  double min_overlap = 0.45;
  double max_correction_m = 0.8;     // vs the odometry prediction
  double max_correction_rad = 0.08;
  // Sliding window.
  int window_size = 10;
  double odometry_sigma_per_m = 0.01;
  double odometry_yaw_sigma_per_m = 0.002;
  Eigen::Vector3d min_localization_sigma = {0.01, 0.01, 0.002};
  // Without a valid result for this far the status becomes LOST.
  double lost_after_m = 25.0;
  // Initialization search around the hint, the hint weighted as a measurement good to a few
  // metres (common/registration/alignment_search.h). At 2 m a hint 2.5 m off weighed the true
  // place 0.6 times a place nearer the hint that overlapped 20 % less, and the start-up took
  // that place after its wait (tests/bench/RESULTS.md, session 16).
  AlignmentSearchOptions init_search = [] {
    AlignmentSearchOptions s;
    s.hint_sigma_m = 4.0;
    s.hint_yaw_sigma_rad = 5.0 * M_PI / 180.0;  // "a few degrees" (the fleet's hints: 2 deg)
    return s;
  }();
  // While the candidate is unconstrained (an aisle of parallel lines), the search runs again
  // every this many frames around the hint carried by the odometry: the first view with a
  // marking across the aisle places the candidate along it.
  int init_research_every = 4;
  // A search answer is not taken while another place more than the search's `distinct_m` away
  // overlaps at least this fraction as well (a row of identical slots, one stripe of a pair in
  // view): the candidate waits for the view that tells them apart.
  double init_max_ambiguity = 0.95;
  // Start-up is reported LOCALIZED only once a view constrains every direction: a start view
  // of parallel lines (an aisle) leaves the along-line position at the search's grid guess.
  // Until then the candidate rides on the odometry and is re-registered each frame (its
  // unobservable direction kept), and the status stays INITIALIZING. Constrained: not
  // degenerate and the largest standard deviation of the fix below `init_max_sigma_m`.
  double init_max_sigma_m = 0.03;
  // Still unconstrained after this far: accept the candidate with its (large) covariance.
  // (15 m accepted a guess along a 40 m aisle whose first cross-aisle marking comes later.)
  double init_max_wait_m = 30.0;
  // A start-up is withdrawn when the map is lost (no valid fix for `start_lost_m`) before the
  // vehicle has tracked it for `start_confirm_m`: a start on a look-alike (a repainted lot,
  // whose true place overlaps less than a clean alias) loses the map within metres, where the
  // relocalization search (radius 1.5 m, growing slowly) would not reach the true place for
  // tens of metres. The start-up search then goes on around the hint carried by the odometry.
  double start_confirm_m = 20.0;
  double start_lost_m = 3.0;
  // Gyro bias from the map fixes: fixes at least `yaw_rate_baseline_s` apart give one
  // measurement of the odometry's bias filter (its prior and random walk are the odometry's).
  // Its variance holds both fixes' yaw variance and the gyro's own white noise integrated
  // over the baseline (`odometry.noise.gyro_noise_density`): with a consumer gyro
  // (5e-4 rad/s/sqrt(Hz), 0.0003 rad/s over 3 s) the fixes' yaw floor dominates
  // (min_localization_sigma: 0.0009 rad/s over 3 s).
  bool yaw_rate_from_fixes = true;
  double yaw_rate_baseline_s = 3.0;
  // Relocalization after this far without a valid fix: every `relocalize_every` frames a
  // search around the carried pose (radius 0.04 m per metre driven since the fix, within
  // [1.5, 5] m); a found pose is accepted after `relocalize_confirm` more frames register
  // to it (valid, constrained) from the odometry; a found place that another one within the
  // radius matches nearly as well (`init_max_ambiguity`) is not taken. That far from the last
  // fix, a registration from the carried pose that passes the gates is taken unless the
  // search, run at once, finds a different place that overlaps better (which then becomes the
  // candidate): with the weak prior it can settle on a look-alike a metre from the true place
  // (fleet lot 3, tests/bench/RESULTS.md, session 12).
  double relocalize_after_m = 8.0;
  int relocalize_every = 3;
  double relocalize_radius_per_m = 0.04;
  double relocalize_min_radius_m = 1.5, relocalize_max_radius_m = 5.0;
  int relocalize_confirm = 2;
  // A fix that moved against the odometry: over the last `map_moved_baseline_m` of fixes, the
  // fixes' displacement differs from the odometry's by more than `map_moved_max_m`. Where a
  // repaint moved the markings in view together (a slot row 0.3 m aside), the registration
  // follows the stale map step by step while the odometry, relative and untouched by the
  // map, does not; such a fix is not taken (ODOMETRY_ONLY), so the keyframes built there
  // carry the driven pose and vote the moved lines out (fleet lots 3-8: the first pass over a
  // repainted lot 20-59 % lower RMSE, stale lines left after three passes 0-1,
  // tests/bench/RESULTS.md, session 16). A step in the map itself is refused the same way.
  // After `relocalize_after_m` without a fix the relocalization takes over as after any gap:
  // that far the odometry no longer tells. 0 turns the test off.
  double map_moved_baseline_m = 4.0;
  double map_moved_max_m = 0.10;
};

struct LocalizationResult {
  int64_t timestamp_ns = 0;
  SE2 world_from_body;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  LocalizationStatus status = LocalizationStatus::kInitializing;
  bool valid = false;     // this frame's map registration was used
  double overlap = 0.0;   // eq. (7) of this frame against the map
  int map_lines = 0;
  // The pose the odometry alone carried to this frame from the last one (before this
  // frame's registration), and the distance driven since the last valid fix (0 when valid).
  SE2 predicted;
  double since_fix_m = 0.0;
  bool relocalized = false;  // this valid fix came from, or was checked by, the relocalization search
  bool map_moved = false;   // the registration passed, but moved against the odometry (map_moved_*)
  // The start-up this result hangs from: counts the start-ups since the localizer was made
  // (a new number after a withdrawn start-up or a new hint; 0 before the first), and whether
  // it is confirmed (tracked for `start_confirm_m`; until then it may still be withdrawn).
  // A map update keeps what it builds from an unconfirmed start-up until it is confirmed,
  // and drops it when the start-up is withdrawn.
  int start_id = 0;
  bool start_confirmed = false;
};

class Localizer {
 public:
  // `map` is not owned and must outlive the localizer.
  Localizer(MapSource* map, LocalizerOptions options = {});

  // A coarse initial pose (a few metres and degrees off is fine).
  void SetInitialHint(const SE2& world_from_body);
  void AddImu(const ImuSample& s) { odometry_.AddImu(s); }
  void AddWheel(const WheelSample& s) { odometry_.AddWheel(s); }
  absl::StatusOr<LocalizationResult> ProcessFrame(const FrameFeatures& frame);

  // The odometry, with its gyro bias learned from standstills and the map fixes.
  const Odometry& odometry() const { return odometry_; }

 private:
  struct State {
    int64_t timestamp_ns;
    SE2 odom_pose;
    SE2 world_pose;
    bool has_fix = false;
    SE2 fix;
    Eigen::Matrix3d fix_covariance;
    bool fixed = false;  // left the window: held constant
    // The odometry's motion from the previous state (frame by frame, with the learned yaw
    // rate: across a gap of invalid frames it is their composition) and the path length.
    SE2 motion_from_prev;
    double path_from_prev_m = 0.0;
    // The gyro's yaw from the previous state and its sigma, integrated when this state was
    // added (the odometry keeps its samples for about 2 s only; a window solve seconds later
    // must not integrate them again from a buffer that no longer covers the interval).
    bool has_gyro_yaw = false;
    double gyro_yaw_from_prev = 0.0, gyro_yaw_sigma = 0.0;
  };

  absl::Status RefreshMap(const Eigen::Vector2d& center);
  // Registers against the map from `initial`; fills overlap and validity.
  RegistrationResult RegisterToMap(const FrameFeatures& frame, const SE2& initial,
                                   const RegistrationPrior* prior, double* overlap) const;
  // Start-up with a hint: search (or follow the candidate), then start the window once the
  // view constrains the pose.
  absl::StatusOr<LocalizationResult> Initialize(const FrameFeatures& frame, const OdometryResult& odom);
  // Tracking starts over (a new hint, a withdrawn start-up): no window, candidate,
  // relocalization candidate or gyro-bias reference fix.
  void ResetTracking();
  bool Constrained(const RegistrationResult& r) const;
  void SolveWindow();
  // A valid fix at `t`: with the fix a baseline ago, one measurement of the odometry's gyro bias.
  void LearnYawRate(int64_t t, const SE2& fix, const Eigen::Matrix3d& cov, const OdometryResult& odom);
  // The relocalization search and its confirmation; true with `*r` and `*overlap` when a
  // confirmed pose is found. `registered`: `*r` is this frame's registration from the carried
  // pose and passed the validity gates; it counts unless the search finds a different place
  // that overlaps better.
  bool Relocalize(const FrameFeatures& frame, const OdometryResult& odom, const SE2& predicted,
                  bool registered, RegistrationResult* r, double* overlap);

  MapSource* map_;
  LocalizerOptions options_;
  Odometry odometry_;
  std::optional<SE2> hint_;
  // Odometry pose of the first frame after the hint: while no candidate is found the search
  // runs at the hint carried along by the odometry, not where the vehicle started.
  std::optional<SE2> hint_odom_;
  bool initialized_ = false;
  // Start-up candidate waiting for a constraining view (world pose at odometry pose
  // candidate_odom_), and the distance driven since it was found.
  std::optional<SE2> candidate_;
  SE2 candidate_odom_;
  double candidate_wait_m_ = 0.0;
  int candidate_frames_ = 0;  // since the last search
  bool candidate_ambiguous_ = false;  // the last search's answer had a near-equal rival
  std::deque<State> window_;
  SE2 last_odom_;
  SE2 last_world_;
  double since_fix_m_ = 0.0;
  // Recent fixes (path driven, odometry pose, world pose) for the map_moved_* test.
  struct PastFix {
    double path_m;
    SE2 odom, world;
  };
  std::deque<PastFix> fixes_;
  double path_m_ = 0.0;
  double start_tracked_m_ = 0.0;  // driven from the start-up to the last valid fix
  int start_id_ = 0;              // start-ups so far (LocalizationResult::start_id)
  int64_t last_ns_ = 0;
  // The reference fix for the next gyro-bias measurement: time, world yaw, odometry yaw, yaw
  // variance, and the bias the odometry applied then.
  struct YawFix {
    int64_t t;
    double world_yaw, odom_yaw, var, bias;
  };
  std::optional<YawFix> yaw_ref_;
  // Relocalization: frames since the last search, the candidate and its confirmations.
  int reloc_frames_ = 0;
  std::optional<SE2> reloc_candidate_;
  SE2 reloc_candidate_odom_;
  int reloc_confirmed_ = 0;
  // Map cache: rebuilt when the tile set around the vehicle changes.
  uint64_t map_signature_ = 0;
  bool have_map_ = false;
  Eigen::Vector2d map_center_ = Eigen::Vector2d::Zero();
  RegistrationTarget target_;
  std::unique_ptr<OverlapIndex> overlap_index_;
};

}  // namespace lessmap
