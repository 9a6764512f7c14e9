#include "client_sdk/odometry/wheel_gyro_preintegration.h"

#include <algorithm>
#include <cmath>

namespace lessmap {
namespace {

// Rear-axle speed at time t, linearly interpolated between wheel samples.
double SpeedAt(const std::vector<WheelSample>& wheel, int64_t t, size_t* hint) {
  if (wheel.empty()) return 0.0;
  size_t i = *hint;
  while (i + 1 < wheel.size() && wheel[i + 1].timestamp_ns <= t) ++i;
  *hint = i;
  if (t <= wheel.front().timestamp_ns) return wheel.front().RearAxleSpeed();
  if (i + 1 >= wheel.size()) return wheel.back().RearAxleSpeed();
  const double a = static_cast<double>(t - wheel[i].timestamp_ns) /
                   static_cast<double>(wheel[i + 1].timestamp_ns - wheel[i].timestamp_ns);
  return (1.0 - a) * wheel[i].RearAxleSpeed() + a * wheel[i + 1].RearAxleSpeed();
}

}  // namespace

PreintegratedMotion Preintegrate(const std::vector<ImuSample>& imu,
                                 const std::vector<WheelSample>& wheel, int64_t start_ns,
                                 int64_t end_ns, double bias, const PreintegrationNoise& n,
                                 double wheel_scale) {
  PreintegratedMotion m;
  const double inv_scale = wheel_scale > 0.0 && std::isfinite(wheel_scale) ? 1.0 / wheel_scale : 1.0;
  m.start_ns = start_ns;
  m.end_ns = end_ns;
  m.gyro_bias_used = bias;
  if (end_ns <= start_ns) return m;
  // IMU samples bracketing the interval; each sample's rate holds until the next (zero-order).
  auto it = std::upper_bound(imu.begin(), imu.end(), start_ns,
                             [](int64_t t, const ImuSample& s) { return t < s.timestamp_ns; });
  if (it != imu.begin()) --it;
  size_t whint = 0;
  {
    auto wit = std::upper_bound(wheel.begin(), wheel.end(), start_ns,
                                [](int64_t t, const WheelSample& s) { return t < s.timestamp_ns; });
    whint = wit == wheel.begin() ? 0 : static_cast<size_t>(wit - wheel.begin() - 1);
  }
  double x = 0.0, y = 0.0, th = 0.0;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  Eigen::Vector3d jb = Eigen::Vector3d::Zero();  // d(x,y,th)/d bias
  // One wheel speed per rear axle: two wheels averaged halve the variance.
  const double speed_var = 0.5 * n.wheel_speed_sigma_mps * n.wheel_speed_sigma_mps;
  int64_t t = start_ns;
  while (t < end_ns) {
    double omega = 0.0;
    int64_t next = end_ns;
    if (it != imu.end()) {
      omega = it->gyro_radps.z() - bias;
      if (it + 1 != imu.end() && (it + 1)->timestamp_ns < end_ns)
        next = std::max(t + 1, (it + 1)->timestamp_ns);
    }
    const double dt = static_cast<double>(next - t) * 1e-9;
    const double v = inv_scale * SpeedAt(wheel, t + (next - t) / 2, &whint);
    // Midpoint integration of the unicycle model.
    const double thm = th + 0.5 * omega * dt;
    const double c = std::cos(thm), s = std::sin(thm);
    Eigen::Matrix3d f = Eigen::Matrix3d::Identity();
    f(0, 2) = -s * v * dt;
    f(1, 2) = c * v * dt;
    Eigen::Matrix<double, 3, 3> g;  // inputs: speed, lateral slip, yaw rate
    g << c * dt, -s * dt, 0.0, s * dt, c * dt, 0.0, 0.0, 0.0, dt;
    Eigen::Matrix3d q = Eigen::Matrix3d::Zero();
    q(0, 0) = speed_var + std::pow(n.wheel_scale_sigma * v, 2);
    q(1, 1) = n.lateral_slip_sigma_mps * n.lateral_slip_sigma_mps;
    // Continuous white noise of density d integrates to variance d^2 * dt.
    q(2, 2) = n.gyro_noise_density * n.gyro_noise_density / dt;
    cov = f * cov * f.transpose() + g * q * g.transpose();
    // Bias sensitivity: d th / d b = -t; position follows through the rotation.
    jb = f * jb + Eigen::Vector3d(0.0, 0.0, -dt);
    x += c * v * dt;
    y += s * v * dt;
    th += omega * dt;
    m.distance_m += std::abs(v) * dt;
    t = next;
    if (it != imu.end() && it + 1 != imu.end() && (it + 1)->timestamp_ns <= t) ++it;
  }
  const double span = static_cast<double>(end_ns - start_ns) * 1e-9;
  cov(2, 2) += std::pow(n.gyro_bias_random_walk, 2) * span * span * span / 3.0;
  m.delta = SE2(x, y, th);
  m.covariance = cov;
  m.d_delta_d_bias = jb;
  return m;
}

}  // namespace lessmap
