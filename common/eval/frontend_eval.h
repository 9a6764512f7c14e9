// Front-end evaluation against ground truth (DESIGN.md section 5, issue 3 figures):
//   precision  fraction of extracted line length within `precision_tolerance_m` of a true
//              marking edge whose outward normal agrees with the line's;
//   recall     fraction of visible true edge length within `recall_radius_m` of the body
//              origin that lies within `recall_tolerance_m` of an extracted line with an
//              agreeing normal;
//   artificial fraction of extracted line length not within `precision_tolerance_m` of any
//              true edge (field-of-view cuts, occluder outlines, false paint, and lines a few
//              centimetres off a true edge); the part farther than `false_line_distance_m`
//              from every true edge is reported on its own (lines that are no marking edge).
// Recall is also reported per range band (0-2, 2-4, 4-6 m from the body origin), precision per
// camera (the owner of the line sample's bird's-eye cell).
// "Visible": the ground point is seen by some camera with confidence >= the stitcher's
// threshold, lies outside the vehicle footprint and outside every occluder, and the ray from
// that camera to it passes no occluder (footprint prism up to its height). Uses the
// ground-truth pose: evaluation only.
//
// Thread safety: not thread-safe; one evaluator per thread.
#pragma once

#include <memory>
#include <vector>

#include "common/eval/ground_truth.h"
#include "common/frontend/bev.h"
#include "common/geometry/features.h"
#include "common/geometry/se2.h"

namespace lessmap {

struct FrontEndEvalOptions {
  double precision_tolerance_m = 0.03;
  double recall_tolerance_m = 0.06;
  double recall_radius_m = 6.0;
  double max_normal_angle_rad = 0.5236;  // 30 deg
  double sample_step_m = 0.02;
  double false_line_distance_m = 0.10;
  // Visible = some camera's confidence at least this; < 0: the stitcher's min_confidence.
  double min_visible_confidence = -1.0;
};

struct FrontEndScore {
  int frames = 0;
  double extracted_m = 0.0;   // total extracted line length
  double correct_m = 0.0;     // near a true edge, normal on the correct side
  double artificial_m = 0.0;  // not near any true edge
  double false_m = 0.0;       // farther than false_line_distance_m from every true edge
  double visible_m = 0.0;     // visible true edge length within the radius
  double recovered_m = 0.0;
  static constexpr int kRangeBands = 3;  // recall radius split in equal bands
  double visible_band_m[kRangeBands] = {};
  double recovered_band_m[kRangeBands] = {};

  double precision() const { return extracted_m > 0 ? correct_m / extracted_m : 0.0; }
  double recall() const { return visible_m > 0 ? recovered_m / visible_m : 0.0; }
  double artificial_fraction() const { return extracted_m > 0 ? artificial_m / extracted_m : 0.0; }
  double false_fraction() const { return extracted_m > 0 ? false_m / extracted_m : 0.0; }
  // Extracted and correct length by the camera that owns the line sample's cell.
  static constexpr int kMaxCameras = 8;
  double extracted_camera_m[kMaxCameras] = {};
  double correct_camera_m[kMaxCameras] = {};
  double camera_precision(int c) const {
    return extracted_camera_m[c] > 0 ? correct_camera_m[c] / extracted_camera_m[c] : 0.0;
  }
  double band_recall(int b) const {
    return visible_band_m[b] > 0 ? recovered_band_m[b] / visible_band_m[b] : 0.0;
  }
  void Add(const FrontEndScore& o);
};

class FrontEndEvaluator {
 public:
  // `stitcher` supplies the per-camera cell confidences and footprint; both must outlive
  // the evaluator.
  FrontEndEvaluator(const GroundTruth& gt, const BevStitcher& stitcher, const Rig& rig,
                    const StitchOptions& stitch, const FrontEndEvalOptions& options = {});

  // Scores one frame (features in B) at the ground-truth pose and adds it to the total.
  FrontEndScore AddFrame(const FrameFeatures& features, const SE2& world_from_body);
  const FrontEndScore& total() const { return total_; }

  // True when the world point is visible from the vehicle at `world_from_body`.
  bool Visible(const Eigen::Vector2d& world_point, const SE2& world_from_body) const;

 private:
  bool OccludedFrom(const Eigen::Vector3d& camera_w, const Eigen::Vector2d& p_w) const;

  const GroundTruth& gt_;
  const BevStitcher& stitcher_;
  std::vector<Eigen::Vector3d> camera_positions_;  // B
  StitchOptions stitch_;
  FrontEndEvalOptions o_;
  EdgeGridIndex edge_index_;
  std::vector<Eigen::AlignedBox2d> occluder_boxes_;
  FrontEndScore total_;
};

}  // namespace lessmap
