// The one translation unit with Ceres autodiff for the extrinsic refinement.
#include "client_sdk/calibration/extrinsic_refinement.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <memory>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/geometry/se2.h"
#include "common/registration/point_grid.h"

namespace lessmap {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
constexpr int kNumLabels = 2;  // white, yellow
// Target points are indexed per label and per normal direction (bins of 45 deg), so the
// nearest point found is on the same side of a stripe as the source point, not the stripe's
// other edge 10-20 cm away. The normal gate (< 45 deg) needs the bin and its two neighbours.
constexpr int kNormalBins = 8;
constexpr int kNumGrids = kNumLabels * kNormalBins;

int NormalBin(const Eigen::Vector2d& n) {
  const int b = static_cast<int>(std::floor((std::atan2(n.y(), n.x()) + M_PI) / (2.0 * M_PI / kNormalBins)));
  return ((b % kNormalBins) + kNormalBins) % kNormalBins;
}
// A correction may lose at most this fraction of the written rig's matches and still count.
constexpr double kInlierLossTolerance = 0.02;

int LabelSlot(Label l) { return l == Label::kYellowPaint ? 1 : 0; }

// Ground point of camera ray `ray` (camera frame) under the correction `delta` (rotation
// vector, then the camera's height change): p' = t + s R Exp(delta) ray,
// s = -(t_z + delta[3]) / (R Exp(delta) ray)_z.
template <typename T>
void CorrectedGroundPoint(const Eigen::Matrix3d& r, const Eigen::Vector3d& t,
                          const Eigen::Vector3d& ray, const T* delta, T out[2]) {
  const T ray_t[3] = {T(ray.x()), T(ray.y()), T(ray.z())};
  T er[3];
  ceres::AngleAxisRotatePoint(delta, ray_t, er);
  T d[3];
  for (int i = 0; i < 3; ++i) d[i] = r(i, 0) * er[0] + r(i, 1) * er[1] + r(i, 2) * er[2];
  const T s = -(T(t.z()) + delta[3]) / d[2];
  out[0] = T(t.x()) + s * d[0];
  out[1] = T(t.y()) + s * d[1];
}

struct CameraGeometry {
  Eigen::Matrix3d r;  // body_from_camera rotation (written)
  Eigen::Vector3d t;  // camera centre in B
};

// residual = n_l . (T_k p_i'(delta_i) - T_l p_j'(delta_j)) / sigma, with n_l the target
// point's normal rotated into the common frame by T_l: point i of frame k onto the tangent
// line through its match j in frame l.
struct PointToLineCost {
  PointToLineCost(const CameraGeometry& ci, const Eigen::Vector3d& ray_i, const CameraGeometry& cj,
                  const Eigen::Vector3d& ray_j, const Eigen::Vector2d& normal_j, double inv_sigma)
      : ci_(ci), cj_(cj), ray_i_(ray_i), ray_j_(ray_j), normal_j_(normal_j), inv_sigma_(inv_sigma) {}

  template <typename T>
  bool Evaluate(const T* pose_k, const T* pose_l, const T* delta_i, const T* delta_j,
                T* residual) const {
    T gi[2], gj[2];
    CorrectedGroundPoint(ci_.r, ci_.t, ray_i_, delta_i, gi);
    CorrectedGroundPoint(cj_.r, cj_.t, ray_j_, delta_j, gj);
    const T ck = cos(pose_k[2]), sk = sin(pose_k[2]);
    const T cl = cos(pose_l[2]), sl = sin(pose_l[2]);
    const T wi_x = ck * gi[0] - sk * gi[1] + pose_k[0];
    const T wi_y = sk * gi[0] + ck * gi[1] + pose_k[1];
    const T wj_x = cl * gj[0] - sl * gj[1] + pose_l[0];
    const T wj_y = sl * gj[0] + cl * gj[1] + pose_l[1];
    const T n_x = cl * normal_j_.x() - sl * normal_j_.y();
    const T n_y = sl * normal_j_.x() + cl * normal_j_.y();
    residual[0] = inv_sigma_ * (n_x * (wi_x - wj_x) + n_y * (wi_y - wj_y));
    return true;
  }

