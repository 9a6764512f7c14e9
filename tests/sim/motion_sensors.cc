#include "tests/sim/motion_sensors.h"

#include <cmath>
#include <random>

namespace lessmap::sim {
namespace {

constexpr uint64_t kImuStream = 0x696d75;
constexpr uint64_t kWheelStream = 0x776865656c;

Eigen::Vector3d Gaussian3(std::mt19937_64& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  const double x = n(rng), y = n(rng), z = n(rng);
  return Eigen::Vector3d(x, y, z);
}

std::vector<int64_t> SampleTimes(const Trajectory& tr, double rate_hz) {
  std::vector<int64_t> t;
  if (!(rate_hz > 0) || tr.end_ns() <= tr.start_ns()) return t;
  const double period_ns = 1e9 / rate_hz;
  for (int64_t k = 0;; ++k) {
    const int64_t tk = tr.start_ns() + static_cast<int64_t>(std::llround(k * period_ns));
    if (tk > tr.end_ns()) break;
    t.push_back(tk);
  }
  return t;
}

}  // namespace

std::vector<ImuSample> SimulateImu(const Trajectory& tr, const ImuConfig& c, uint64_t seed,
                                   std::vector<Eigen::Vector3d>* true_gyro_bias) {
  std::mt19937_64 rng(DeriveSeed(seed, kImuStream));
  const std::vector<int64_t> times = SampleTimes(tr, c.rate_hz);
  std::vector<ImuSample> out;
  out.reserve(times.size());
  if (true_gyro_bias) true_gyro_bias->clear();
  const double dt = 1.0 / c.rate_hz;
  const double gyro_sd = c.gyro_noise_density * std::sqrt(c.rate_hz);
  const double accel_sd = c.accel_noise_density * std::sqrt(c.rate_hz);
  const double gyro_rw = c.gyro_bias_random_walk * std::sqrt(dt);
  const double accel_rw = c.accel_bias_random_walk * std::sqrt(dt);
  Eigen::Vector3d bg = Gaussian3(rng, c.gyro_bias_init_sigma);
  Eigen::Vector3d ba = Gaussian3(rng, c.accel_bias_init_sigma);
  const Eigen::Vector3d g_world(0, 0, -kGravityMps2);
  for (size_t k = 0; k < times.size(); ++k) {
    if (k > 0) {
      bg += Gaussian3(rng, gyro_rw);
      ba += Gaussian3(rng, accel_rw);
    }
    const VehicleState s = tr.StateAt(times[k]);
    const Eigen::Matrix3d R = s.world_from_body.linear();
    ImuSample m;
    m.timestamp_ns = times[k];
    m.gyro_radps = s.angular_velocity_body_radps + bg + Gaussian3(rng, gyro_sd);
    m.accel_mps2 = R.transpose() * (s.accel_world_mps2 - g_world) + ba + Gaussian3(rng, accel_sd);
    out.push_back(m);
    if (true_gyro_bias) true_gyro_bias->push_back(bg);
  }
  return out;
}

std::vector<WheelSample> SimulateWheels(const Trajectory& tr, const WheelConfig& c,
                                        uint64_t seed) {
  std::mt19937_64 rng(DeriveSeed(seed, kWheelStream));
  std::normal_distribution<double> unit(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const std::vector<int64_t> times = SampleTimes(tr, c.rate_hz);
  const double dt = 1.0 / c.rate_hz;
  std::array<double, 4> scale;
  for (double& s : scale) s = 1.0 + c.scale_error_sigma * unit(rng);
  // Wheel contact points in B: FL, FR, RL, RR.
  const double h = c.track_m / 2, L = c.wheelbase_m;
  const std::array<Eigen::Vector2d, 4> pos = {Eigen::Vector2d(L, h), Eigen::Vector2d(L, -h),
                                              Eigen::Vector2d(0, h), Eigen::Vector2d(0, -h)};
  int slip_wheel = -1;
  double slip_left_s = 0, slip_total_s = 1;
  std::vector<WheelSample> out;
  out.reserve(times.size());
  for (int64_t t : times) {
    const VehicleState s = tr.StateAt(t);
    // Slip bursts (wet paint, gravel, kerbs): one wheel over-reads for 0.2-0.8 s with a
    // smooth rise and fall.
    if (slip_left_s <= 0 && u01(rng) < c.slip_probability_per_s * dt) {
      slip_wheel = static_cast<int>(u01(rng) * 4) % 4;
      slip_total_s = slip_left_s = 0.2 + 0.6 * u01(rng);
    }
    WheelSample w;
    w.timestamp_ns = t;
    for (int i = 0; i < 4; ++i) {
      // Planar velocity of the contact point: v_body + omega x p.
      const Eigen::Vector2d vp(s.speed_mps - s.yaw_rate_radps * pos[i].y(),
                               s.yaw_rate_radps * pos[i].x());
      // With Ackermann steering every wheel rolls along its own contact-point velocity (no
      // side slip), so its rim speed is that velocity's size; the front wheels' is larger in
      // turns because they run on a larger radius.
      double rim = std::copysign(vp.norm(), s.speed_mps);
      if (std::abs(s.speed_mps) < 1e-3) {
        w.speed_mps[i] = 0.0;
        continue;
      }
      rim *= scale[i];
      if (i == slip_wheel && slip_left_s > 0) {
        const double phase = 1.0 - slip_left_s / slip_total_s;
        rim *= 1.0 + c.slip_magnitude * std::sin(M_PI * phase);
      }
      w.speed_mps[i] = rim + c.noise_sigma_mps * unit(rng);
    }
    if (slip_left_s > 0) slip_left_s -= dt;
    out.push_back(w);
  }
  return out;
}

}  // namespace lessmap::sim
