#include "client_sdk/odometry/wheel_scale.h"

#include <algorithm>
#include <cmath>

#include "common/util/kalman.h"

namespace lessmap {

WheelScaleEstimator::WheelScaleEstimator(WheelScaleOptions options) : o_(options) {
  // Without a plausible geometry and block length it cannot run: it keeps the scale at 1.
  if (!(o_.track_m > 0.0) || !(o_.wheelbase_m > 0.0) || !(o_.block_s > 0.0) ||
      !(o_.scale_prior_sigma > 0.0) || !(o_.wheel_noise_sigma_mps > 0.0))
    o_.enabled = false;
  x_ << 1.0, 0.0, 1.0, 0.0, 0.0;
  // Each axle's mean of two tyres and their difference, and the gyro's bias.
  const double s2 = o_.scale_prior_sigma * o_.scale_prior_sigma;
  p_ = Mat5::Zero();
  p_.diagonal() << 0.5 * s2, 2.0 * s2, 0.5 * s2, 2.0 * s2,
      o_.bias_prior_sigma_radps * o_.bias_prior_sigma_radps;
}

void WheelScaleEstimator::Add(const WheelSample& s, double yaw_rate_radps) {
  if (!o_.enabled) return;
  if (last_ns_ != 0 && s.timestamp_ns > last_ns_)
    p_(4, 4) += o_.bias_walk_radps * o_.bias_walk_radps * 1e-9 * static_cast<double>(s.timestamp_ns - last_ns_);
  last_ns_ = s.timestamp_ns;
  const std::array<double, 4>& m = s.speed_mps;
  bool valid = std::isfinite(yaw_rate_radps);
  for (double x : m) valid = valid && std::isfinite(x) && x > o_.min_speed_mps;
  if (!valid) {  // stopped, reversing or bad: the block starts again
    block_n_ = 0;
    return;
  }
  if (block_n_ == 0) {
    block_sum_ = {0.0, 0.0, 0.0, 0.0};
    block_rate_sum_ = 0.0;
    block_start_ns_ = s.timestamp_ns;
  }
  for (int i = 0; i < 4; ++i) block_sum_[i] += m[i];
  block_rate_sum_ += yaw_rate_radps;
  ++block_n_;
  if (1e-9 * static_cast<double>(s.timestamp_ns - block_start_ns_) + 1e-6 < o_.block_s) return;
  std::array<double, 4> mean;
  for (int i = 0; i < 4; ++i) mean[i] = block_sum_[i] / block_n_;
  Update(mean, block_rate_sum_ / block_n_, block_n_);
  block_n_ = 0;
}

void WheelScaleEstimator::Update(const std::array<double, 4>& m, double yaw_rate_radps, int n) {
  const double mean_rear = 0.5 * (m[2] + m[3]), mean_front = 0.5 * (m[0] + m[1]);
  const double h = 0.5 * o_.track_m, len = o_.wheelbase_m;
  const double w = yaw_rate_radps - x_(4);
  // The rear axle centre's speed (the body origin), from the rear wheels and the estimate.
  const double v = (mean_rear - 0.5 * x_(1) * w * h) / x_(0);
  if (!(v > o_.min_speed_mps)) return;
  // Front contact-point speeds under planar rigid-body motion (Ackermann: no side slip).
  const double fl = std::hypot(v - w * h, w * len), fr = std::hypot(v + w * h, w * len);
  const double dfl_dw = (-(v - w * h) * h + w * len * len) / fl;
  const double dfr_dw = ((v + w * h) * h + w * len * len) / fr;
  const double d = fr - fl, d_w = dfr_dw - dfl_dw, g = 0.5 * (fl + fr) / v;

  const double sw2 = o_.wheel_noise_sigma_mps * o_.wheel_noise_sigma_mps / n;
  const double sg2 = o_.gyro_noise_sigma_radps * o_.gyro_noise_sigma_radps / n;
  struct Row {
    Vec5 h;
    double z, var;
  };
  Row rows[3];
  rows[0].h << o_.track_m * w, mean_rear, 0.0, 0.0, -x_(0) * o_.track_m;
  rows[0].z = m[3] - m[2];
  rows[0].var = 2.0 * sw2 + o_.track_m * o_.track_m * sg2;
  rows[1].h << 0.0, 0.0, d, mean_front, -x_(2) * d_w;
  rows[1].z = m[1] - m[0];
  rows[1].var = 2.0 * sw2 + d_w * d_w * sg2;
  rows[2].h << -g * v, 0.0, g * v, 0.0, 0.0;
  rows[2].z = mean_front - g * mean_rear;
  rows[2].var = 0.5 * sw2 * (1.0 + g * g);
  // Predicted measurements at the estimate (the models are linear in the scales and
  // asymmetries; the bias enters through w, already taken out).
  const double pred[3] = {x_(0) * o_.track_m * w + x_(1) * mean_rear,
                          x_(2) * d + x_(3) * mean_front, (x_(2) - x_(0)) * g * v};
  double nu[3];
  for (int i = 0; i < 3; ++i) {
    nu[i] = rows[i].z - pred[i];
    const double var = rows[i].h.dot(p_ * rows[i].h) + rows[i].var;
    if (nu[i] * nu[i] > o_.gate_sigma * o_.gate_sigma * var) {
      ++gated_;
      return;
    }
  }
  const Vec5 x0 = x_;
  // The later rows' innovations move with what the earlier ones updated (first order).
  for (int i = 0; i < 3; ++i) KalmanUpdate<5>(rows[i].h, nu[i] - rows[i].h.dot(x_ - x0), rows[i].var, &x_, &p_);
  ++used_;
}

int64_t FeedWheelScale(WheelScaleEstimator& estimator, const std::vector<WheelSample>& wheel,
                       const std::vector<ImuSample>& imu, int64_t after_ns, int64_t until_ns) {
  if (imu.empty()) return after_ns;
  until_ns = std::min(until_ns, imu.back().timestamp_ns);
  auto w = std::upper_bound(wheel.begin(), wheel.end(), after_ns,
                            [](int64_t t, const WheelSample& s) { return t < s.timestamp_ns; });
  auto g = imu.begin();
  int64_t fed = after_ns;
  for (; w != wheel.end() && w->timestamp_ns <= until_ns; ++w) {
    g = std::lower_bound(g, imu.end(), w->timestamp_ns,
                         [](const ImuSample& s, int64_t t) { return s.timestamp_ns < t; });
    if (g == imu.begin()) continue;  // before the first IMU sample
    const ImuSample& b = *g;
    const ImuSample& a = *(g - 1);
    const double span = static_cast<double>(b.timestamp_ns - a.timestamp_ns);
    const double f = span > 0 ? static_cast<double>(w->timestamp_ns - a.timestamp_ns) / span : 1.0;
    estimator.Add(*w, (1.0 - f) * a.gyro_radps.z() + f * b.gyro_radps.z());
    fed = w->timestamp_ns;
  }
  return fed;
}

}  // namespace lessmap