  CameraGeometry ci_, cj_;
  Eigen::Vector3d ray_i_, ray_j_;
  Eigen::Vector2d normal_j_;
  double inv_sigma_;
};

// Two cameras: both corrections are parameter blocks.
struct CrossCameraCost : PointToLineCost {
  using PointToLineCost::PointToLineCost;
  template <typename T>
  bool operator()(const T* pk, const T* pl, const T* di, const T* dj, T* res) const {
    return Evaluate(pk, pl, di, dj, res);
  }
};
// One camera (Ceres forbids a block twice in one residual).
struct SameCameraCost : PointToLineCost {
  using PointToLineCost::PointToLineCost;
  template <typename T>
  bool operator()(const T* pk, const T* pl, const T* d, T* res) const {
    return Evaluate(pk, pl, d, d, res);
  }
};

// Wheel + gyro preintegration between frames k and l:
// residual = L^T ((T_k^-1 T_l) - (delta + J_b * bias)), yaw wrapped; L L^T = information.
struct OdometryCost {
  OdometryCost(const PreintegratedMotion& m, const Eigen::Matrix3d& sqrt_info)
      : meas_(m.delta.ToVector()), jb_(m.d_delta_d_bias), sqrt_info_(sqrt_info) {}
  template <typename T>
  bool operator()(const T* pk, const T* pl, const T* bias, T* res) const {
    const T c = cos(pk[2]), s = sin(pk[2]);
    const T dx = pl[0] - pk[0], dy = pl[1] - pk[1];
    T e[3];
    e[0] = c * dx + s * dy - (meas_.x() + jb_.x() * bias[0]);
    e[1] = -s * dx + c * dy - (meas_.y() + jb_.y() * bias[0]);
    const T dyaw = pl[2] - pk[2] - (meas_.z() + jb_.z() * bias[0]);
    e[2] = atan2(sin(dyaw), cos(dyaw));
    for (int i = 0; i < 3; ++i)
      res[i] = sqrt_info_(i, 0) * e[0] + sqrt_info_(i, 1) * e[1] + sqrt_info_(i, 2) * e[2];
    return true;
  }
  Eigen::Vector3d meas_, jb_;
  Eigen::Matrix3d sqrt_info_;
};

// Zero-mean prior on one camera's correction: rotation vector / rot_sigma, height / height_sigma.
struct CorrectionPriorCost {
  CorrectionPriorCost(double rot_sigma, double height_sigma)
      : inv_rot_(1.0 / rot_sigma), inv_height_(1.0 / height_sigma) {}
  template <typename T>
  bool operator()(const T* x, T* res) const {
    for (int i = 0; i < 3; ++i) res[i] = inv_rot_ * x[i];
    res[3] = inv_height_ * x[3];
    return true;
  }
  double inv_rot_, inv_height_;
};

// Zero-mean prior: residual = x / sigma (N components).
template <int N>
struct ZeroPriorCost {
  explicit ZeroPriorCost(double sigma) : inv_sigma_(1.0 / sigma) {}
  template <typename T>
  bool operator()(const T* x, T* res) const {
    for (int i = 0; i < N; ++i) res[i] = inv_sigma_ * x[i];
    return true;
  }
  double inv_sigma_;
};

struct PointData {
  Eigen::Vector3d ray;     // camera frame, from the written rig
  Eigen::Vector2d normal;  // B
  Eigen::Vector2d position;  // B, under the current correction
  int camera;
  int slot;  // label slot
};

struct FrameData {
  int64_t timestamp_ns = 0;
  std::vector<PointData> points;
  std::vector<int> sources;  // subsampled indices into points
  std::array<PointGrid, kNumGrids> grids;  // slot * kNormalBins + normal bin
  std::array<std::vector<int>, kNumGrids> grid_points;  // grid index -> points index
  std::array<double, 3> pose{0.0, 0.0, 0.0};  // (x, y, yaw) in the first frame's body frame
};

struct Match {
  int k, i, l, j;
};

SE2 PoseOf(const FrameData& f) { return SE2(f.pose[0], f.pose[1], f.pose[2]); }

class Refiner {
 public:
  Refiner(const Rig& rig, const ExtrinsicRefinementOptions& o) : rig_(rig), o_(o) {
    for (const CameraInfo& c : rig.cameras)
      cams_.push_back({c.body_from_camera.linear(), c.body_from_camera.translation()});
    deltas_.assign(cams_.size(), {0.0, 0.0, 0.0, 0.0});
    estimated_.assign(cams_.size(), true);
  }

