#include "common/sensor/attitude_estimator.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "common/util/kalman.h"

namespace lessmap {
namespace {

constexpr double kGravity = 9.80665;
constexpr double kDegToRad = M_PI / 180.0;

// x <- F x, P <- F P F^T for dx/dt = A x (second-order series for F).
template <int N>
void Propagate(const Eigen::Matrix<double, N, N>& a, double dt, Eigen::Matrix<double, N, 1>* x,
               Eigen::Matrix<double, N, N>* p) {
  const Eigen::Matrix<double, N, N> adt = a * dt;
  const Eigen::Matrix<double, N, N> f =
      Eigen::Matrix<double, N, N>::Identity() + adt + 0.5 * adt * adt;
  *x = f * *x;
  *p = f * *p * f.transpose();
}

}  // namespace

AttitudeEstimator::AttitudeEstimator(const AttitudeEstimatorOptions& options) : o_(options) {}

void AttitudeEstimator::Initialize(const ImuSample& s) {
  const double tilt = 0.3 * kDegToRad, rate = 0.05;
  const double bg = o_.gyro_bias_init_sigma, ba = o_.accel_bias_init_sigma / kGravity;
  const double k = o_.gain_prior_sigma_deg * kDegToRad;
  pitch_.setZero();
  pitch_p_.setZero();
  pitch_p_.diagonal() << tilt * tilt, rate * rate, bg * bg, have_wheel_ ? 0.05 * 0.05 : 16.0,
      ba * ba, k * k;
  if (have_wheel_) pitch_(3) = wheel_speed_;
  pitch_(5) = o_.pitch_gain_prior_deg * kDegToRad;
  roll_.setZero();
  roll_p_.setZero();
  roll_p_.diagonal() << tilt * tilt, rate * rate, bg * bg, ba * ba, k * k;
  roll_(4) = o_.roll_gain_prior_deg * kDegToRad;
  first_imu_ns_ = last_imu_ns_ = s.timestamp_ns;
  last_gyro_z_ = s.gyro_radps.z();
  initialized_ = true;
}

void AttitudeEstimator::AddImu(const ImuSample& s) {
  if (!s.gyro_radps.allFinite() || !s.accel_mps2.allFinite()) return;
  imu_queue_.push_back(s);
  // Without wheel samples for a while, the IMU is filtered alone.
  Drain(s.timestamp_ns - 300'000'000);
}

void AttitudeEstimator::AddWheel(const WheelSample& s) {
  wheel_queue_.push_back(s);
  Drain(s.timestamp_ns - 300'000'000);
}

void AttitudeEstimator::AdvanceTo(int64_t timestamp_ns) { Drain(timestamp_ns); }

void AttitudeEstimator::Drain(int64_t horizon_ns) {
  while (!imu_queue_.empty() || !wheel_queue_.empty()) {
    const bool imu_first =
        wheel_queue_.empty() ||
        (!imu_queue_.empty() && imu_queue_.front().timestamp_ns <= wheel_queue_.front().timestamp_ns);
    const int64_t t = imu_first ? imu_queue_.front().timestamp_ns : wheel_queue_.front().timestamp_ns;
    // A sample is safe to filter when the other stream has caught up with it (nothing
    // earlier can still arrive) or it is past the horizon.
    const bool other_caught_up = imu_first ? (!wheel_queue_.empty()) : (!imu_queue_.empty());
    if (!other_caught_up && t > horizon_ns) break;
    if (imu_first) {
      FilterImu(imu_queue_.front());
      imu_queue_.pop_front();
    } else {
      FilterWheel(wheel_queue_.front());
      wheel_queue_.pop_front();
    }
  }
}

void AttitudeEstimator::FilterImu(const ImuSample& s) {
  if (!initialized_) {
    Initialize(s);
    return;
  }
  if (s.timestamp_ns <= last_imu_ns_) return;
  const double dt = std::min((s.timestamp_ns - last_imu_ns_) * 1e-9, 0.05);
  Step(s, dt);
  last_imu_ns_ = s.timestamp_ns;
  last_gyro_z_ = s.gyro_radps.z();
}

void AttitudeEstimator::Step(const ImuSample& s, double dt) {
  const Eigen::Vector3d& w = s.gyro_radps;
  const Eigen::Vector3d& f = s.accel_mps2;
  const double g = kGravity;
  yaw_rate_ = w.z() - bias_z_;
  const double zeta = o_.damping_ratio;
  const double excited = o_.excited_tilt_rms_deg * kDegToRad;
  const double gyro_var = o_.gyro_noise_density * o_.gyro_noise_density / dt;

  // Known accelerations that set the equilibria, smoothed over 0.2 s.
  const double a_long = f.x() + g * (pitch_(0) - pitch_(4));
  const double a_lat = pitch_(3) * yaw_rate_;
  const double lp = std::min(1.0, dt / 0.2);
  accel_long_lp_ += lp * (a_long - accel_long_lp_);
  accel_lat_lp_ += lp * (a_lat - accel_lat_lp_);

  // Pitch: [pitch, rate, gyro y bias, forward speed, accel x bias / g, k_p].
  {
    const double wn = 2 * M_PI * o_.pitch_frequency_hz;
    Mat6 a = Mat6::Zero();
    a(0, 1) = 1.0;
    a(1, 0) = -wn * wn;
    a(1, 1) = -2 * zeta * wn;
    a(1, 5) = wn * wn * accel_long_lp_;
    a(3, 0) = g;
    a(3, 4) = -g;
    Propagate<6>(a, dt, &pitch_, &pitch_p_);
    pitch_(3) += f.x() * dt;  // the forward force drives the speed
    Vec6 q;
    q << 0.0, excited * excited * 4 * zeta * wn * wn * wn,
        o_.gyro_bias_random_walk * o_.gyro_bias_random_walk,
        o_.accel_noise_density * o_.accel_noise_density,
        std::pow(o_.accel_bias_random_walk / g, 2), 1e-8;
    pitch_p_.diagonal() += q * dt;
    // Gyro y = pitch rate + yaw rate * roll (small angles) + bias.
    Vec6 h = Vec6::Zero();
    h(1) = 1.0;
    h(2) = 1.0;
    KalmanUpdate<6>(h, w.y() - yaw_rate_ * roll_(0) - h.dot(pitch_), gyro_var, &pitch_, &pitch_p_);
  }
  // Roll: [roll, rate, gyro x bias, accel y bias / g, k_r].
  {
    const double wn = 2 * M_PI * o_.roll_frequency_hz;
    Mat5 a = Mat5::Zero();
    a(0, 1) = 1.0;
    a(1, 0) = -wn * wn;
    a(1, 1) = -2 * zeta * wn;
    a(1, 4) = wn * wn * accel_lat_lp_;
    Propagate<5>(a, dt, &roll_, &roll_p_);
    Vec5 q;
    q << 0.0, excited * excited * 4 * zeta * wn * wn * wn,
        o_.gyro_bias_random_walk * o_.gyro_bias_random_walk,
        std::pow(o_.accel_bias_random_walk / g, 2), 1e-8;
    roll_p_.diagonal() += q * dt;
    // Gyro x = roll rate - yaw rate * pitch + bias.
    Vec5 h = Vec5::Zero();
    h(1) = 1.0;
    h(2) = 1.0;
    KalmanUpdate<5>(h, w.x() + yaw_rate_ * pitch_(0) - h.dot(roll_), gyro_var, &roll_, &roll_p_);
    // Lateral force = v * yaw rate + g * (roll + accel y bias / g).
    Vec5 hl = Vec5::Zero();
    hl(0) = g;
    hl(3) = g;
    const double v = pitch_(3);
    const double var = (o_.accel_noise_density * o_.accel_noise_density +
                        o_.lateral_model_noise_density * o_.lateral_model_noise_density) / dt +
                       v * v * gyro_var;
    KalmanUpdate<5>(hl, f.y() - v * yaw_rate_ - hl.dot(roll_), var, &roll_, &roll_p_);
  }
}

void AttitudeEstimator::FilterWheel(const WheelSample& s) {
  const std::array<double, 4>& w = s.speed_mps;
  const bool still = std::abs(w[0]) < 1e-9 && std::abs(w[1]) < 1e-9 && std::abs(w[2]) < 1e-9 &&
                     std::abs(w[3]) < 1e-9;
  if (still && !standstill_) standstill_since_ns_ = s.timestamp_ns;
  standstill_ = still;
  // Rear-axle speed from each wheel under planar rigid-body motion, then the median.
  const double h = 0.5 * o_.wheel_track_m, lw = o_.wheelbase_m * yaw_rate_;
  std::array<double, 4> v = {h * yaw_rate_ + std::sqrt(std::max(0.0, w[0] * w[0] - lw * lw)),
                             -h * yaw_rate_ + std::sqrt(std::max(0.0, w[1] * w[1] - lw * lw)),
                             w[2] + h * yaw_rate_, w[3] - h * yaw_rate_};
  std::sort(v.begin(), v.end());
  wheel_speed_ = still ? 0.0 : 0.5 * (v[1] + v[2]);
  have_wheel_ = true;
  if (!initialized_) return;
  if (s.timestamp_ns + 50'000'000 < last_imu_ns_) return;  // stale
  Vec6 hv = Vec6::Zero();
  hv(3) = 1.0;
  const double sigma = still ? 1e-3 : o_.wheel_speed_sigma;
  const double residual = wheel_speed_ - pitch_(3);
  // Gate outliers (slip the median did not catch) once the speed has converged.
  if (ready() && !still && residual * residual > 25.0 * (pitch_p_(3, 3) + sigma * sigma)) return;
  KalmanUpdate<6>(hv, residual, sigma * sigma, &pitch_, &pitch_p_);
  if (still && s.timestamp_ns - standstill_since_ns_ > 1'000'000'000) {
    // Standing still and settled: the gyro's z reads its bias (z is not in the filters).
    bias_z_weight_ = std::min(bias_z_weight_ + 1.0, 500.0);
    bias_z_ += (last_gyro_z_ - bias_z_) / bias_z_weight_;
  }
}

bool AttitudeEstimator::ready() const {
  return initialized_ && (last_imu_ns_ - first_imu_ns_) * 1e-9 >= o_.warmup_s;
}

BodyAttitude AttitudeEstimator::AttitudeAt(int64_t timestamp_ns) const {
  BodyAttitude a;
  if (!ready()) return a;
  const double dt = std::clamp((timestamp_ns - last_imu_ns_) * 1e-9, -0.05, 0.05);
  a.pitch_rad = pitch_(0) + dt * pitch_(1);
  a.roll_rad = roll_(0) + dt * roll_(1);
  return a;
}

Eigen::Vector2d AttitudeEstimator::sigma_pitch_roll() const {
  return {std::sqrt(std::max(0.0, pitch_p_(0, 0))), std::sqrt(std::max(0.0, roll_p_(0, 0)))};
}

Eigen::Vector2d AttitudeEstimator::accel_bias() const {
  return {kGravity * pitch_(4), kGravity * roll_(3)};
}

}  // namespace lessmap
