#include "common/registration/point_to_line.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <nanoflann.hpp>

#include "common/registration/point_grid.h"
#include "common/registration/segment_index.h"

namespace lessmap {
namespace {

// nanoflann adaptor over a vector of 2D points.
struct PointCloud2d {
  std::vector<Eigen::Vector2d> pts;
  size_t kdtree_get_point_count() const { return pts.size(); }
  double kdtree_get_pt(size_t i, size_t dim) const { return pts[i][static_cast<int>(dim)]; }
  template <class Bbox>
  bool kdtree_get_bbox(Bbox&) const {
    return false;
  }
};
using KdTree2d = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<double, PointCloud2d>, PointCloud2d, 2, uint32_t>;

// A nanoflann result set: the single nearest point within a radius (squared distances).
class NearestWithin {
 public:
  explicit NearestWithin(double max_sq) : worst_(max_sq) {}
  bool addPoint(double dist_sq, uint32_t index) {
    if (dist_sq < worst_) {
      worst_ = dist_sq;
      index_ = index;
      found_ = true;
    }
    return true;
  }
  double worstDist() const { return worst_; }
  bool full() const { return found_; }
  bool found() const { return found_; }
  uint32_t index() const { return index_; }

 private:
  double worst_;
  uint32_t index_ = 0;
  bool found_ = false;
};

inline Eigen::Vector2d Perp(const Eigen::Vector2d& v) { return Eigen::Vector2d(-v.y(), v.x()); }

// Huber weight for iteratively reweighted least squares.
inline double HuberWeight(double r, double delta) {
  const double a = std::abs(r);
  return a <= delta ? 1.0 : delta / a;
}

// Inverse of a symmetric PSD 3x3 with eigenvalues floored (so a null direction gives a huge
// variance instead of inf/NaN).
Eigen::Matrix3d FlooredInverse(const Eigen::Matrix3d& info) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(info);
  const Eigen::Vector3d ev = es.eigenvalues();
  const double floor_value = std::max(1e-12, 1e-12 * std::abs(ev.maxCoeff()));
  Eigen::Vector3d inv;
  for (int i = 0; i < 3; ++i) inv[i] = 1.0 / std::max(ev[i], floor_value);
  return es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
}

}  // namespace

struct RegistrationTarget::Impl {
  std::vector<LineFeature> lines;
  SegmentIndex segments;  // lines-only targets
  // Frame targets: contour points, each point's contour group, CSR lines per group.
  bool frame_mode = false;
  PointCloud2d cloud;
  std::unique_ptr<KdTree2d> tree;  // when options ask for the kd-tree
  PointGrid grid;                  // otherwise
  std::vector<int32_t> point_group;  // compact contour index, -1 when unknown
  std::vector<int32_t> point_line;   // the point's own line id (fallback), -1 if none
  // Grid labels: the group when >= 0, else -2 - (the point's own line).
  std::vector<int32_t> group_begin;  // size groups + 1
  std::vector<int32_t> group_lines;

  // Association geometry of each line in one compact record (one cache line per candidate).
  struct AssocLine {
    Eigen::Vector2d p0, dir, normal;
    double len;
  };
  std::vector<AssocLine> assoc_lines;

  void BuildAssocLines() {
    assoc_lines.clear();
    assoc_lines.reserve(lines.size());
    for (const LineFeature& l : lines) {
      const Eigen::Vector2d d = l.p1 - l.p0;
      const double len = d.norm();
      const Eigen::Vector2d dir = len > 1e-12 ? Eigen::Vector2d(d / len) : Eigen::Vector2d::UnitX();
      assoc_lines.push_back({l.p0, dir, l.normal, len});
    }
  }

  // Picks among `candidates` the line with the least point-to-segment distance whose normal
  // agrees with `n`. Returns -1 when none agrees.
  template <class It>
  int PickLine(It begin, It end, const Eigen::Vector2d& p, const Eigen::Vector2d& n,
               double min_normal_cos, double* best_sq) const {
    int best = -1;
    *best_sq = std::numeric_limits<double>::max();
    for (It it = begin; it != end; ++it) {
      const AssocLine& l = assoc_lines[*it];
      if (l.normal.dot(n) < min_normal_cos) continue;
      const Eigen::Vector2d rel = p - l.p0;
      const double u = std::clamp(l.dir.dot(rel), 0.0, l.len);
      const double d_sq = (rel - u * l.dir).squaredNorm();
      if (d_sq < *best_sq) {
        *best_sq = d_sq;
        best = *it;
      }
    }
    return best;
  }
};

const std::vector<LineFeature>& RegistrationTarget::lines() const {
  static const std::vector<LineFeature> kEmpty;
  return impl_ ? impl_->lines : kEmpty;
}