  absl::Status Load(const std::vector<CalibrationFrame>& frames) {
    for (const CalibrationFrame& cf : frames) {
      if (!frames_.empty() && cf.timestamp_ns <= frames_.back().timestamp_ns)
        return absl::InvalidArgumentError(
            absl::StrCat("calibration frames must be in strictly increasing time order (",
                         cf.timestamp_ns, " after ", frames_.back().timestamp_ns, ")"));
      FrameData f;
      f.timestamp_ns = cf.timestamp_ns;
      std::vector<std::vector<int>> per_cam(cams_.size());
      for (const CalibrationPoint& p : cf.points) {
        if (p.camera < 0 || p.camera >= static_cast<int>(cams_.size()))
          return absl::InvalidArgumentError(absl::StrCat(
              "calibration point names camera ", p.camera, " but the rig has ", cams_.size()));
        if (!IsMarking(p.label)) continue;
        const CameraGeometry& g = cams_[p.camera];
        const Eigen::Vector3d ray = g.r.transpose() * (Eigen::Vector3d(p.position.x(), p.position.y(), 0.0) - g.t);
        // Rays that do not point down never met the ground: a corrupt point.
        if ((g.r * ray).z() >= -1e-6) continue;
        per_cam[p.camera].push_back(static_cast<int>(f.points.size()));
        f.points.push_back({ray, p.normal, p.position, p.camera, LabelSlot(p.label)});
      }
      // Evenly spaced sources per camera (contour order), so every camera and every marking
      // in view contributes.
      for (const auto& idx : per_cam) {
        const size_t n = idx.size(), m = std::min<size_t>(n, o_.max_points_per_camera);
        for (size_t s = 0; s < m; ++s) f.sources.push_back(idx[(s * n) / m]);
      }
      frames_.push_back(std::move(f));
    }
    return absl::OkStatus();
  }

  // Initial poses and the odometry factors from wheel + gyro preintegration (bias 0).
  void Preintegrate(const std::vector<ImuSample>& imu, const std::vector<WheelSample>& wheel,
                    double wheel_scale) {
    SE2 pose;
    for (size_t k = 0; k + 1 < frames_.size(); ++k) {
      const PreintegratedMotion m = lessmap::Preintegrate(
          imu, wheel, frames_[k].timestamp_ns, frames_[k + 1].timestamp_ns, 0.0, o_.noise, wheel_scale);
      Eigen::Matrix3d cov = m.covariance + Eigen::Vector3d(1e-6, 1e-6, 1e-8).asDiagonal().toDenseMatrix();
      const Eigen::Matrix3d info = cov.inverse();
      const Eigen::Matrix3d l = info.llt().matrixL();
      motions_.push_back({m, l.transpose()});
      pose = pose * m.delta;
      frames_[k + 1].pose = {pose.x(), pose.y(), pose.yaw()};
    }
  }

  size_t num_frames() const { return frames_.size(); }

  // Runs `outer` ICP-style rounds; `calibrate` frees the corrections.
  double Run(int outer, double first_gate, bool calibrate) {
    double cost = 0.0;
    for (int it = 0; it < outer; ++it) {
      const double gate = std::max(o_.final_gate_m, first_gate * std::pow(0.5, it));
      UpdatePositions();
      const std::vector<Match> matches = Associate(gate);
      if (calibrate && it == 0) {
        // Cameras with too little data keep the written rotation: nothing to estimate from.
        const std::vector<int> counts = CountPerCamera(matches);
        for (size_t c = 0; c < cams_.size(); ++c)
          estimated_[c] = counts[c] >= o_.min_residuals_per_camera;
      }
      cost = Solve(matches, calibrate);
    }
    UpdatePositions();
    return cost;
  }

  // Consistency at the final gate: RMS of inlier point-to-line distances and their count.
  void Consistency(double* rms, int* inliers, std::vector<int>* per_camera) {
    UpdatePositions();
    const std::vector<Match> matches = Associate(o_.final_gate_m);
    double sum = 0.0;
    for (const Match& m : matches) {
      const double d = Distance(m);
      sum += d * d;
    }
    *inliers = static_cast<int>(matches.size());
    *rms = matches.empty() ? 0.0 : std::sqrt(sum / matches.size());
    if (per_camera) *per_camera = CountPerCamera(matches);
  }

