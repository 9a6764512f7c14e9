// Front-end evaluation against ground truth (DESIGN.md section 5, issue 3 figures):
//   precision  fraction of extracted line length within `precision_tolerance_m` of a true
//              marking edge whose outward normal agrees with the line's;
//   recall     fraction of visible true edge length within `recall_radius_m` of the body
//              origin that lies within `recall_tolerance_m` of an extracted line with an
//              agreeing normal;
//   off edge   fraction of extracted line length not within `precision_tolerance_m` of any
//              true edge: lines a few centimetres off a true edge (calibration, attitude),
//              false paint (stains, glare, shadows) and artificial edges. Two parts of it are
//              reported on their own:
//   artificial edges: the off-edge length with a ground point that is not visible (see below:
//              beyond every camera's field of view, occluded, under the vehicle) within
//              `artificial_boundary_radius_m`, i.e. on a field-of-view cut or an occluder's
//              outline (issue 3's "lines from artificial edges");
//   false      the off-edge length farther than `false_line_distance_m` from every true edge
//              (lines that are no marking edge at all).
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
  // An off-edge line sample with a non-visible ground point this close lies on a view or
  // occluder boundary. 10 cm: the cut the front end traces lies within a few centimetres of
  // the true boundary (segmentation, projection), and a wider radius only counts more as
  // artificial.
  double artificial_boundary_radius_m = 0.10;
  // Visible = some camera's confidence at least this; < 0: the stitcher's min_confidence.
  double min_visible_confidence = -1.0;
};

struct FrontEndScore {
  int frames = 0;
  double extracted_m = 0.0;   // total extracted line length
  double correct_m = 0.0;     // near a true edge, normal on the correct side
  double off_edge_m = 0.0;         // not near any true edge
  double artificial_edge_m = 0.0;  // off edge, on a view or occluder boundary
  double false_m = 0.0;            // farther than false_line_distance_m from every true edge
  double visible_m = 0.0;     // visible true edge length within the radius
  double recovered_m = 0.0;
  static constexpr int kRangeBands = 3;  // recall radius split in equal bands
  double visible_band_m[kRangeBands] = {};
  double recovered_band_m[kRangeBands] = {};

  double precision() const { return extracted_m > 0 ? correct_m / extracted_m : 0.0; }
  double recall() const { return visible_m > 0 ? recovered_m / visible_m : 0.0; }
  double off_edge_fraction() const { return extracted_m > 0 ? off_edge_m / extracted_m : 0.0; }
  double artificial_edge_fraction() const { return extracted_m > 0 ? artificial_edge_m / extracted_m : 0.0; }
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
  // Some ground point within `artificial_boundary_radius_m` of `p_w` (on two rings of eight
  // points and the point itself) is not visible.
  bool NearViewBoundary(const Eigen::Vector2d& p_w, const SE2& world_from_body) const;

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
