// The only translation unit with Ceres autodiff cost functions for the pose graph.
#include "client_sdk/mapping/pose_graph.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <ceres/ceres.h>

namespace lessmap {
namespace {

template <typename T>
T WrapAngle(const T& a) {
  const T two_pi(2.0 * M_PI);
  return a - two_pi * ceres::floor((a + T(M_PI)) / two_pi);
}

// Residual r = sqrt_info * [R_a^T (p_b - p_a) - t_ab ; wrap(yaw_b - yaw_a - yaw_ab)].
class RelativePoseCost {
 public:
  RelativePoseCost(const SE2& a_T_b, const Eigen::Matrix3d& sqrt_information)
      : x_(a_T_b.x()), y_(a_T_b.y()), yaw_(a_T_b.yaw()), sqrt_info_(sqrt_information) {}

  template <typename T>
  bool operator()(const T* a, const T* b, T* residual) const {
    const T c = ceres::cos(a[2]), s = ceres::sin(a[2]);
    const T dx = b[0] - a[0], dy = b[1] - a[1];
    Eigen::Matrix<T, 3, 1> r;
    r(0) = c * dx + s * dy - T(x_);
    r(1) = -s * dx + c * dy - T(y_);
    r(2) = WrapAngle(b[2] - a[2] - T(yaw_));
    Eigen::Map<Eigen::Matrix<T, 3, 1>> out(residual);
    out = sqrt_info_.template cast<T>() * r;
    return true;
  }

  static ceres::CostFunction* Create(const SE2& a_T_b, const Eigen::Matrix3d& sqrt_info) {
    return new ceres::AutoDiffCostFunction<RelativePoseCost, 3, 3, 3>(
        new RelativePoseCost(a_T_b, sqrt_info));
  }

 private:
  double x_, y_, yaw_;
  Eigen::Matrix3d sqrt_info_;
};

// Residual r = wrap(yaw_b - yaw_a - delta) / sigma.
class RelativeYawCost {
 public:
  RelativeYawCost(double delta, double sigma) : delta_(delta), sigma_(sigma) {}
  template <typename T>
  bool operator()(const T* a, const T* b, T* residual) const {
    residual[0] = WrapAngle(b[2] - a[2] - T(delta_)) / T(sigma_);
    return true;
  }
  static ceres::CostFunction* Create(double delta, double sigma) {
    return new ceres::AutoDiffCostFunction<RelativeYawCost, 1, 3, 3>(new RelativeYawCost(delta, sigma));
  }

 private:
  double delta_, sigma_;
};

// Residual r = wrap(yaw_b - yaw_a - (delta + j * e)) / sigma, e the bias error state.
class RelativeYawBiasCost {
 public:
  RelativeYawBiasCost(double delta, double sigma, double j) : delta_(delta), sigma_(sigma), j_(j) {}
  template <typename T>
  bool operator()(const T* a, const T* b, const T* e, T* residual) const {
    residual[0] = WrapAngle(b[2] - a[2] - (T(delta_) + T(j_) * e[0])) / T(sigma_);
    return true;
  }
  static ceres::CostFunction* Create(double delta, double sigma, double j) {
    return new ceres::AutoDiffCostFunction<RelativeYawBiasCost, 1, 3, 3, 1>(
        new RelativeYawBiasCost(delta, sigma, j));
  }

 private:
  double delta_, sigma_, j_;
};

// Residual r = e / sigma: a zero-mean prior on one scalar state.
class ScalarPriorCost {
 public:
  explicit ScalarPriorCost(double sigma) : sigma_(sigma) {}
  template <typename T>
  bool operator()(const T* e, T* residual) const {
    residual[0] = e[0] / T(sigma_);
    return true;
  }
  static ceres::CostFunction* Create(double sigma) {
    return new ceres::AutoDiffCostFunction<ScalarPriorCost, 1, 1>(new ScalarPriorCost(sigma));
  }

 private:
  double sigma_;
};

// Residual r = sqrt_info * [p - p_meas ; wrap(yaw - yaw_meas)] (world frame).
class PosePriorCost {
 public:
  PosePriorCost(const SE2& pose, const Eigen::Matrix3d& sqrt_information)
      : x_(pose.x()), y_(pose.y()), yaw_(pose.yaw()), sqrt_info_(sqrt_information) {}
  template <typename T>
  bool operator()(const T* a, T* residual) const {
    Eigen::Matrix<T, 3, 1> r(a[0] - T(x_), a[1] - T(y_), WrapAngle(a[2] - T(yaw_)));
    Eigen::Map<Eigen::Matrix<T, 3, 1>> out(residual);
    out = sqrt_info_.template cast<T>() * r;
    return true;
  }
  static ceres::CostFunction* Create(const SE2& pose, const Eigen::Matrix3d& sqrt_info) {
    return new ceres::AutoDiffCostFunction<PosePriorCost, 3, 3>(new PosePriorCost(pose, sqrt_info));
  }

