#include "common/eval/frontend_eval.h"

#include <algorithm>
#include <cmath>

namespace lessmap {
namespace {

// Parameter s in [0, 1] along p->q where it crosses segment a->b, or < 0 if it does not.
double Crossing(const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& a,
                const Eigen::Vector2d& b) {
  const Eigen::Vector2d r = q - p, s = b - a;
  const double den = r.x() * s.y() - r.y() * s.x();
  if (std::abs(den) < 1e-12) return -1.0;
  const Eigen::Vector2d ap = a - p;
  const double t = (ap.x() * s.y() - ap.y() * s.x()) / den;
  const double u = (ap.x() * r.y() - ap.y() * r.x()) / den;
  return (t >= 0.0 && t <= 1.0 && u >= 0.0 && u <= 1.0) ? t : -1.0;
}

}  // namespace

void FrontEndScore::Add(const FrontEndScore& o) {
  frames += o.frames;
  extracted_m += o.extracted_m;
  correct_m += o.correct_m;
  off_edge_m += o.off_edge_m;
  artificial_edge_m += o.artificial_edge_m;
  false_m += o.false_m;
  visible_m += o.visible_m;
  recovered_m += o.recovered_m;
  for (int c = 0; c < kMaxCameras; ++c) {
    extracted_camera_m[c] += o.extracted_camera_m[c];
    correct_camera_m[c] += o.correct_camera_m[c];
  }
  for (int b = 0; b < kRangeBands; ++b) {
    visible_band_m[b] += o.visible_band_m[b];
    recovered_band_m[b] += o.recovered_band_m[b];
  }
}

FrontEndEvaluator::FrontEndEvaluator(const GroundTruth& gt, const BevStitcher& stitcher,
                                     const Rig& rig, const StitchOptions& stitch,
                                     const FrontEndEvalOptions& options)
    : gt_(gt), stitcher_(stitcher), stitch_(stitch), o_(options),
      edge_index_(gt.edges, std::max({options.precision_tolerance_m, options.recall_tolerance_m,
                                       options.false_line_distance_m})) {
  if (o_.min_visible_confidence < 0.0) o_.min_visible_confidence = stitch.min_confidence;
  for (const CameraInfo& c : rig.cameras) camera_positions_.push_back(c.body_from_camera.translation());
  for (const auto& occ : gt.occluders) {
    Eigen::AlignedBox2d box;
    for (const auto& p : occ.polygon) box.extend(p);
    occluder_boxes_.push_back(box);
  }
}

bool FrontEndEvaluator::OccludedFrom(const Eigen::Vector3d& cam_w, const Eigen::Vector2d& p) const {
  const Eigen::Vector2d c = cam_w.head<2>();
  Eigen::AlignedBox2d seg;
  seg.extend(c);
  seg.extend(p);
  for (size_t i = 0; i < gt_.occluders.size(); ++i) {
    if (!occluder_boxes_[i].intersects(seg)) continue;
    const auto& occ = gt_.occluders[i];
    if (InsideRings({occ.polygon}, p)) return true;
    for (size_t k = 0; k < occ.polygon.size(); ++k) {
      const double s = Crossing(c, p, occ.polygon[k], occ.polygon[(k + 1) % occ.polygon.size()]);
      // The ray descends linearly from the camera height to the ground.
      if (s >= 0.0 && cam_w.z() * (1.0 - s) < occ.height_m) return true;
    }
  }
  return false;
}

bool FrontEndEvaluator::Visible(const Eigen::Vector2d& p_w, const SE2& world_from_body) const {
  const Eigen::Vector2d p = world_from_body.inverse() * p_w;
  if (p.x() > stitch_.footprint_x_min_m && p.x() < stitch_.footprint_x_max_m &&
      std::abs(p.y()) < stitch_.footprint_y_half_m)
    return false;
  int col, row;
  if (!stitcher_.grid().CellOf(p, &col, &row)) return false;
  for (int c = 0; c < stitcher_.num_cameras(); ++c) {
    if (stitcher_.camera_confidence(c).at<float>(row, col) < o_.min_visible_confidence) continue;
    const Eigen::Vector2d cam_xy = world_from_body * Eigen::Vector2d(camera_positions_[c].head<2>());
    if (!OccludedFrom(Eigen::Vector3d(cam_xy.x(), cam_xy.y(), camera_positions_[c].z()), p_w))
      return true;
  }
  return false;
}

bool FrontEndEvaluator::NearViewBoundary(const Eigen::Vector2d& p_w, const SE2& world_from_body) const {
  if (!Visible(p_w, world_from_body)) return true;
  constexpr int kDirections = 8;
  for (const double r : {0.5 * o_.artificial_boundary_radius_m, o_.artificial_boundary_radius_m})
    for (int k = 0; k < kDirections; ++k) {
      const double a = 2.0 * M_PI * k / kDirections;
      if (!Visible(p_w + r * Eigen::Vector2d(std::cos(a), std::sin(a)), world_from_body)) return true;
    }
  return false;
}

FrontEndScore FrontEndEvaluator::AddFrame(const FrameFeatures& features, const SE2& world_from_body) {
  FrontEndScore s;
  s.frames = 1;
  const double cos_normal = std::cos(o_.max_normal_angle_rad);
  // Precision, off-edge and artificial-edge length: sample each extracted line in W.
  std::vector<MarkingEdge> lines_w;
  for (const LineFeature& l : features.lines) {
    MarkingEdge e;
    e.a = world_from_body * l.p0;
    e.b = world_from_body * l.p1;
    e.normal = world_from_body.Rotate(l.normal);
    lines_w.push_back(e);
    const double len = e.Length();
    const int n = std::max(1, static_cast<int>(std::ceil(len / o_.sample_step_m)));
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector2d q = e.a + (k + 0.5) / n * (e.b - e.a);
      bool near = false, correct = false, close = false;
      edge_index_.Query(q, [&](int i) {
        const MarkingEdge& t = gt_.edges[i];
        const double d = t.Distance(q);
        if (d <= o_.false_line_distance_m) close = true;
        if (d > o_.precision_tolerance_m) return;
        near = true;
        if (t.normal.dot(e.normal) >= cos_normal) correct = true;
      });
      s.extracted_m += len / n;
      if (correct) s.correct_m += len / n;
      const int cam = stitcher_.OwnerAt(l.p0 + (k + 0.5) / n * (l.p1 - l.p0));
      if (cam >= 0 && cam < FrontEndScore::kMaxCameras) {
        s.extracted_camera_m[cam] += len / n;
        if (correct) s.correct_camera_m[cam] += len / n;
      }
      if (!near) {
        s.off_edge_m += len / n;
        if (NearViewBoundary(q, world_from_body)) s.artificial_edge_m += len / n;
      }
      if (!close) s.false_m += len / n;
    }
  }
  // Recall: sample visible true edges within the radius.
  const EdgeGridIndex line_index(lines_w, o_.recall_tolerance_m);
  const Eigen::Vector2d centre = world_from_body.translation();
  const double r = o_.recall_radius_m;
  for (const MarkingEdge& t : gt_.edges) {
    if (t.Distance(centre) > r) continue;
    const double len = t.Length();
    const int n = std::max(1, static_cast<int>(std::ceil(len / o_.sample_step_m)));
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector2d q = t.a + (k + 0.5) / n * (t.b - t.a);
      const double range = (q - centre).norm();
      if (range > r || !Visible(q, world_from_body)) continue;
      const int band = std::min(FrontEndScore::kRangeBands - 1,
                                static_cast<int>(range / r * FrontEndScore::kRangeBands));
      s.visible_m += len / n;
      s.visible_band_m[band] += len / n;
      bool found = false;
      line_index.Query(q, [&](int i) {
        if (!found && lines_w[i].Distance(q) <= o_.recall_tolerance_m &&
            lines_w[i].normal.dot(t.normal) >= cos_normal)
          found = true;
      });
      if (found) {
        s.recovered_m += len / n;
        s.recovered_band_m[band] += len / n;
      }
    }
  }
  total_.Add(s);
  return s;
}

}  // namespace lessmap