  const std::vector<std::array<double, 4>>& deltas() const { return deltas_; }
  const std::vector<bool>& estimated() const { return estimated_; }
  double bias() const { return bias_; }

 private:
  void UpdatePositions() {
    for (FrameData& f : frames_) {
      for (PointData& p : f.points) {
        double g[2];
        CorrectedGroundPoint(cams_[p.camera].r, cams_[p.camera].t, p.ray, deltas_[p.camera].data(), g);
        p.position = {g[0], g[1]};
      }
      std::array<std::vector<Eigen::Vector2d>, kNumGrids> pts;
      for (int s = 0; s < kNumGrids; ++s) f.grid_points[s].clear();
      for (size_t i = 0; i < f.points.size(); ++i) {
        const int g = f.points[i].slot * kNormalBins + NormalBin(f.points[i].normal);
        pts[g].push_back(f.points[i].position);
        f.grid_points[g].push_back(static_cast<int>(i));
      }
      for (int s = 0; s < kNumGrids; ++s) f.grids[s].Build(pts[s], 0.1);
    }
  }

  double Distance(const Match& m) const {
    const FrameData& fk = frames_[m.k];
    const FrameData& fl = frames_[m.l];
    const SE2 l_from_k = PoseOf(fl).inverse() * PoseOf(fk);
    const PointData& pi = fk.points[m.i];
    const PointData& pj = fl.points[m.j];
    return pj.normal.dot(l_from_k * pi.position - pj.position);
  }

  std::vector<Match> Associate(double gate) const {
    std::vector<Match> out;
    const double min_cos = std::cos(o_.max_normal_angle_rad);
    const int n = static_cast<int>(frames_.size());
    for (int k = 0; k < n; ++k) {
      const FrameData& fk = frames_[k];
      for (int g : o_.frame_gaps) {
        const int l = k + g;
        if (g <= 0 || l >= n) continue;
        const FrameData& fl = frames_[l];
        const SE2 l_from_k = PoseOf(fl).inverse() * PoseOf(fk);
        for (int i : fk.sources) {
          const PointData& pi = fk.points[i];
          const Eigen::Vector2d q = l_from_k * pi.position;
          const Eigen::Vector2d nq = l_from_k.Rotate(pi.normal);
          const int bin = NormalBin(nq);
          int best = -1;
          double best_d2 = gate * gate;
          for (int db = -1; db <= 1; ++db) {
            const int g = pi.slot * kNormalBins + (bin + db + kNormalBins) % kNormalBins;
            if (fl.grids[g].size() == 0) continue;
            const int gi = fl.grids[g].Nearest(q, gate);
            if (gi < 0) continue;
            const int j = fl.grid_points[g][gi];
            const PointData& pj = fl.points[j];
            const double d2 = (pj.position - q).squaredNorm();
            if (d2 > best_d2 || nq.dot(pj.normal) < min_cos) continue;
            best = j;
            best_d2 = d2;
          }
          if (best < 0) continue;
          out.push_back({k, i, l, best});
        }
      }
    }
    return out;
  }

  std::vector<int> CountPerCamera(const std::vector<Match>& matches) const {
    std::vector<int> counts(cams_.size(), 0);
    for (const Match& m : matches) {
      const int ci = frames_[m.k].points[m.i].camera, cj = frames_[m.l].points[m.j].camera;
      ++counts[ci];
      if (cj != ci) ++counts[cj];
    }
    return counts;
  }

