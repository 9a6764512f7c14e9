#include "common/eval/trajectory_metrics.h"

#include <algorithm>
#include <cmath>

#include <Eigen/SVD>

namespace lessmap {

namespace {

Similarity2D Umeyama2D(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b,
                       bool with_scale) {
  const size_t n = std::min(a.size(), b.size());
  if (n == 0) return {};
  Eigen::Vector2d ma = Eigen::Vector2d::Zero(), mb = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < n; ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= n;
  mb /= n;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (size_t i = 0; i < n; ++i) cov += (b[i] - mb) * (a[i] - ma).transpose();
  Eigen::JacobiSVD<Eigen::Matrix2d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix2d s = Eigen::Matrix2d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) s(1, 1) = -1;
  const Eigen::Matrix2d r = svd.matrixU() * s * svd.matrixV().transpose();
  Similarity2D out;
  if (with_scale) {
    double var_a = 0.0;
    for (size_t i = 0; i < n; ++i) var_a += (a[i] - ma).squaredNorm();
    if (var_a > 0.0) out.scale = (svd.singularValues().asDiagonal() * s).trace() / var_a;
  }
  out.rigid = SE2(mb - out.scale * (r * ma), std::atan2(r(1, 0), r(0, 0)));
  return out;
}

}  // namespace

SE2 AlignPoints2D(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
  return Umeyama2D(a, b, false).rigid;
}

Similarity2D AlignPoints2DSimilarity(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
  return Umeyama2D(a, b, true);
}

absl::StatusOr<TrajectoryErrors> EvaluateTrajectory(const std::vector<StampedPose>& est,
                                                    const std::vector<StampedPose>& gt,
                                                    const TrajectoryEvalOptions& o) {
  if (gt.empty()) return absl::InvalidArgumentError("ground-truth trajectory is empty");
  std::vector<SE2> e, g;
  size_t j = 0;
  for (const auto& p : est) {
    while (j + 1 < gt.size() && gt[j + 1].timestamp_ns <= p.timestamp_ns) ++j;
    size_t best = j;
    if (j + 1 < gt.size() && std::llabs(gt[j + 1].timestamp_ns - p.timestamp_ns) <
                                 std::llabs(gt[j].timestamp_ns - p.timestamp_ns))
      best = j + 1;
    if (std::llabs(gt[best].timestamp_ns - p.timestamp_ns) > o.max_time_diff_ns) continue;
    e.push_back(p.Planar());
    g.push_back(gt[best].Planar());
  }
  if (e.size() < 2)
    return absl::InvalidArgumentError("fewer than two estimated poses match ground truth in time");
  TrajectoryErrors r;
  r.matched = e.size();
  if (o.align) {
    std::vector<Eigen::Vector2d> pa, pb;
    for (size_t i = 0; i < e.size(); ++i) {
      pa.push_back(e[i].translation());
      pb.push_back(g[i].translation());
    }
    r.alignment = AlignPoints2D(pa, pb);
  }
  double se = 0.0, sy = 0.0, sum = 0.0;
  for (size_t i = 0; i < e.size(); ++i) {
    const SE2 ea = r.alignment * e[i];
    const double d = (ea.translation() - g[i].translation()).norm();
    const double dy = NormalizeAngle(ea.yaw() - g[i].yaw());
    se += d * d;
    sy += dy * dy;
    sum += d;
    r.ate_max_m = std::max(r.ate_max_m, d);
    if (i > 0) r.length_m += (g[i].translation() - g[i - 1].translation()).norm();
  }
  r.ate_rmse_m = std::sqrt(se / e.size());
  r.ate_mean_m = sum / e.size();
  r.yaw_rmse_rad = std::sqrt(sy / e.size());
  // RPE over segments of rpe_delta_m of ground-truth travel.
  std::vector<double> dist(g.size(), 0.0);
  for (size_t i = 1; i < g.size(); ++i)
    dist[i] = dist[i - 1] + (g[i].translation() - g[i - 1].translation()).norm();
  double st = 0.0, syaw = 0.0;
  size_t n = 0, k = 0;
  for (size_t i = 0; i < g.size(); ++i) {
    while (k < g.size() && dist[k] - dist[i] < o.rpe_delta_m) ++k;
    if (k >= g.size()) break;
    const SE2 dg = g[i].inverse() * g[k];
    const SE2 de = e[i].inverse() * e[k];
    const SE2 err = dg.inverse() * de;
    st += err.translation().squaredNorm();
    syaw += err.yaw() * err.yaw();
    ++n;
  }
  if (n > 0) {
    r.rpe_trans_rmse_m = std::sqrt(st / n);
    r.rpe_yaw_rmse_rad = std::sqrt(syaw / n);
  }
  return r;
}

}  // namespace lessmap
