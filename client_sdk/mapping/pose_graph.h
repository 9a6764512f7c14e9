// SE(2) pose graph (DESIGN.md section 9): keyframe poses world_from_keyframe linked by
// odometry factors (fused registration + wheel/gyro), IMU yaw factors (preintegrated gyro)
// and loop-closure factors with a robust loss. Solved with Ceres; the first pose is fixed.
// Not thread safe: one owner builds and solves it.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/se2.h"

namespace lessmap {

struct PoseGraphOptions {
  int max_iterations = 50;
  // Cauchy scale on whitened loop residuals (sigma units), annealed from the initial value
  // down to the final one (graduated non-convexity).
  double loop_loss_scale_initial = 64.0;
  double loop_loss_scale = 1.0;
  // A loop whose whitened residual norm after solving exceeds this is reported as rejected
  // (chi-square with 3 DOF: 16.3 is the 99.9% quantile).
  double loop_reject_chi2 = 16.3;
};

struct LoopReport {
  int from = 0, to = 0;
  double chi2 = 0.0;  // whitened squared residual after the solve
  bool rejected = false;
};

class PoseGraph {
 public:
  explicit PoseGraph(PoseGraphOptions options = {}) : options_(options) {}

  // Adds a node with an initial estimate; returns its index.
  int AddNode(const SE2& world_from_node);
  // Relative measurement from_T_to with its 3x3 covariance (x, y, yaw).
  void AddOdometry(int from, int to, const SE2& from_T_to, const Eigen::Matrix3d& covariance);
  // Relative yaw from preintegrated gyro between two nodes. With `bias` (an index from
  // AddGyroBias) the measurement is corrected by that bias error state:
  // delta + d_delta_d_bias * e (the preintegration's Jacobian, -interval).
  void AddYaw(int from, int to, double delta_yaw, double sigma_rad, int bias = -1,
              double d_delta_d_bias = 0.0);
  // A gyro-bias error state (rad/s) shared by the yaw factors integrated with one bias
  // estimate: that error is common to all of them, not independent per factor. Zero-mean
  // prior of `prior_sigma`. Returns its index.
  int AddGyroBias(double prior_sigma_radps);
  double gyro_bias(int i) const { return biases_[i][0]; }
  // A loop closure (robust loss); the same parameterization as odometry.
  void AddLoop(int from, int to, const SE2& from_T_to, const Eigen::Matrix3d& covariance);

  // An absolute pose measurement of a node (frame-to-map localization) with its covariance.
  void AddPrior(int node, const SE2& world_from_node, const Eigen::Matrix3d& covariance);
  // Holds a node fixed (older states of a sliding window).
  void SetConstant(int node) { constant_.push_back(node); }

  // Optimizes the nodes. Without priors node 0 is held fixed: the gauge freedom of SE(2) has
  // to be removed, and the map frame is defined by the first keyframe. With priors the
  // graph is anchored by them. Returns false if Ceres failed.
  bool Optimize(std::vector<LoopReport>* loops = nullptr);
  // Solves with every loop, removes the loops that solve reports rejected and solves again
  // from the same start. Loops removed by an earlier call take part again.
  bool OptimizeRejectingOutliers(std::vector<LoopReport>* loops = nullptr);

  size_t num_nodes() const { return nodes_.size(); }
  SE2 node(int i) const { return SE2(nodes_[i][0], nodes_[i][1], nodes_[i][2]); }
  void set_node(int i, const SE2& p) { nodes_[i] = {p.x(), p.y(), p.yaw()}; }

 private:
  bool SolveOnce(double loop_scale);

  struct Edge {
    int from, to;
    SE2 measurement;
    Eigen::Matrix3d sqrt_information;
    bool loop;
    bool active = true;
  };
  struct YawEdge {
    int from, to;
    double delta, sigma;
    int bias;
    double d_delta_d_bias;
  };
  struct PriorEdge {
    int node;
    SE2 pose;
    Eigen::Matrix3d sqrt_information;
  };

  PoseGraphOptions options_;
  std::vector<std::array<double, 3>> nodes_;
  std::vector<Edge> edges_;
  std::vector<YawEdge> yaw_edges_;
  std::vector<std::array<double, 1>> biases_;
  std::vector<double> bias_sigmas_;
  std::vector<PriorEdge> priors_;
  std::vector<int> constant_;
};

}  // namespace lessmap
