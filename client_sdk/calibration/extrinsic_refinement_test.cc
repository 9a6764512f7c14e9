#include "client_sdk/calibration/extrinsic_refinement.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "common/eval/calibration_eval.h"
#include "common/geometry/se2.h"

namespace lessmap {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Camera x right, y down, z forward, looking along `yaw` about B's z, pitched down.
Eigen::Matrix3d CameraRotation(double yaw, double pitch_down) {
  const Eigen::Vector3d forward(std::cos(pitch_down) * std::cos(yaw),
                                std::cos(pitch_down) * std::sin(yaw), -std::sin(pitch_down));
  const Eigen::Vector3d right(std::sin(yaw), -std::cos(yaw), 0.0);
  Eigen::Matrix3d r;
  r.col(0) = right;
  r.col(1) = forward.cross(right);
  r.col(2) = forward;
  return r;
}

// A surround rig like the simulator's: front bumper, rear, both mirrors.
Rig TrueRig() {
  struct Mount {
    const char* name;
    Eigen::Vector3d t;
    double yaw_deg, pitch_deg;
  };
  const Mount mounts[4] = {{"front", {3.7, 0.0, 0.6}, 0.0, 28.0},
                           {"rear", {-1.0, 0.02, 0.8}, 180.0, 32.0},
                           {"left", {2.0, 1.0, 1.0}, 90.5, 56.0},
                           {"right", {2.0, -1.0, 1.0}, -89.6, 54.0}};
  Rig rig;
  for (const Mount& m : mounts) {
    CameraInfo c;
    c.name = m.name;
    c.body_from_camera.linear() = CameraRotation(m.yaw_deg * kDeg, m.pitch_deg * kDeg);
    c.body_from_camera.translation() = m.t;
    rig.cameras.push_back(c);
  }
  return rig;
}

// The written calibration: every camera off by exactly `deg` about a random axis
// (right-multiplied in the camera frame) and by `trans_m` in a random direction.
Rig PerturbedRig(const Rig& truth, double deg, double trans_m, uint64_t seed) {
  Rig out = truth;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01;
  for (CameraInfo& c : out.cameras) {
    const Eigen::Vector3d axis = Eigen::Vector3d(n01(rng), n01(rng), n01(rng)).normalized();
    const Eigen::Vector3d dir = Eigen::Vector3d(n01(rng), n01(rng), n01(rng)).normalized();
    c.body_from_camera.linear() = c.body_from_camera.linear() * Eigen::AngleAxisd(deg * kDeg, axis).toRotationMatrix();
    c.body_from_camera.translation() += trans_m * dir;
  }
  return out;
}

struct EdgePoint {
  Eigen::Vector2d p, n;  // world
  Label label;
};

// Paint stripes 15 cm wide as rectangle edges sampled every 2.5 cm (outward normals): slot
// lines across the aisle on both sides, long side lines, a few diagonal arrows.
std::vector<EdgePoint> World() {
  std::vector<EdgePoint> out;
  auto stripe = [&](Eigen::Vector2d a, Eigen::Vector2d b, Label label) {
    const Eigen::Vector2d d = (b - a).normalized(), n(-d.y(), d.x());
    const double w = 0.075;
    const Eigen::Vector2d corners[4] = {a + w * n, b + w * n, b - w * n, a - w * n};
    for (int e = 0; e < 4; ++e) {
      const Eigen::Vector2d p0 = corners[e], p1 = corners[(e + 1) % 4];
      const Eigen::Vector2d ed = (p1 - p0).normalized();
      const Eigen::Vector2d out_n(-ed.y(), ed.x());  // counter-clockwise corners: left is out
      const int steps = static_cast<int>((p1 - p0).norm() / 0.025);
      for (int s = 0; s < steps; ++s) out.push_back({p0 + (p1 - p0) * (s + 0.5) / steps, out_n, label});
    }
  };
  for (double x = -5.0; x < 45.0; x += 2.5) {
    stripe({x, 2.8}, {x, 7.0}, Label::kWhitePaint);
    stripe({x + 1.2, -2.8}, {x + 1.2, -7.0}, Label::kWhitePaint);
  }
  stripe({-5.0, 2.8}, {45.0, 2.8}, Label::kWhitePaint);
  stripe({-5.0, -2.8}, {45.0, -2.8}, Label::kYellowPaint);
  for (double x = 0.0; x < 45.0; x += 9.0) {
    stripe({x, -0.8}, {x + 1.5, 0.7}, Label::kWhitePaint);
    stripe({x + 4.0, 0.9}, {x + 5.6, -0.6}, Label::kYellowPaint);
  }
  return out;
}

struct Drive {
  std::vector<CalibrationFrame> frames;
  std::vector<ImuSample> imu;
  std::vector<WheelSample> wheel;
};

// Drives an S-curve through the aisle at 2.5 m/s (with a standstill at the start); every
// frame sees the world through the true rig and is projected back with the written one. Each
// wheel reads its contact point's speed (the rig's track and wheelbase) times `wheel_scale`.
Drive Simulate(const Rig& truth, const Rig& written, double seconds, uint64_t seed,
               double wheel_scale = 1.0) {
  const std::vector<EdgePoint> world = World();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> quant(-0.0125, 0.0125);  // 2.5 cm cells
  Drive d;
  const int64_t dt_ns = 1'000'000;  // 1 ms integration
  const double standstill_s = 1.0;
  auto speed = [&](double t) { return t < standstill_s ? 0.0 : 2.5; };
  auto yaw_rate = [&](double t) { return t < standstill_s ? 0.0 : 0.18 * std::sin(2.0 * M_PI * (t - standstill_s) / 7.0); };
  const double gyro_bias = 0.002;
  double x = 0.0, y = 0.0, th = 0.0;
  const int64_t end_ns = static_cast<int64_t>(seconds * 1e9);
  for (int64_t t_ns = 0; t_ns <= end_ns; t_ns += dt_ns) {
    const double t = t_ns * 1e-9;
    if (t_ns % 10'000'000 == 0) {
      ImuSample s;
      s.timestamp_ns = t_ns;
      s.gyro_radps.z() = yaw_rate(t) + gyro_bias;
      d.imu.push_back(s);
    }
    if (t_ns % 20'000'000 == 0) {
      WheelSample w;
      w.timestamp_ns = t_ns;
      const double v = speed(t), r = yaw_rate(t), h = 0.5 * truth.track_m, len = truth.wheelbase_m;
      w.speed_mps = {std::hypot(v - r * h, r * len), std::hypot(v + r * h, r * len), v - r * h, v + r * h};
      for (double& s : w.speed_mps) s *= wheel_scale;
      d.wheel.push_back(w);
    }
    if (t_ns % 100'000'000 == 0) {
      CalibrationFrame f;
      f.timestamp_ns = t_ns;
      const SE2 body_from_world = SE2(x, y, th).inverse();
      for (const EdgePoint& e : world) {
        const Eigen::Vector2d pb = body_from_world * e.p;
        if (pb.norm() > 14.0) continue;
        // Owner: front ahead of the bumper, rear behind the car, mirrors at the sides.
        int cam = pb.x() > 3.8 ? 0 : pb.x() < -1.1 ? 1 : pb.y() > 0.0 ? 2 : 3;
        if (std::abs(pb.y()) < 1.0 && cam >= 2) continue;  // under the car
        const CameraInfo& ct = truth.cameras[cam];
        const Eigen::Vector3d p3(pb.x(), pb.y(), 0.0);
        const Eigen::Vector3d foot(ct.body_from_camera.translation().x(), ct.body_from_camera.translation().y(), 0.0);
        if ((p3 - foot).norm() > 5.0) continue;  // the front end's reliable range
        const Eigen::Vector3d ray = ct.body_from_camera.linear().transpose() * (p3 - ct.body_from_camera.translation());
        // Written projection of the same ray.
        const CameraInfo& cw = written.cameras[cam];
        const Eigen::Vector3d dir = cw.body_from_camera.linear() * ray;
        if (dir.z() >= -1e-3) continue;
        const double s = -cw.body_from_camera.translation().z() / dir.z();
        const Eigen::Vector3d g = cw.body_from_camera.translation() + s * dir;
        CalibrationPoint cp;
        cp.position = Eigen::Vector2d(g.x() + quant(rng), g.y() + quant(rng));
        cp.normal = body_from_world.Rotate(e.n);
        cp.camera = cam;
        cp.label = e.label;
        f.points.push_back(cp);
      }
      d.frames.push_back(std::move(f));
    }
    const double v = speed(t), w = yaw_rate(t), h = 1e-3;
    x += v * std::cos(th + 0.5 * w * h) * h;
    y += v * std::sin(th + 0.5 * w * h) * h;
    th += w * h;
  }
  return d;
}

std::vector<CalibrationFrame> Selected(const Drive& d, const ExtrinsicRefinementOptions& o) {
  std::vector<int64_t> ts;
  for (const auto& f : d.frames) ts.push_back(f.timestamp_ns);
  std::vector<CalibrationFrame> out;
  for (size_t i : SelectCalibrationFrames(ts, d.imu, d.wheel, o)) out.push_back(d.frames[i]);
  return out;
}

double WorstError(const Rig& est, const Rig& truth) {
  double worst = 0.0;
  for (size_t c = 0; c < truth.cameras.size(); ++c)
    worst = std::max(worst, RotationAngleBetween(est.cameras[c].body_from_camera.linear(),
                                                 truth.cameras[c].body_from_camera.linear()));
  return worst / kDeg;
}

// RMS displacement [m] of ground points 1.5-4 m in front of camera `c`, seen through the true
// extrinsics and projected back to the ground with `est`: what the front end suffers.
double GroundError(const Rig& est, const Rig& truth, size_t c) {
  return GroundProjection(truth.cameras[c].body_from_camera, est.cameras[c].body_from_camera).rms_m;
}

ExtrinsicRefinementOptions TestOptions() {
  ExtrinsicRefinementOptions o;
  o.max_points_per_camera = 30;  // keeps the test fast; the drive has plenty of frames
  // The synthetic body never leans, so the S-curve's turns (up to 0.45 m/s^2) are usable.
  o.max_lateral_accel_mps2 = 1.0;
  o.max_longitudinal_accel_mps2 = 1e6;  // the test drive starts with a step in speed
  return o;
}

TEST(ExtrinsicRefinementTest, RecoversHalfDegreeRotationErrors) {
  const Rig truth = TrueRig();
  const Rig written = PerturbedRig(truth, 0.5, 0.0, 7);
  ASSERT_NEAR(WorstError(written, truth), 0.5, 1e-6);
  const ExtrinsicRefinementOptions o = TestOptions();
  const Drive drive = Simulate(truth, written, 11.0, 3);
  auto r = RefineExtrinsics(written, Selected(drive, o), drive.imu, drive.wheel, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->quality, CalibrationQuality::kAccepted) << r->message;
  EXPECT_LT(r->rms_after_m, 0.7 * r->rms_before_m) << r->message;
  for (size_t c = 0; c < truth.cameras.size(); ++c) {
    const double err = RotationAngleBetween(r->rig.cameras[c].body_from_camera.linear(),
                                            truth.cameras[c].body_from_camera.linear()) / kDeg;
    EXPECT_TRUE(r->cameras[c].estimated) << truth.cameras[c].name;
    EXPECT_LT(err, 0.1) << truth.cameras[c].name << ": " << r->message;
  }
  EXPECT_NEAR(r->gyro_bias_radps, 0.002, 5e-4);
}

// With 1 cm of (unestimated) translation error as well, the rotations absorb part of it: the
// rotation error stays above zero, but the ground points land where they belong.
TEST(ExtrinsicRefinementTest, WithTranslationErrorGroundProjectionImproves) {
  const Rig truth = TrueRig();
  const Rig written = PerturbedRig(truth, 0.5, 0.01, 8);
  const ExtrinsicRefinementOptions o = TestOptions();
  const Drive drive = Simulate(truth, written, 11.0, 4);
  auto r = RefineExtrinsics(written, Selected(drive, o), drive.imu, drive.wheel, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->quality, CalibrationQuality::kAccepted) << r->message;
  for (size_t c = 0; c < truth.cameras.size(); ++c) {
    const double before = GroundError(written, truth, c), after = GroundError(r->rig, truth, c);
    EXPECT_LT(after, 0.5 * before) << truth.cameras[c].name << " " << before << " -> " << after;
    EXPECT_LT(WorstError(r->rig, truth), 0.25);
  }
}

TEST(ExtrinsicRefinementTest, LeavesAnExactRigNearlyUnchanged) {
  const Rig truth = TrueRig();
  const ExtrinsicRefinementOptions o = TestOptions();
  const Drive drive = Simulate(truth, truth, 11.0, 5);
  auto r = RefineExtrinsics(truth, Selected(drive, o), drive.imu, drive.wheel, o);
  ASSERT_TRUE(r.ok()) << r.status();
  // Nothing to gain: the written rig is kept, and the estimate itself stays close.
  EXPECT_NE(r->quality, CalibrationQuality::kAccepted) << r->message;
  EXPECT_LT(WorstError(r->rig, truth), 0.05);
  for (const CameraCorrection& c : r->cameras) EXPECT_LT(c.angle_deg, 0.05) << c.name;
}

TEST(ExtrinsicRefinementTest, FreeHeightsRecoverAHeightErrorHeldHeightsStay) {
  const Rig truth = TrueRig();
  Rig written = truth;
  written.cameras[0].body_from_camera.translation().z() += 0.01;  // front written 1 cm high
  written.cameras[1].body_from_camera.translation().z() -= 0.01;  // rear 1 cm low
  ExtrinsicRefinementOptions o = TestOptions();
  EXPECT_GT(o.height_prior_sigma_m, 0.0);  // free by default
  const Drive drive = Simulate(truth, written, 11.0, 9);
  const std::vector<CalibrationFrame> frames = Selected(drive, o);
  // Held: the written heights stay.
  o.height_prior_sigma_m = 0.0;
  auto held = RefineExtrinsics(written, frames, drive.imu, drive.wheel, o);
  ASSERT_TRUE(held.ok()) << held.status();
  for (size_t c = 0; c < truth.cameras.size(); ++c) {
    EXPECT_EQ(held->cameras[c].height_m, 0.0) << truth.cameras[c].name;
    EXPECT_EQ(held->rig.cameras[c].body_from_camera.translation().z(),
              written.cameras[c].body_from_camera.translation().z());
  }
  o.height_prior_sigma_m = ExtrinsicRefinementOptions{}.height_prior_sigma_m;
  auto r = RefineExtrinsics(written, frames, drive.imu, drive.wheel, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->quality, CalibrationQuality::kAccepted) << r->message;
  EXPECT_NEAR(r->cameras[0].height_m, -0.01, 0.003) << r->message;
  EXPECT_NEAR(r->cameras[1].height_m, 0.01, 0.003) << r->message;
  for (size_t c = 0; c < 2; ++c) {
    const double before = GroundError(written, truth, c), after = GroundError(r->rig, truth, c);
    EXPECT_LT(after, 0.5 * before) << truth.cameras[c].name << " " << before << " -> " << after;
  }
}

// Tyres 0.6 % too large: the wheels' scale comes from the gyro in the S-curve's turns, so the
// free heights do not take the wheels' error (0.6 % of a 0.6-1 m height is 4-6 mm).
TEST(ExtrinsicRefinementTest, LearnsTheWheelScaleSoTheHeightsStay) {
  const Rig truth = TrueRig();
  ExtrinsicRefinementOptions o = TestOptions();
  ASSERT_TRUE(o.wheel_scale.enabled);
  ASSERT_GT(o.height_prior_sigma_m, 0.0);
  // The test's wheels and gyro are noise-free: the estimator is told they are good.
  o.wheel_scale.wheel_noise_sigma_mps = 0.002;
  o.wheel_scale.gyro_noise_sigma_radps = 0.0005;
  const Drive drive = Simulate(truth, truth, 11.0, 12, 1.006);
  const std::vector<CalibrationFrame> frames = Selected(drive, o);
  auto r = RefineExtrinsics(truth, frames, drive.imu, drive.wheel, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_NEAR(r->wheel_scale, 1.006, 0.001) << r->message;
  ExtrinsicRefinementOptions raw = o;
  raw.wheel_scale.enabled = false;
  auto u = RefineExtrinsics(truth, frames, drive.imu, drive.wheel, raw);
  ASSERT_TRUE(u.ok()) << u.status();
  EXPECT_EQ(u->wheel_scale, 1.0);
  double learned = 0.0, unlearned = 0.0;
  for (size_t c = 0; c < truth.cameras.size(); ++c) {
    learned += std::abs(r->cameras[c].height_m);
    unlearned += std::abs(u->cameras[c].height_m);
  }
  EXPECT_LT(learned, 0.5 * unlearned) << "mean height change " << learned / 4 << " vs " << unlearned / 4;
}

TEST(ExtrinsicRefinementTest, KeepsTheWrittenRigWithTooLittleData) {
  const Rig truth = TrueRig();
  const Rig written = PerturbedRig(truth, 0.5, 0.0, 9);
  const Drive drive = Simulate(truth, written, 2.0, 5);
  ExtrinsicRefinementOptions o;
  auto r = RefineExtrinsics(written, Selected(drive, o), drive.imu, drive.wheel, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->quality, CalibrationQuality::kTooLittleData);
  EXPECT_LT(WorstError(r->rig, written), 1e-12);
}

TEST(ExtrinsicRefinementTest, SelectionSkipsStandstill) {
  const Rig truth = TrueRig();
  const Drive drive = Simulate(truth, truth, 3.0, 6);
  std::vector<int64_t> ts;
  for (const auto& f : drive.frames) ts.push_back(f.timestamp_ns);
  ExtrinsicRefinementOptions o = TestOptions();
  o.min_frame_motion_m = 0.2;
  const std::vector<size_t> sel = SelectCalibrationFrames(ts, drive.imu, drive.wheel, o);
  // One frame of the first standing second, then every frame (0.25 m apart).
  ASSERT_FALSE(sel.empty());
  EXPECT_EQ(sel[0], 0u);
  EXPECT_GE(sel[1], 10u);
  EXPECT_EQ(sel.size(), 1u + (ts.size() - sel[1]));
  o.max_frames = 5;
  EXPECT_EQ(SelectCalibrationFrames(ts, drive.imu, drive.wheel, o).size(), 5u);
}

TEST(ExtrinsicRefinementTest, SelectionSkipsTurnsAndSpeedChanges) {
  const Rig truth = TrueRig();
  const Drive drive = Simulate(truth, truth, 9.0, 6);
  std::vector<int64_t> ts;
  for (const auto& f : drive.frames) ts.push_back(f.timestamp_ns);
  ExtrinsicRefinementOptions o;
  o.max_lateral_accel_mps2 = o.max_longitudinal_accel_mps2 = 0.3;  // steady driving only
  const std::vector<size_t> sel = SelectCalibrationFrames(ts, drive.imu, drive.wheel, o);
  ASSERT_FALSE(sel.empty());
  for (size_t i : sel) {
    const double t = ts[i] * 1e-9;
    // Not within 0.5 s of the start-up step, nor where 2.5 m/s * yaw rate exceeds 0.3 m/s^2
    // (|sin| > 0.67 of the 0.18 rad/s S-curve, with the window's margin).
    EXPECT_TRUE(t < 0.5 || t > 1.5) << t;
    if (t > 1.5) {
      EXPECT_LT(std::abs(std::sin(2.0 * M_PI * (t - 1.0) / 7.0)), 0.67) << t;
    }
  }
  EXPECT_GT(sel.size(), 10u);
}

// The default limits (1 m/s^2) keep the S-curve's turns (up to 0.45 m/s^2), where a side
// camera sees the markings sweep through its range, and skip only the start-up step.
TEST(ExtrinsicRefinementTest, DefaultSelectionKeepsTurnsAndSkipsTheStartUpStep) {
  const Rig truth = TrueRig();
  const Drive drive = Simulate(truth, truth, 9.0, 6);
  std::vector<int64_t> ts;
  for (const auto& f : drive.frames) ts.push_back(f.timestamp_ns);
  const ExtrinsicRefinementOptions o;
  const std::vector<size_t> sel = SelectCalibrationFrames(ts, drive.imu, drive.wheel, o);
  ASSERT_FALSE(sel.empty());
  int in_turns = 0;
  for (size_t i : sel) {
    const double t = ts[i] * 1e-9;
    // The step's window mean reaches 1 m/s^2 0.4 s after it.
    EXPECT_TRUE(t < 0.5 || t > 1.35) << t;
    if (t > 1.5 && std::abs(std::sin(2.0 * M_PI * (t - 1.0) / 7.0)) > 0.8) ++in_turns;
  }
  EXPECT_GE(in_turns, 3);
}

TEST(ExtrinsicRefinementTest, RejectsBadInput) {
  const Rig truth = TrueRig();
  std::vector<CalibrationFrame> frames(2);
  frames[0].timestamp_ns = 1;
  frames[1].timestamp_ns = 2;
  frames[1].points.push_back({{5.0, 0.0}, {1.0, 0.0}, 7, Label::kWhitePaint});
  auto r = RefineExtrinsics(truth, frames, {}, {});
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("camera 7"), std::string::npos);
  frames[1].points.clear();
  frames[1].timestamp_ns = 1;
  EXPECT_EQ(RefineExtrinsics(truth, frames, {}, {}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ExtrinsicRefinementTest, ApplyRotationCorrectionsRightMultiplies) {
  const Rig truth = TrueRig();
  const Eigen::Vector3d d(0.01, -0.002, 0.004);
  // Eigen's default constructor leaves a vector uninitialized: the other cameras' corrections
  // are zero explicitly (with `{}` this test read garbage and failed now and then).
  const Eigen::Vector3d z = Eigen::Vector3d::Zero();
  const Rig out = ApplyRotationCorrections(truth, {d, z, z, z});
  const Eigen::Matrix3d expect = truth.cameras[0].body_from_camera.linear() *
                                 Eigen::AngleAxisd(d.norm(), d.normalized()).toRotationMatrix();
  EXPECT_LT((out.cameras[0].body_from_camera.linear() - expect).norm(), 1e-12);
  EXPECT_NEAR(RotationAngleBetween(out.cameras[0].body_from_camera.linear(),
                                   truth.cameras[0].body_from_camera.linear()), d.norm(), 1e-12);
  EXPECT_LT(RotationAngleBetween(out.cameras[1].body_from_camera.linear(),
                                 truth.cameras[1].body_from_camera.linear()), 1e-12);
}

}  // namespace
}  // namespace lessmap
