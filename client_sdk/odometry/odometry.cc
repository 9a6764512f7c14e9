#include "client_sdk/odometry/odometry.h"

#include <algorithm>
#include <cmath>

namespace lessmap {

Odometry::Odometry(OdometryOptions options) : options_(options), wheel_scale_(options.wheel_scale) {
  bias_var_ = options_.gyro_bias_sigma_radps * options_.gyro_bias_sigma_radps;
}

void Odometry::AddImu(const ImuSample& s) {
  if (imu_.empty() || s.timestamp_ns > imu_.back().timestamp_ns) imu_.push_back(s);
}

void Odometry::AddWheel(const WheelSample& s) {
  if (wheel_.empty() || s.timestamp_ns > wheel_.back().timestamp_ns) wheel_.push_back(s);
}

PreintegratedMotion Odometry::Preintegrated(int64_t start_ns, int64_t end_ns) const {
  return Preintegrate(imu_, wheel_, start_ns, end_ns, bias_, options_.noise,
                      wheel_scale_.rear_scale());
}

void Odometry::FeedWheelScale() {
  wheel_scale_fed_ns_ = lessmap::FeedWheelScale(wheel_scale_, wheel_, imu_, wheel_scale_fed_ns_);
}

void Odometry::DropOldSamples(int64_t before_ns) {
  // Keep a margin so preintegration of the last interval still has its bracketing samples.
  int64_t keep = before_ns - 2'000'000'000LL;
  if (retain_from_ns_ != INT64_MAX) keep = std::min<int64_t>(keep, retain_from_ns_ - 500'000'000LL);
  auto drop = [keep](auto* v) {
    auto it = std::find_if(v->begin(), v->end(), [keep](const auto& s) { return s.timestamp_ns >= keep; });
    if (it != v->begin()) v->erase(v->begin(), it);
  };
  drop(&imu_);
  drop(&wheel_);
}

bool Odometry::ObserveYawRateError(double z_radps, double bias_used_radps, double var) {
  if (!std::isfinite(z_radps) || !std::isfinite(bias_used_radps) || !(var > 0.0)) return false;
  const double innov = z_radps - (bias_ - bias_used_radps);
  if (innov * innov > 9.0 * (bias_var_ + var)) return false;
  const double k = bias_var_ / (bias_var_ + var);
  bias_ += k * innov;
  bias_var_ *= 1.0 - k;
  return true;
}

OdometryResult Odometry::ProcessFrame(const FrameFeatures& frame) {
  OdometryResult out;
  out.timestamp_ns = frame.timestamp_ns;
  if (!initialized_) {
    initialized_ = true;
    last_ns_ = ref_ns_ = frame.timestamp_ns;
    last_pose_ = ref_pose_ = SE2();
    ref_target_ = RegistrationTarget::FromFrame(frame);
    out.new_reference = true;
    out.gyro_bias_radps = bias_;
    return out;
  }
  FeedWheelScale();
  // Predict with wheels and gyro.
  const PreintegratedMotion pre = Preintegrated(last_ns_, frame.timestamp_ns);
  const SE2 predicted = last_pose_ * pre.delta;
  out.predicted_odom_from_body = predicted;

  // Register to the reference keyframe, the prediction as initial guess and prior. The prior
  // on ref_from_body is the preintegrated increment, whose covariance rotates into the
  // reference frame; the reference's own pose is fixed here.
  const SE2 ref_from_pred = ref_pose_.inverse() * predicted;
  RegistrationPrior prior;
  prior.target_from_source = ref_from_pred;
  {
    const SE2 ref_from_last = ref_pose_.inverse() * last_pose_;
    Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
    rot.topLeftCorner<2, 2>() = ref_from_last.rotation();
    // With the bias's uncertainty: an odometry whose bias is not yet known must not hold the
    // registration to the gyro's yaw.
    Eigen::Matrix3d cov = rot * pre.CovarianceWithBias(bias_var_) * rot.transpose();
    cov += Eigen::Vector3d(1e-6, 1e-6, 1e-8).asDiagonal();  // floor: keeps the inverse finite
    prior.information = cov.inverse();
  }
  SE2 ref_from_body = ref_from_pred;
  Eigen::Matrix3d rel_cov = pre.covariance;
  if (!ref_target_.empty() && !frame.points.empty()) {
    const RegistrationResult r =
        Register(frame.points, ref_target_, ref_from_pred, options_.registration, &prior);
    out.inlier_ratio = r.inlier_ratio;
    out.iterations = r.iterations;
    out.degenerate = r.degenerate;
    if (r.converged && r.inlier_ratio >= options_.min_inlier_ratio) {
      ref_from_body = r.target_from_source;
      rel_cov = r.covariance;
      out.registered = true;
    }
  }
  SE2 pose = ref_pose_ * ref_from_body;
  // Heading from the gyro (bias from standstills) instead of the registration: a small
  // camera calibration error biases registered yaw consistently, the gyro's error is noise.
  if (options_.yaw_from_gyro && out.registered) pose = SE2(pose.translation(), predicted.yaw());

  const double dt = static_cast<double>(frame.timestamp_ns - last_ns_) * 1e-9;
  bias_var_ += options_.gyro_bias_walk_radps * options_.gyro_bias_walk_radps * dt;
  // Standstill (every wheel reads zero over the interval): the gyro's mean is its bias, a
  // measurement free of any camera calibration error.
  bool standstill = dt > 1e-3;
  int wheel_samples = 0;
  for (auto it = wheel_.rbegin(); standstill && it != wheel_.rend() && it->timestamp_ns >= last_ns_; ++it, ++wheel_samples)
    for (double v : it->speed_mps) standstill = standstill && v == 0.0;
  standstill = standstill && wheel_samples > 0;  // no wheel sample in the interval: unknown
  if (standstill) {
    double sum = 0.0;
    int n = 0;
    for (auto it = imu_.rbegin(); it != imu_.rend() && it->timestamp_ns >= last_ns_; ++it, ++n)
      sum += it->gyro_radps.z();
    if (n > 0) {
      const double r_var = std::pow(options_.noise.gyro_noise_density, 2) / dt;
      const double k = bias_var_ / (bias_var_ + r_var);
      bias_ += k * (sum / n - bias_);
      bias_var_ *= (1.0 - k);
    }
  }
  // While moving: the registered yaw increment vs the gyro's, as a measurement of the bias.
  if (options_.bias_from_registration && !standstill && out.registered && !out.degenerate && dt > 1e-3) {
    const double yaw_reg = NormalizeAngle(pose.yaw() - last_pose_.yaw());
    const double yaw_gyro = pre.delta.yaw();
    const double z = (yaw_gyro - yaw_reg) / dt;  // observed bias error
    const double r_var = (rel_cov(2, 2) + pre.covariance(2, 2)) / (dt * dt);
    const double k = bias_var_ / (bias_var_ + r_var);
    bias_ += k * z;
    bias_var_ *= (1.0 - k);
  }
  out.gyro_bias_radps = bias_;

  out.reference_covariance = rel_cov;
  out.odom_from_body = pose;
  last_pose_ = pose;
  last_ns_ = frame.timestamp_ns;

  // New reference keyframe when far enough from the current one.
  const SE2 moved = ref_pose_.inverse() * pose;
  if (moved.translation().norm() > options_.keyframe_distance_m ||
      std::abs(moved.yaw()) > options_.keyframe_angle_rad || !out.registered) {
    ref_pose_ = pose;
    ref_ns_ = frame.timestamp_ns;
    ref_target_ = RegistrationTarget::FromFrame(frame);
    out.new_reference = true;
  }
  DropOldSamples(frame.timestamp_ns);
  return out;
}

}  // namespace lessmap