  double Solve(const std::vector<Match>& matches, bool calibrate) {
    ceres::Problem::Options po;
    po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    ceres::HuberLoss huber(o_.huber_m / o_.residual_sigma_m);
    const double inv_sigma = 1.0 / o_.residual_sigma_m;
    for (const Match& m : matches) {
      FrameData& fk = frames_[m.k];
      FrameData& fl = frames_[m.l];
      const PointData& pi = fk.points[m.i];
      const PointData& pj = fl.points[m.j];
      if (pi.camera == pj.camera) {
        auto* cost = new ceres::AutoDiffCostFunction<SameCameraCost, 1, 3, 3, 4>(new SameCameraCost(
            cams_[pi.camera], pi.ray, cams_[pj.camera], pj.ray, pj.normal, inv_sigma));
        problem.AddResidualBlock(cost, &huber, fk.pose.data(), fl.pose.data(), deltas_[pi.camera].data());
      } else {
        auto* cost = new ceres::AutoDiffCostFunction<CrossCameraCost, 1, 3, 3, 4, 4>(new CrossCameraCost(
            cams_[pi.camera], pi.ray, cams_[pj.camera], pj.ray, pj.normal, inv_sigma));
        problem.AddResidualBlock(cost, &huber, fk.pose.data(), fl.pose.data(),
                                 deltas_[pi.camera].data(), deltas_[pj.camera].data());
      }
    }
    for (size_t k = 0; k < motions_.size(); ++k)
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<OdometryCost, 3, 3, 3, 1>(
                                   new OdometryCost(motions_[k].first, motions_[k].second)),
                               nullptr, frames_[k].pose.data(), frames_[k + 1].pose.data(), &bias_);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ZeroPriorCost<1>, 1, 1>(
                                 new ZeroPriorCost<1>(o_.gyro_bias_sigma_radps)),
                             nullptr, &bias_);
    for (size_t c = 0; c < cams_.size(); ++c) {
      if (!problem.HasParameterBlock(deltas_[c].data())) continue;
      const bool free_height = o_.height_prior_sigma_m > 0.0;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<CorrectionPriorCost, 4, 4>(
                                   new CorrectionPriorCost(o_.rotation_prior_sigma_rad,
                                                           free_height ? o_.height_prior_sigma_m : 1.0)),
                               nullptr, deltas_[c].data());
      if (!calibrate || !estimated_[c]) {
        problem.SetParameterBlockConstant(deltas_[c].data());
      } else if (!free_height) {
        problem.SetManifold(deltas_[c].data(), new ceres::SubsetManifold(4, {3}));  // height held
      }
    }
    // Gauge: the data and odometry are all relative, so the first frame defines the frame.
    if (problem.HasParameterBlock(frames_[0].pose.data()))
      problem.SetParameterBlockConstant(frames_[0].pose.data());
    ceres::Solver::Options so;
    so.max_num_iterations = o_.solver_iterations;
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.num_threads = std::max(1, o_.num_threads);
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    return summary.final_cost;
  }

  const Rig& rig_;
  const ExtrinsicRefinementOptions& o_;
  std::vector<CameraGeometry> cams_;
  std::vector<FrameData> frames_;
  std::vector<std::pair<PreintegratedMotion, Eigen::Matrix3d>> motions_;  // k -> k+1, sqrt info
  std::vector<std::array<double, 4>> deltas_;  // rotation vector, height change
  std::vector<bool> estimated_;
  double bias_ = 0.0;
};

}  // namespace

const char* CalibrationQualityName(CalibrationQuality q) {
  switch (q) {
    case CalibrationQuality::kAccepted: return "accepted";
    case CalibrationQuality::kNoImprovement: return "no-improvement";
    case CalibrationQuality::kImplausible: return "implausible";
    case CalibrationQuality::kTooLittleData: return "too-little-data";
  }
  return "unknown";
}

CalibrationFrame MakeCalibrationFrame(const FrameFeatures& features, const BevStitcher& stitcher,
                                      const cv::Mat* bev_label, int clearance_cells) {
  const bool check = bev_label != nullptr && !bev_label->empty() && bev_label->type() == CV_8U;
  auto clear = [&](int row, int col) {
    for (int dr = -clearance_cells; dr <= clearance_cells; ++dr)
      for (int dc = -clearance_cells; dc <= clearance_cells; ++dc) {
        const int r = row + dr, c = col + dc;
        if (r < 0 || c < 0 || r >= bev_label->rows || c >= bev_label->cols) return false;
        const Label l = static_cast<Label>(bev_label->at<uint8_t>(r, c));
        if (l == Label::kOther || l == Label::kInvalid) return false;
      }
    return true;
  };
  CalibrationFrame out;
  out.timestamp_ns = features.timestamp_ns;
  const cv::Mat& owner = stitcher.owner();
  out.points.reserve(features.points.size());
  for (const ContourPoint& p : features.points) {
    if (p.line_id < 0 || p.line_id >= static_cast<int>(features.lines.size())) continue;
    int col, row;
    if (!stitcher.grid().CellOf(p.position, &col, &row)) continue;
    const int cam = owner.at<int8_t>(row, col);
    if (cam < 0) continue;
    if (check && !clear(row, col)) continue;
    out.points.push_back({p.position, p.normal, cam, features.lines[p.line_id].label});
  }
  return out;
}