RegistrationTarget RegistrationTarget::FromFrame(const FrameFeatures& frame,
                                                 const RegistrationTargetOptions& options) {
  auto impl = std::make_shared<Impl>();
  impl->frame_mode = true;
  impl->lines = frame.lines;
  // Segment geometry only (no hash needed for frame targets: candidates come from contours).
  impl->BuildAssocLines();
  // Compact contour ids over lines.
  std::unordered_map<int32_t, int32_t> group_of_contour;
  std::vector<int32_t> line_group(impl->lines.size(), -1);
  for (size_t i = 0; i < impl->lines.size(); ++i) {
    const int32_t cid = impl->lines[i].contour_id;
    if (cid < 0) continue;
    auto it = group_of_contour.emplace(cid, static_cast<int32_t>(group_of_contour.size())).first;
    line_group[i] = it->second;
  }
  const int32_t groups = static_cast<int32_t>(group_of_contour.size());
  impl->group_begin.assign(groups + 1, 0);
  for (int32_t g : line_group)
    if (g >= 0) ++impl->group_begin[g + 1];
  for (int32_t g = 0; g < groups; ++g) impl->group_begin[g + 1] += impl->group_begin[g];
  impl->group_lines.resize(impl->group_begin[groups]);
  std::vector<int32_t> fill(impl->group_begin.begin(), impl->group_begin.end() - 1);
  for (size_t i = 0; i < line_group.size(); ++i)
    if (line_group[i] >= 0) impl->group_lines[fill[line_group[i]]++] = static_cast<int32_t>(i);

  const int32_t num_lines = static_cast<int32_t>(impl->lines.size());
  impl->cloud.pts.reserve(frame.points.size());
  impl->point_group.reserve(frame.points.size());
  impl->point_line.reserve(frame.points.size());
  for (const ContourPoint& p : frame.points) {
    auto it = group_of_contour.find(p.contour_id);
    const int32_t g = it == group_of_contour.end() ? -1 : it->second;
    const int32_t l = (p.line_id >= 0 && p.line_id < num_lines) ? p.line_id : -1;
    if (g < 0 && l < 0) continue;  // a point that leads to no line is useless as a target
    impl->cloud.pts.push_back(p.position);
    impl->point_group.push_back(g);
    impl->point_line.push_back(l);
  }
  if (options.nearest_index == RegistrationTargetOptions::NearestIndex::kGrid) {
    std::vector<int32_t> labels(impl->cloud.pts.size());
    for (size_t i = 0; i < labels.size(); ++i)
      labels[i] = impl->point_group[i] >= 0 ? impl->point_group[i] : -2 - impl->point_line[i];
    impl->grid.Build(impl->cloud.pts, options.point_grid_cell_m, &labels);
  } else if (!impl->cloud.pts.empty()) {
    impl->tree = std::make_unique<KdTree2d>(2, impl->cloud,
                                            nanoflann::KDTreeSingleIndexAdaptorParams(16));
  }
  RegistrationTarget t;
  t.impl_ = std::move(impl);
  return t;
}

RegistrationTarget RegistrationTarget::FromLines(std::vector<LineFeature> lines,
                                                 const RegistrationTargetOptions& options) {
  auto impl = std::make_shared<Impl>();
  impl->lines = std::move(lines);
  impl->segments.Build(impl->lines, options.line_hash_cell_m, options.max_query_distance_m,
                       /*build_hash=*/true);
  impl->BuildAssocLines();
  RegistrationTarget t;
  t.impl_ = std::move(impl);
  return t;
}

int RegistrationTarget::Associate(const Eigen::Vector2d& p, const Eigen::Vector2d& n,
                                  double max_distance_m, double min_normal_cos) const {
  if (!impl_) return -1;
  const Impl& im = *impl_;
  double best_sq = 0.0;
  if (!im.frame_mode) {
    const SegmentIndex::Range cands = im.segments.Candidates(p);
    const int best = im.PickLine(cands.begin, cands.end, p, n, min_normal_cos, &best_sq);
    return (best >= 0 && best_sq <= max_distance_m * max_distance_m) ? best : -1;
  }
  // Nearest target contour point -> its contour -> that contour's best line (paper III-D).
  int32_t g = -1, l = -1;
  if (im.tree) {
    NearestWithin result(max_distance_m * max_distance_m);
    const double query[2] = {p.x(), p.y()};
    im.tree->findNeighbors(result, query, nanoflann::SearchParams(32, 0.f, false));
    if (!result.found()) return -1;
    g = im.point_group[result.index()];
    l = im.point_line[result.index()];
  } else {
    const int32_t label = im.grid.NearestLabel(p, max_distance_m);
    if (label == PointGrid::kNoPoint) return -1;
    if (label >= 0) {
      g = label;
    } else {
      l = -2 - label;
    }
  }
  if (g >= 0) {
    const int32_t* b = im.group_lines.data() + im.group_begin[g];
    const int32_t* e = im.group_lines.data() + im.group_begin[g + 1];
    return im.PickLine(b, e, p, n, min_normal_cos, &best_sq);
  }
  return im.PickLine(&l, &l + 1, p, n, min_normal_cos, &best_sq);
}