 private:
  double x_, y_, yaw_;
  Eigen::Matrix3d sqrt_info_;
};

Eigen::Matrix3d SqrtInformation(const Eigen::Matrix3d& covariance) {
  const Eigen::Matrix3d info = covariance.inverse();
  // Upper-triangular factor U with U^T U = info, so |U r|^2 = r^T info r.
  Eigen::LLT<Eigen::Matrix3d> llt(0.5 * (info + info.transpose()));
  return llt.matrixU();
}

}  // namespace

int PoseGraph::AddNode(const SE2& p) {
  nodes_.push_back({p.x(), p.y(), p.yaw()});
  return static_cast<int>(nodes_.size()) - 1;
}

void PoseGraph::AddOdometry(int from, int to, const SE2& m, const Eigen::Matrix3d& cov) {
  edges_.push_back({from, to, m, SqrtInformation(cov), false});
}

void PoseGraph::AddYaw(int from, int to, double delta, double sigma, int bias, double d_delta_d_bias) {
  yaw_edges_.push_back({from, to, delta, sigma, bias, d_delta_d_bias});
}

int PoseGraph::AddGyroBias(double prior_sigma) {
  biases_.push_back({0.0});
  bias_sigmas_.push_back(std::max(prior_sigma, 1e-9));
  return static_cast<int>(biases_.size()) - 1;
}

void PoseGraph::AddPrior(int node, const SE2& pose, const Eigen::Matrix3d& cov) {
  priors_.push_back({node, pose, SqrtInformation(cov)});
}

void PoseGraph::AddLoop(int from, int to, const SE2& m, const Eigen::Matrix3d& cov) {
  edges_.push_back({from, to, m, SqrtInformation(cov), true});
}

bool PoseGraph::SolveOnce(double loop_scale) {
  ceres::Problem problem;
  for (const Edge& e : edges_) {
    if (!e.active) continue;
    ceres::LossFunction* loss = e.loop ? new ceres::CauchyLoss(loop_scale) : nullptr;
    problem.AddResidualBlock(RelativePoseCost::Create(e.measurement, e.sqrt_information), loss,
                             nodes_[e.from].data(), nodes_[e.to].data());
  }
  for (const YawEdge& e : yaw_edges_) {
    if (e.bias < 0) {
      problem.AddResidualBlock(RelativeYawCost::Create(e.delta, e.sigma), nullptr,
                               nodes_[e.from].data(), nodes_[e.to].data());
    } else {
      problem.AddResidualBlock(RelativeYawBiasCost::Create(e.delta, e.sigma, e.d_delta_d_bias), nullptr,
                               nodes_[e.from].data(), nodes_[e.to].data(), biases_[e.bias].data());
    }
  }
  for (size_t i = 0; i < biases_.size(); ++i)
    if (problem.HasParameterBlock(biases_[i].data()))
      problem.AddResidualBlock(ScalarPriorCost::Create(bias_sigmas_[i]), nullptr, biases_[i].data());
  for (const PriorEdge& e : priors_)
    problem.AddResidualBlock(PosePriorCost::Create(e.pose, e.sqrt_information), nullptr,
                             nodes_[e.node].data());
  // Gauge freedom: relative factors alone leave the whole graph free to move, so without
  // absolute priors node 0 is held fixed; it defines the map frame.
  if (priors_.empty() && problem.HasParameterBlock(nodes_[0].data()))
    problem.SetParameterBlockConstant(nodes_[0].data());
  for (int c : constant_)
    if (problem.HasParameterBlock(nodes_[c].data())) problem.SetParameterBlockConstant(nodes_[c].data());
  ceres::Solver::Options so;
  so.max_num_iterations = options_.max_iterations;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  for (auto& n : nodes_) n[2] = std::remainder(n[2], 2.0 * M_PI);
  return summary.IsSolutionUsable();
}

bool PoseGraph::Optimize(std::vector<LoopReport>* loops) {
  if (nodes_.empty()) return true;
  // Graduated non-convexity: a wide robust kernel first, so true loops far from the drifted
  // initial guess still pull the graph into their basin, then narrower ones, so a loop that
  // disagrees with odometry and the other loops loses its weight.
  for (double scale = options_.loop_loss_scale_initial; scale > options_.loop_loss_scale;
       scale *= 0.25)
    if (!SolveOnce(scale)) return false;
  if (!SolveOnce(options_.loop_loss_scale)) return false;
  if (loops) {
    loops->clear();
    for (const Edge& e : edges_) {
      if (!e.loop || !e.active) continue;
      double r[3];
      RelativePoseCost cost(e.measurement, e.sqrt_information);
      cost(nodes_[e.from].data(), nodes_[e.to].data(), r);
      LoopReport rep;
      rep.from = e.from;
      rep.to = e.to;
      rep.chi2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
      rep.rejected = rep.chi2 > options_.loop_reject_chi2;
      loops->push_back(rep);
    }
  }
  return true;
}

bool PoseGraph::OptimizeRejectingOutliers(std::vector<LoopReport>* loops) {
  std::vector<LoopReport> reports;
  // Every loop is judged again on each solve: one rejected while the graph was still far off
  // (an early solve, before later loops and factors arrived) gets its vote back.
  for (Edge& e : edges_)
    if (e.loop) e.active = true;
  const std::vector<std::array<double, 3>> initial = nodes_;
  const std::vector<std::array<double, 1>> initial_biases = biases_;
  if (!Optimize(&reports)) return false;
  bool any = false;
  for (const auto& r : reports) {
    if (!r.rejected) continue;
    for (Edge& e : edges_)
      if (e.loop && e.active && e.from == r.from && e.to == r.to) e.active = false;
    any = true;
  }
  if (any) {
    // Restart from the initial guess so the outlier's pull leaves no trace.
    nodes_ = initial;
    biases_ = initial_biases;
    std::vector<LoopReport> second;
    if (!Optimize(&second)) return false;
  }
  if (loops) *loops = reports;
  return true;
}

}  // namespace lessmap
