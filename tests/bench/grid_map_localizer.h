// Baseline for the localization bench (DESIGN.md section 17): a RoadMap-style probability
// grid map of the markings and localization by ICP against it.
//
// Map: 5 cm cells. Every frame's front-end contour points, placed with the poses given
// (ground truth in the bench), hit cells; a cell counts one hit per frame and its marking
// probability is the binary Bayes update of a hit model (hit-only: the front end gives no
// reliable "seen, not paint" evidence per cell at this resolution). Cells above a threshold are
// markings; their distance transform, blurred by a Gaussian, is the likelihood field.
// Localization: the same odometry prediction as ours (the caller passes the odometry pose),
// point-to-point ICP of the frame's contour points to the marking cells' centres (the
// bench's AVP-SLAM-style ICP, tests/bench/point_icp.h), accepted when enough points are
// inliers and the correction is small, else the prediction is kept. Start: exhaustive
// correlative search of the likelihood field around the hint, best candidates refined by ICP.
//
// Frames: world W of the map, body B. Units: metres, radians. Thread safety: a finished
// ProbabilityGridMap is immutable; GridMapLocalizer is not thread safe.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/features.h"
#include "common/geometry/se2.h"
#include "common/registration/point_to_line.h"
#include "tests/bench/point_icp.h"

namespace lessmap::bench {

struct GridMapOptions {
  double cell_m = 0.05;
  double prior_probability = 0.1;      // of a cell being paint before any hit
  double hit_probability = 0.6;        // p(paint | one frame's hit)
  double marking_probability = 0.75;   // cells at or above are markings
  double likelihood_sigma_m = 0.05;    // Gaussian blur of the distance field
};

class ProbabilityGridMap {
 public:
  explicit ProbabilityGridMap(GridMapOptions options = {}) : options_(options) {}

  // Contour points of one frame (B) placed at `world_from_body`; each cell once per frame.
  void AddFrame(const FrameFeatures& frame, const SE2& world_from_body);
  // Thresholds the cells and computes the likelihood field; call once after the last frame.
  void Finish();

  // Centres (W) of the marking cells.
  const std::vector<Eigen::Vector2d>& marking_cells() const { return markings_; }
  // Likelihood field in [0, 1] at `p_world` (nearest cell; 0 outside the map).
  double Likelihood(const Eigen::Vector2d& p_world) const;
  // Probability of the cell at `p_world` (prior when never hit).
  double Probability(const Eigen::Vector2d& p_world) const;
  size_t num_cells_touched() const { return hits_.size(); }
  // Dense storage of the finished map: one byte of probability per cell of the bounding box.
  size_t dense_bytes() const { return static_cast<size_t>(nx_) * ny_; }
  const GridMapOptions& options() const { return options_; }

 private:
  int64_t Key(int ix, int iy) const { return (static_cast<int64_t>(ix) << 32) ^ static_cast<uint32_t>(iy); }

  GridMapOptions options_;
  std::unordered_map<int64_t, int> hits_;  // frames that hit the cell
  std::vector<int64_t> frame_cells_;       // scratch: cells of the current frame
  std::vector<Eigen::Vector2d> markings_;
  // Likelihood field over the bounding box of the touched cells (+ margin).
  int ix0_ = 0, iy0_ = 0, nx_ = 0, ny_ = 0;
  std::vector<float> field_;
};

struct GridLocalizerOptions {
  RegistrationOptions icp;  // iterations, shrinking gate, convergence (the bench's ICP)
  double min_inlier_ratio = 0.5;
  double max_correction_m = 0.8;  // vs the odometry prediction (as ours)
  double max_correction_rad = 0.08;
  // Initial search around the hint (the same window as ours).
  double init_radius_m = 4.0;
  double init_step_m = 0.2;
  double init_yaw_range_rad = 0.25;
  double init_yaw_step_rad = 0.0125;
  int init_score_points = 250;
  int init_refine = 8;
  double init_min_inlier_ratio = 0.5;
};

struct GridLocalizationResult {
  SE2 world_from_body;
  bool initialized = false;
  bool valid = false;  // this frame's ICP result was used
  double inlier_ratio = 0.0;
};

class GridMapLocalizer {
 public:
  // `map` must be finished, is not owned and must outlive the localizer.
  GridMapLocalizer(const ProbabilityGridMap* map, GridLocalizerOptions options = {});

  void SetInitialHint(const SE2& world_from_body) { hint_ = world_from_body; initialized_ = false; }
  // One frame (B) with its odometry pose (any fixed odometry frame O).
  GridLocalizationResult ProcessFrame(const FrameFeatures& frame, const SE2& odom_from_body);

 private:
  std::optional<SE2> SearchInitialPose(const FrameFeatures& frame, const SE2& hint) const;

  const ProbabilityGridMap* map_;
  GridLocalizerOptions options_;
  std::unique_ptr<PointIcpTarget> target_;
  std::optional<SE2> hint_;
  bool initialized_ = false;
  SE2 last_odom_, last_world_;
};

}  // namespace lessmap::bench
