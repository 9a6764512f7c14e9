#include "tests/bench/point_icp.h"

#include <cmath>
#include <limits>

#include <nanoflann.hpp>

namespace lessmap::bench {
namespace {

struct Cloud {
  std::vector<Eigen::Vector2d> pts;
  size_t kdtree_get_point_count() const { return pts.size(); }
  double kdtree_get_pt(size_t i, size_t d) const { return pts[i][static_cast<int>(d)]; }
  template <class B>
  bool kdtree_get_bbox(B&) const {
    return false;
  }
};
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>,
                                                 Cloud, 2, uint32_t>;

}  // namespace

struct PointIcpTarget::Impl {
  Cloud cloud;
  std::unique_ptr<Tree> tree;
};

PointIcpTarget::PointIcpTarget(const std::vector<ContourPoint>& points) : impl_(new Impl) {
  impl_->cloud.pts.reserve(points.size());
  for (const ContourPoint& p : points) impl_->cloud.pts.push_back(p.position);
  if (!points.empty())
    impl_->tree = std::make_unique<Tree>(2, impl_->cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16));
}
PointIcpTarget::~PointIcpTarget() = default;
PointIcpTarget::PointIcpTarget(PointIcpTarget&&) noexcept = default;

int PointIcpTarget::Nearest(const Eigen::Vector2d& p, double max_distance_m) const {
  if (!impl_->tree) return -1;
  uint32_t idx = 0;
  double d_sq = 0.0;
  nanoflann::KNNResultSet<double, uint32_t> rs(1);
  rs.init(&idx, &d_sq);
  const double q[2] = {p.x(), p.y()};
  impl_->tree->findNeighbors(rs, q, nanoflann::SearchParams(32, 0.f, false));
  if (rs.size() == 0 || d_sq > max_distance_m * max_distance_m) return -1;
  return static_cast<int>(idx);
}

const Eigen::Vector2d& PointIcpTarget::point(int i) const { return impl_->cloud.pts[i]; }

PointIcpResult PointToPointIcp(const std::vector<ContourPoint>& source,
                               const PointIcpTarget& target, const SE2& initial,
                               const RegistrationOptions& o) {
  PointIcpResult res;
  SE2 T = initial;
  const double decay =
      o.gate_shrink_iterations > 0
          ? std::pow(o.final_gate_m / o.initial_gate_m, 1.0 / o.gate_shrink_iterations)
          : 0.0;
  int iter = 0;
  for (; iter < o.max_iterations; ++iter) {
    const double gate = iter >= o.gate_shrink_iterations
                            ? o.final_gate_m
                            : std::max(o.final_gate_m, o.initial_gate_m * std::pow(decay, iter));
    // Correspondences (source point moved by T, nearest target point) and their centroids.
    Eigen::Vector2d ms = Eigen::Vector2d::Zero(), mt = Eigen::Vector2d::Zero();
    Eigen::Matrix2d cross = Eigen::Matrix2d::Zero();  // sum (q - mq)(t - mt)^T, via raw sums
    int n = 0;
    double sq = 0.0;
    for (const ContourPoint& sp : source) {
      const Eigen::Vector2d q = T * sp.position;
      const int j = target.Nearest(q, gate);
      if (j < 0) continue;
      const Eigen::Vector2d& t = target.point(j);
      ms += q;
      mt += t;
      cross.noalias() += q * t.transpose();
      sq += (t - q).squaredNorm();
      ++n;
    }
    res.num_inliers = n;
    if (n < 3) break;
    ms /= n;
    mt /= n;
    cross -= static_cast<double>(n) * ms * mt.transpose();
    // Closed-form 2D rotation (the SVD solution of Umeyama reduces to an atan2 in 2D).
    const double yaw = std::atan2(cross(0, 1) - cross(1, 0), cross(0, 0) + cross(1, 1));
    const SE2 R(0.0, 0.0, yaw);
    const SE2 step(mt - R.Rotate(ms), yaw);
    T = step * T;
    res.rms_m = std::sqrt(sq / n);
    if (gate <= o.final_gate_m && step.translation().norm() < o.convergence_translation_m &&
        std::abs(yaw) < o.convergence_yaw_rad) {
      res.converged = true;
      ++iter;
      break;
    }
  }
  res.iterations = iter;
  res.target_from_source = T;
  return res;
}

}  // namespace lessmap::bench