std::vector<size_t> SelectCalibrationFrames(const std::vector<int64_t>& ts,
                                            const std::vector<ImuSample>& imu,
                                            const std::vector<WheelSample>& wheel,
                                            const ExtrinsicRefinementOptions& o) {
  std::vector<size_t> out;
  if (ts.empty() || o.max_frames <= 0) return out;
  // Rear-axle travel up to each wheel sample (trapezoid), for distance between any two times.
  std::vector<double> travel(wheel.size(), 0.0);
  for (size_t i = 1; i < wheel.size(); ++i)
    travel[i] = travel[i - 1] + 0.5 * std::abs(wheel[i].RearAxleSpeed() + wheel[i - 1].RearAxleSpeed()) *
                                    static_cast<double>(wheel[i].timestamp_ns - wheel[i - 1].timestamp_ns) * 1e-9;
  auto travel_at = [&](int64_t t) {
    auto it = std::lower_bound(wheel.begin(), wheel.end(), t,
                               [](const WheelSample& s, int64_t v) { return s.timestamp_ns < v; });
    if (it == wheel.end()) return travel.empty() ? 0.0 : travel.back();
    return travel[static_cast<size_t>(it - wheel.begin())];
  };
  // Steady: lateral (speed x yaw rate) and longitudinal acceleration small around t. Both
  // from means over quarter windows: single wheel and gyro samples are far too noisy.
  const int64_t half = static_cast<int64_t>(o.steady_window_s * 1e9);
  auto mean_speed = [&](int64_t a, int64_t b) {
    auto w = std::lower_bound(wheel.begin(), wheel.end(), a,
                              [](const WheelSample& s, int64_t v) { return s.timestamp_ns < v; });
    double sum = 0.0;
    int n = 0;
    for (; w != wheel.end() && w->timestamp_ns < b; ++w, ++n) sum += w->RearAxleSpeed();
    return n > 0 ? sum / n : 0.0;
  };
  auto mean_yaw_rate = [&](int64_t a, int64_t b) {
    auto s = std::lower_bound(imu.begin(), imu.end(), a,
                              [](const ImuSample& x, int64_t v) { return x.timestamp_ns < v; });
    double sum = 0.0;
    int n = 0;
    for (; s != imu.end() && s->timestamp_ns < b; ++s, ++n) sum += s->gyro_radps.z();
    return n > 0 ? sum / n : 0.0;
  };
  auto steady = [&](int64_t t) {
    if (half <= 0) return true;
    const double accel = (mean_speed(t, t + half) - mean_speed(t - half, t)) / (half * 1e-9);
    if (std::abs(accel) > o.max_longitudinal_accel_mps2) return false;
    const int64_t q = half / 2;
    for (int64_t a = t - half; a < t + half; a += q)
      if (std::abs(mean_speed(a, a + q) * mean_yaw_rate(a, a + q)) > o.max_lateral_accel_mps2) return false;
    return true;
  };
  double last = -1e9;
  for (size_t i = 0; i < ts.size() && static_cast<int>(out.size()) < o.max_frames; ++i) {
    const double d = travel_at(ts[i]);
    if (d - last < o.min_frame_motion_m || !steady(ts[i])) continue;
    out.push_back(i);
    last = d;
  }
  return out;
}

Rig ApplyRotationCorrections(const Rig& rig, const std::vector<Eigen::Vector3d>& rotations) {
  Rig out = rig;
  for (size_t c = 0; c < out.cameras.size() && c < rotations.size(); ++c) {
    const double angle = rotations[c].norm();
    if (angle < 1e-15) continue;
    out.cameras[c].body_from_camera.linear() =
        out.cameras[c].body_from_camera.linear() *
        Eigen::AngleAxisd(angle, rotations[c] / angle).toRotationMatrix();
  }
  return out;
}

double RotationAngleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