RegistrationResult Register(const std::vector<ContourPoint>& source_points,
                            const RegistrationTarget& target, const SE2& initial_target_from_source,
                            const RegistrationOptions& o, const RegistrationPrior* prior) {
  RegistrationResult result;
  result.target_from_source = initial_target_from_source;
  const size_t n_src = source_points.size();
  if (n_src == 0 || target.empty()) return result;
  const std::vector<LineFeature>& lines = target.lines();

  // Spread of the source (yaw scaling for the degeneracy test) and its reach (how far a yaw
  // step moves a point).
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  double reach = 0.0;
  for (const ContourPoint& p : source_points) {
    centroid += p.position;
    reach = std::max(reach, p.position.norm());
  }
  centroid /= static_cast<double>(n_src);
  double spread_sq = 0.0;
  for (const ContourPoint& p : source_points) spread_sq += (p.position - centroid).squaredNorm();
  const double spread = std::max(0.1, std::sqrt(spread_sq / static_cast<double>(n_src)));

  // Parameters (x, y, spread * yaw) make the Hessian's eigenvalues comparable in units.
  const Eigen::Matrix3d S = Eigen::Vector3d(1.0, 1.0, 1.0 / spread).asDiagonal();
  const double min_normal_cos = o.use_normals ? std::cos(o.max_normal_angle_rad) : -2.0;
  const double inv_sigma_sq = 1.0 / (o.residual_sigma_m * o.residual_sigma_m);
  const double gate_decay =
      o.gate_shrink_iterations > 0
          ? std::pow(o.final_gate_m / o.initial_gate_m, 1.0 / o.gate_shrink_iterations)
          : 0.0;

  std::vector<int32_t> assoc(n_src, -1);  // the only allocation: one per call
  Eigen::Vector3d x = initial_target_from_source.ToVector();
  Eigen::Vector3d x_assoc = x;
  bool have_assoc = false;

  // Accumulates the data term J^T W J, J^T W r at pose `x` with distance gate `gate`.
  struct Accum {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    double cost = 0.0;    // sum w r^2
    double sq_sum = 0.0;  // sum r^2 (unweighted)
    int inliers = 0;
  };
  auto accumulate = [&](const Eigen::Vector3d& pose, double gate, bool reassociate) {
    Accum a;
    const double c = std::cos(pose.z()), s = std::sin(pose.z());
    Eigen::Matrix2d rot;
    rot << c, -s, s, c;
    const Eigen::Vector2d t = pose.head<2>();
    for (size_t i = 0; i < n_src; ++i) {
      const ContourPoint& sp = source_points[i];
      const Eigen::Vector2d rp = rot * sp.position;
      const Eigen::Vector2d q = rp + t;
      const Eigen::Vector2d nq = rot * sp.normal;
      if (reassociate) assoc[i] = target.Associate(q, nq, o.initial_gate_m, min_normal_cos);
      const int32_t li = assoc[i];
      if (li < 0) continue;
      const LineFeature& line = lines[li];
      if (line.normal.dot(nq) < min_normal_cos) continue;  // cached line may be stale
      // Signed point-to-line distance along the line normal.
      const double r = line.normal.dot(q - line.p0);
      if (std::abs(r) > gate) continue;
      const double w = static_cast<double>(sp.confidence) * static_cast<double>(line.confidence) *
                       HuberWeight(r, o.huber_delta_m);
      if (w <= 0.0) continue;
      // d r / d(x, y, yaw): n^T, n^T * (dR/dyaw) p = n^T perp(R p).
      const Eigen::Vector3d J(line.normal.x(), line.normal.y(), line.normal.dot(Perp(rp)));
      a.H.noalias() += (w * J) * J.transpose();
      a.g.noalias() += (w * r) * J;
      a.cost += w * r * r;
      a.sq_sum += r * r;
      ++a.inliers;
    }
    return a;
  };

  const Eigen::Vector3d x_prior =
      prior ? prior->target_from_source.ToVector() : Eigen::Vector3d::Zero();
  double gate = o.initial_gate_m;
  int iter = 0;
  bool converged = false;
  for (; iter < o.max_iterations; ++iter) {
    gate = std::max(o.final_gate_m, o.initial_gate_m * std::pow(gate_decay, iter));
    if (iter >= o.gate_shrink_iterations) gate = o.final_gate_m;
    const double moved =
        (x.head<2>() - x_assoc.head<2>()).norm() + reach * std::abs(NormalizeAngle(x.z() - x_assoc.z()));
    const bool reassociate = !have_assoc || moved > o.reassociate_motion_m;
    if (reassociate) {
      x_assoc = x;
      have_assoc = true;
      ++result.association_rounds;
    }
    const Accum a = accumulate(x, gate, reassociate);
    if (a.inliers < 3 && !prior) break;
    Eigen::Vector3d dx;
    if (prior) {
      Eigen::Matrix3d H = a.H * inv_sigma_sq;
      Eigen::Vector3d g = a.g * inv_sigma_sq;
      Eigen::Vector3d e = x - x_prior;
      e.z() = NormalizeAngle(e.z());
      H += prior->information;
      g += prior->information * e;
      H.diagonal().array() += 1e-9 * std::max(1e-12, H.trace());
      dx = -H.ldlt().solve(g);
    } else {
      // Without a prior, a (near-)degenerate direction is left where the initial guess put
      // it: the step is solved only in the well-observed eigen-directions of the scaled
      // Hessian (solution remapping), so noise cannot drag the pose along a corridor.
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S * a.H * S);
      const Eigen::Vector3d ev = es.eigenvalues();
      const Eigen::Vector3d gs = S * a.g;
      Eigen::Vector3d dxs = Eigen::Vector3d::Zero();
      for (int k = 0; k < 3; ++k) {
        if (ev[k] <= 0.0 || ev[k] < o.degeneracy_eigen_ratio * ev[2]) continue;
        const Eigen::Vector3d v = es.eigenvectors().col(k);
        dxs -= (v.dot(gs) / ev[k]) * v;
      }
      dx = S * dxs;
    }
    if (!dx.allFinite()) break;
    x += dx;
    x.z() = NormalizeAngle(x.z());
    if (gate <= o.final_gate_m && dx.head<2>().norm() < o.convergence_translation_m &&
        std::abs(dx.z()) < o.convergence_yaw_rad) {
      converged = true;
      ++iter;
      break;
    }
  }

  // Final evaluation at the estimate with the final gate: inliers, residual variance,
  // information, degeneracy.
  const double moved =
      (x.head<2>() - x_assoc.head<2>()).norm() + reach * std::abs(NormalizeAngle(x.z() - x_assoc.z()));
  const bool reassociate_final = moved > o.reassociate_motion_m;
  result.association_rounds += reassociate_final;
  const Accum a = accumulate(x, o.final_gate_m, reassociate_final);
  result.target_from_source = SE2::FromVector(x);
  result.iterations = iter;
  result.num_inliers = a.inliers;
  result.inlier_ratio = static_cast<double>(a.inliers) / static_cast<double>(n_src);
  result.rms_m = a.inliers > 0 ? std::sqrt(a.sq_sum / a.inliers) : 0.0;
  result.converged = converged && a.inliers >= o.min_inliers;

  // Unit-weight residual variance (floored at 1 mm: synthetic data can be near exact).
  const double dof = std::max(1, a.inliers - 3);
  const double sigma_sq = std::max(1e-6, a.cost / dof);
  result.information = a.H / sigma_sq;
  Eigen::Matrix3d posterior = result.information;
  if (prior) posterior += prior->information;
  result.covariance = FlooredInverse(posterior);

  // Degeneracy on the data Hessian with yaw expressed as arc length at the source spread.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S * a.H * S);
  const Eigen::Vector3d ev = es.eigenvalues();  // ascending
  if (ev[2] <= 0.0 || ev[0] < o.degeneracy_eigen_ratio * ev[2]) {
    result.degenerate = true;
    result.degenerate_direction = (S * es.eigenvectors().col(0)).normalized();
  }
  return result;
}

std::vector<ContourPoint> PointsAlongLines(const std::vector<LineFeature>& lines, double spacing_m) {
  std::vector<ContourPoint> out;
  for (size_t i = 0; i < lines.size(); ++i) {
    const LineFeature& l = lines[i];
    const int n = std::max(2, static_cast<int>(std::ceil(l.Length() / spacing_m)) + 1);
    for (int k = 0; k < n; ++k) {
      ContourPoint p;
      p.position = l.p0 + (l.p1 - l.p0) * (static_cast<double>(k) / (n - 1));
      p.normal = l.normal;
      p.contour_id = static_cast<int32_t>(i);
      p.line_id = static_cast<int32_t>(i);
      p.confidence = l.confidence;
      out.push_back(p);
    }
  }
  return out;
}

}  // namespace lessmap