absl::StatusOr<ExtrinsicRefinementResult> RefineExtrinsics(
    const Rig& written_rig, const std::vector<CalibrationFrame>& frames,
    const std::vector<ImuSample>& imu, const std::vector<WheelSample>& wheel,
    const ExtrinsicRefinementOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  ExtrinsicRefinementResult result;
  result.rig = written_rig;
  for (const CameraInfo& c : written_rig.cameras) result.cameras.push_back({c.name, {}, 0.0, 0, false});
  Refiner refiner(written_rig, options);
  if (auto st = refiner.Load(frames); !st.ok()) return st;
  result.frames_used = static_cast<int>(refiner.num_frames());
  auto finish = [&](CalibrationQuality q, std::string msg) {
    result.quality = q;
    result.message = std::move(msg);
    result.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return result;
  };
  if (result.frames_used < std::max(2, options.min_frames))
    return finish(CalibrationQuality::kTooLittleData,
                  absl::StrCat(result.frames_used, " frames, need ", options.min_frames));
  if (options.wheel_scale.enabled) {
    WheelScaleEstimator scale(options.wheel_scale.WithAxles(written_rig.track_m, written_rig.wheelbase_m));
    FeedWheelScale(scale, wheel, imu, INT64_MIN, frames.back().timestamp_ns);
    result.wheel_scale = scale.rear_scale();
  }
  refiner.Preintegrate(imu, wheel, result.wheel_scale);

  // Stage A: the written rig's best consistency (poses and gyro bias only).
  result.cost_before = refiner.Run(options.outer_iterations_poses, options.initial_gate_m, false);
  refiner.Consistency(&result.rms_before_m, &result.inliers_before, nullptr);
  // Stage B: corrections free, from stage A's poses; a gate that admits the shift a 0.5-1 deg
  // error causes at range.
  result.cost_after = refiner.Run(options.outer_iterations_calibration,
                                  std::max(options.final_gate_m, 0.5 * options.initial_gate_m), true);
  std::vector<int> per_camera;
  refiner.Consistency(&result.rms_after_m, &result.inliers_after, &per_camera);
  result.gyro_bias_radps = refiner.bias();

  std::vector<Eigen::Vector3d> rotations;
  double largest = 0.0;
  for (size_t c = 0; c < result.cameras.size(); ++c) {
    const auto& d = refiner.deltas()[c];
    CameraCorrection& cc = result.cameras[c];
    cc.rotation_rad = Eigen::Vector3d(d[0], d[1], d[2]);
    cc.height_m = d[3];
    cc.angle_deg = cc.rotation_rad.norm() * kRadToDeg;
    cc.num_residuals = per_camera[c];
    cc.estimated = refiner.estimated()[c];
    largest = std::max(largest, cc.rotation_rad.norm());
    rotations.push_back(cc.rotation_rad);
  }
  const std::string stats = absl::StrFormat(
      "rms %.2f -> %.2f cm, inliers %d -> %d, %d frames", 100.0 * result.rms_before_m,
      100.0 * result.rms_after_m, result.inliers_before, result.inliers_after, result.frames_used);
  bool any = false;
  for (bool e : refiner.estimated()) any = any || e;
  if (!any || result.inliers_before == 0)
    return finish(CalibrationQuality::kTooLittleData, absl::StrCat("no camera has enough matches; ", stats));
  if (largest > options.max_correction_rad)
    return finish(CalibrationQuality::kImplausible,
                  absl::StrFormat("largest correction %.2f deg exceeds %.2f deg; %s", largest * kRadToDeg,
                                  options.max_correction_rad * kRadToDeg, stats));
  // Clearly better: lower RMS by the margin without losing matches (a correction that only
  // pushes hard points out of the gate must not count as an improvement).
  const bool better = result.rms_after_m <= (1.0 - options.min_rms_improvement) * result.rms_before_m &&
                      result.inliers_after >= (1.0 - kInlierLossTolerance) * result.inliers_before;
  if (!better) return finish(CalibrationQuality::kNoImprovement, stats);
  result.rig = ApplyRotationCorrections(written_rig, rotations);
  for (size_t c = 0; c < result.cameras.size(); ++c)
    result.rig.cameras[c].body_from_camera.translation().z() += result.cameras[c].height_m;
  return finish(CalibrationQuality::kAccepted, stats);
}

}  // namespace lessmap
