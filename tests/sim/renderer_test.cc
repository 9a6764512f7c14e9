#include "tests/sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "tests/sim/camera_rig.h"

namespace lessmap::sim {
namespace {

// A hand-built lot: asphalt with texture, white slot lines (some at 60 degrees), a yellow
// lane line and a stop bar, rasterized by pixel-centre inclusion so the label raster is
// exact to half a cell.
Marking Rect(int id, Eigen::Vector2d centre, double len, double width, double yaw, Label colour) {
  Marking m;
  m.id = id;
  m.colour = colour;
  const Eigen::Rotation2Dd r(yaw);
  for (auto [sx, sy] : {std::pair{1, 1}, {-1, 1}, {-1, -1}, {1, -1}})
    m.polygon.push_back(centre + r * Eigen::Vector2d(sx * len / 2, sy * width / 2));
  std::reverse(m.polygon.begin(), m.polygon.end());
  std::rotate(m.polygon.begin(), m.polygon.begin() + 1, m.polygon.end());
  return m;
}

bool InsideConvex(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  bool pos = false, neg = false;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d a = poly[i], b = poly[(i + 1) % poly.size()];
    const double c = (b - a).x() * (p - a).y() - (b - a).y() * (p - a).x();
    pos |= c > 0;
    neg |= c < 0;
  }
  return !(pos && neg);
}

World HandWorld(bool with_car) {
  World w;
  w.name = "hand";
  w.bounds = Eigen::AlignedBox2d(Eigen::Vector2d(-20, -16), Eigen::Vector2d(30, 16));
  w.raster_mpp = 0.02;
  w.raster_origin = w.bounds.min();
  const int cols = 2500, rows = 1600;
  int id = 0;
  for (int i = 0; i < 8; ++i) {  // slot lines left of the aisle, 2.5 m apart
    w.markings.push_back(Rect(id++, {-6.0 + 2.5 * i, 5.5}, 5.0, 0.15, M_PI / 2, Label::kWhitePaint));
    w.markings.push_back(Rect(id++, {-6.0 + 2.5 * i, -5.5}, 5.0, 0.12, M_PI / 3, Label::kWhitePaint));
  }
  w.markings.push_back(Rect(id++, {5.0, 2.9}, 24.0, 0.15, 0.0, Label::kWhitePaint));  // slot ends
  w.markings.push_back(Rect(id++, {4.0, 0.0}, 18.0, 0.12, 0.02, Label::kYellowPaint));  // lane
  w.markings.push_back(Rect(id++, {16.0, -1.0}, 3.0, 0.4, M_PI / 2, Label::kWhitePaint));  // stop
  if (with_car) {
    Occluder car;
    car.center = {13.5, 0.0};
    car.yaw = 0.05;
    car.half_extent = {2.3, 0.9};
    car.height = 1.5;
    car.colour_bgr = {40, 40, 160};
    w.occluders.push_back(car);
  }
  w.albedo = cv::Mat3b(rows, cols);
  w.labels = cv::Mat1b(rows, cols, uchar(Label::kGround));
  std::mt19937 rng(3);
  std::normal_distribution<float> n(0.f, 6.f);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const uchar g = cv::saturate_cast<uchar>(88 + n(rng));
      w.albedo.at<cv::Vec3b>(r, c) = {g, g, uchar(g + 2)};
    }
  for (const Marking& m : w.markings) {
    Eigen::AlignedBox2d bb;
    for (const auto& p : m.polygon) bb.extend(p);
    const int c0 = std::max(0, int((bb.min().x() - w.raster_origin.x()) / w.raster_mpp) - 1);
    const int c1 = std::min(cols - 1, int((bb.max().x() - w.raster_origin.x()) / w.raster_mpp) + 1);
    const int r0 = std::max(0, int((bb.min().y() - w.raster_origin.y()) / w.raster_mpp) - 1);
    const int r1 = std::min(rows - 1, int((bb.max().y() - w.raster_origin.y()) / w.raster_mpp) + 1);
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) {
        const Eigen::Vector2d p = w.raster_origin + w.raster_mpp * Eigen::Vector2d(c + 0.5, r + 0.5);
        if (!InsideConvex(m.polygon, p)) continue;
        w.labels.at<uchar>(r, c) = uchar(m.colour);
        w.albedo.at<cv::Vec3b>(r, c) =
            m.colour == Label::kWhitePaint ? cv::Vec3b(225, 228, 228) : cv::Vec3b(40, 185, 215);
      }
  }
  return w;
}

Eigen::Isometry3d Pose(double x, double y, double yaw, double pitch_deg = 0, double roll_deg = 0) {
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  p.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(pitch_deg * M_PI / 180, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll_deg * M_PI / 180, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  p.translation() << x, y, 0.0;
  return p;
}

// Median distance [px] from the world's marking edges, projected with `calib` and the
// ground-truth pose, to the nearest marking/ground boundary of the rendered label masks.
double MedianEdgeDistance(const Renderer& r, const Rig& calib, const Eigen::Isometry3d& pose,
                          const std::vector<cv::Mat>& labels, size_t* count) {
  std::vector<double> dist;
  for (size_t k = 0; k < calib.cameras.size(); ++k) {
    const CameraInfo& cam = calib.cameras[k];
    const Eigen::Isometry3d camera_from_world = (pose * cam.body_from_camera).inverse();
    const cv::Mat& lab = labels[k];
    auto is_paint = [&](int u, int v) { return IsMarking(Label(lab.at<uchar>(v, u))); };
    auto is_ground = [&](int u, int v) { return lab.at<uchar>(v, u) == uchar(Label::kGround); };
    for (const Marking& m : r.world().markings) {
      for (size_t i = 0; i < m.polygon.size(); ++i) {
        const Eigen::Vector2d a = m.polygon[i], b = m.polygon[(i + 1) % m.polygon.size()];
        const int steps = std::max(1, int((b - a).norm() / 0.02));
        for (int s = 0; s < steps; ++s) {
          const Eigen::Vector2d p = a + (b - a) * ((s + 0.5) / steps);
          const Eigen::Vector3d pc = camera_from_world * Eigen::Vector3d(p.x(), p.y(), 0.0);
          if (pc.norm() > 12.0) continue;
          Eigen::Vector2d uv;
          if (!cam.model.RayToPixel(pc.normalized(), &uv)) continue;
          const int u0 = int(std::lround(uv.x())), v0 = int(std::lround(uv.y()));
          constexpr int kWin = 6;
          if (u0 < kWin || v0 < kWin || u0 >= lab.cols - kWin || v0 >= lab.rows - kWin) continue;
          // Only edges seen unoccluded: the window holds ground and paint only.
          bool clean = true;
          for (int dv = -2; dv <= 2 && clean; ++dv)
            for (int du = -2; du <= 2 && clean; ++du)
              clean = is_paint(u0 + du, v0 + dv) || is_ground(u0 + du, v0 + dv);
          if (!clean) continue;
          // Boundary points: midpoints of 4-neighbour paint/ground pixel pairs.
          double best = 1e9;
          for (int v = v0 - kWin; v <= v0 + kWin; ++v)
            for (int u = u0 - kWin; u <= u0 + kWin; ++u) {
              if (!is_paint(u, v)) continue;
              for (auto [du, dv] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}})
                if (is_ground(u + du, v + dv))
                  best = std::min(best, (Eigen::Vector2d(u + 0.5 * du, v + 0.5 * dv) - uv).norm());
            }
          dist.push_back(std::min(best, double(kWin)));
        }
      }
    }
  }
  *count = dist.size();
  if (dist.empty()) return 1e9;
  std::nth_element(dist.begin(), dist.begin() + dist.size() / 2, dist.end());
  return dist[dist.size() / 2];
}

class RendererTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto rig = MakeSurroundRig(640, 480);
    ASSERT_TRUE(rig.ok());
    rig_ = *rig;
  }
  Rig rig_;
};

TEST_F(RendererTest, GeometryMatchesTheCalibration) {
  const World world = HandWorld(false);
  RenderOptions opt;
  opt.sensor_noise = false;
  auto r = Renderer::Create(rig_, &world, opt);
  ASSERT_TRUE(r.ok()) << r.status();
  // A wobbling body (pitch and roll) over the aisle.
  for (const Eigen::Isometry3d& pose : {Pose(0.0, 0.0, 0.0), Pose(1.0, 0.3, 0.2, 1.2, -0.8)}) {
    std::vector<cv::Mat> bgr, labels;
    r->Render(pose, 0, &bgr, &labels);
    size_t n0 = 0, n1 = 0;
    const double exact = MedianEdgeDistance(*r, rig_, pose, labels, &n0);
    const Rig calib = PerturbRig(rig_, 0.5, 0.01, 11);
    const double perturbed = MedianEdgeDistance(*r, calib, pose, labels, &n1);
    // f of the equidistant fisheye: the image circle (half the width) spans 95 degrees.
    const double f_px = 320.0 / (95.0 * M_PI / 180.0);
    // A 0.5 degree rotation moves image points by at most f * 0.5 deg * (pi / 2) (the
    // tangential shift at 90 degrees off axis), 1 cm at >= 1 m adds f * 0.01; +1 px for
    // label quantization.
    const double bound = f_px * (0.5 * M_PI / 180.0) * (M_PI / 2) + f_px * 0.01 + 1.0;
    std::printf("edge-to-label-boundary median: exact calib %.3f px (%zu pts), 0.5 deg / 1 cm "
                "error %.3f px (%zu pts), bound %.2f px\n",
                exact, n0, perturbed, n1, bound);
    EXPECT_GT(n0, 2000u);
    EXPECT_LT(exact, 1.0);
    EXPECT_GT(perturbed, exact);
    EXPECT_LT(perturbed, bound);
  }
}

TEST_F(RendererTest, WobbleMovesWhereRaysMeetTheGround) {
  const World world = HandWorld(false);
  RenderOptions opt;
  opt.sensor_noise = false;
  auto r = Renderer::Create(rig_, &world, opt);
  ASSERT_TRUE(r.ok());
  std::vector<cv::Mat> flat_bgr, flat_lab, pitched_bgr, pitched_lab;
  r->Render(Pose(0, 0, 0), 0, &flat_bgr, &flat_lab);
  r->Render(Pose(0, 0, 0, 1.5, 0), 0, &pitched_bgr, &pitched_lab);
  // Checked against the flat-pose projection: using the flat pose for a pitched body is off.
  size_t n = 0;
  const double with_flat_pose = MedianEdgeDistance(*r, rig_, Pose(0, 0, 0), pitched_lab, &n);
  const double with_true_pose = MedianEdgeDistance(*r, rig_, Pose(0, 0, 0, 1.5, 0), pitched_lab, &n);
  EXPECT_LT(with_true_pose, 1.0);
  EXPECT_GT(with_flat_pose, with_true_pose + 0.3);
}

TEST_F(RendererTest, LabelsAgreeWithImagesAndImageCircleIsBlack) {
  const World world = HandWorld(false);
  auto r = Renderer::Create(rig_, &world, RenderOptions{});
  ASSERT_TRUE(r.ok());
  std::vector<cv::Mat> bgr, labels;
  r->Render(Pose(0.5, 0.0, 0.0), 3, &bgr, &labels);
  for (size_t k = 0; k < 4; ++k) {
    cv::Mat gray;
    cv::cvtColor(bgr[k], gray, cv::COLOR_BGR2GRAY);
    // Interior pixels only (blur mixes at boundaries).
    cv::Mat paint = labels[k] == uchar(Label::kWhitePaint), ground = labels[k] == uchar(Label::kGround);
    cv::erode(paint, paint, cv::Mat());
    cv::erode(ground, ground, cv::Mat());
    ASSERT_GT(cv::countNonZero(paint), 60) << rig_.cameras[k].name;
    ASSERT_GT(cv::countNonZero(ground), 10000) << rig_.cameras[k].name;
    const double paint_mean = cv::mean(gray, paint)[0], ground_mean = cv::mean(gray, ground)[0];
    EXPECT_GT(paint_mean, ground_mean + 50.0) << rig_.cameras[k].name;
    // Nearly every paint pixel is brighter than the mean ground.
    cv::Mat bright = (gray > ground_mean + 20.0) & paint;
    EXPECT_GT(cv::countNonZero(bright), 0.9 * cv::countNonZero(paint)) << rig_.cameras[k].name;
    // Outside the image circle: black and kInvalid (the corners of a 4:3 image).
    for (auto [u, v] : {std::pair{0, 0}, {639, 0}, {0, 479}, {639, 479}}) {
      EXPECT_EQ(bgr[k].at<cv::Vec3b>(v, u), cv::Vec3b(0, 0, 0));
      EXPECT_EQ(labels[k].at<uchar>(v, u), uchar(Label::kInvalid));
    }
    // Yellow paint is yellow: red and green above blue.
    cv::Mat yellow = labels[k] == uchar(Label::kYellowPaint);
    cv::erode(yellow, yellow, cv::Mat());
    if (cv::countNonZero(yellow) > 50) {
      const cv::Scalar m = cv::mean(bgr[k], yellow);
      EXPECT_GT(m[2], m[0] + 30) << rig_.cameras[k].name;
    }
  }
}

TEST_F(RendererTest, EachPresetRendersAndDiffers) {
  const World world = HandWorld(true);
  std::vector<std::vector<cv::Mat>> images;
  std::vector<cv::Mat> first_labels;
  std::vector<double> means;
  for (const std::string& name : PresetNames()) {
    RenderOptions opt;
    opt.preset = name;
    auto r = Renderer::Create(rig_, &world, opt);
    ASSERT_TRUE(r.ok()) << name;
    std::vector<cv::Mat> bgr, labels;
    r->Render(Pose(2.0, 0.0, 0.0), 0, &bgr, &labels);
    double mean = 0;
    for (const auto& im : bgr) mean += cv::mean(im)[0] + cv::mean(im)[1] + cv::mean(im)[2];
    means.push_back(mean / 12);
    std::printf("preset %-13s mean level %.1f\n", name.c_str(), means.back());
    if (first_labels.empty()) first_labels = labels;
    for (size_t k = 0; k < 4; ++k)  // lighting never changes the geometry
      EXPECT_EQ(cv::countNonZero(labels[k] != first_labels[k]), 0) << name;
    images.push_back(bgr);
  }
  for (size_t a = 0; a < images.size(); ++a)
    for (size_t b = a + 1; b < images.size(); ++b) {
      cv::Mat diff;
      cv::absdiff(images[a][0], images[b][0], diff);
      EXPECT_GT(cv::mean(diff)[0] + cv::mean(diff)[1] + cv::mean(diff)[2], 15.0)
          << PresetNames()[a] << " vs " << PresetNames()[b];
    }
  EXPECT_LT(means[1], means[0] * 0.8);  // dusk darker than sunny
  EXPECT_LT(means[3], means[0] * 0.7);  // night darker than sunny
}

TEST_F(RendererTest, NoiseChangesPerFrameButIsDeterministic) {
  const World world = HandWorld(false);
  auto r = Renderer::Create(rig_, &world, RenderOptions{});
  ASSERT_TRUE(r.ok());
  std::vector<cv::Mat> a, b, c;
  r->Render(Pose(0, 0, 0), 5, &a, nullptr);
  r->Render(Pose(0, 0, 0), 5, &b, nullptr);
  r->Render(Pose(0, 0, 0), 6, &c, nullptr);
  EXPECT_EQ(cv::norm(a[0], b[0], cv::NORM_L1), 0.0);
  cv::Mat diff;
  cv::absdiff(a[0], c[0], diff);
  EXPECT_GT(cv::mean(diff)[0], 0.5);
}

// The sensor noise follows its model: the difference of a noisy and a noise-free frame (same
// frame index, so the same exposure) has variance read^2 + shot * level (+ rounding).
TEST_F(RendererTest, NoiseFollowsTheReadAndShotNoiseModel) {
  const World world = HandWorld(false);
  for (const std::string& name : {std::string("sunny"), std::string("night_indoor")}) {
    RenderOptions noisy;
    noisy.preset = name;
    RenderOptions clean = noisy;
    clean.sensor_noise = false;
    auto rn = Renderer::Create(rig_, &world, noisy);
    auto rc = Renderer::Create(rig_, &world, clean);
    ASSERT_TRUE(rn.ok() && rc.ok());
    std::vector<cv::Mat> a, b, la;
    rn->Render(Pose(0.5, 0.0, 0.0), 7, &a, &la);
    rc->Render(Pose(0.5, 0.0, 0.0), 7, &b, nullptr);
    const LightingPreset& p = rn->preset();
    double measured = 0.0, expected = 0.0;
    size_t n = 0;
    for (size_t k = 0; k < 4; ++k)
      for (int v = 0; v < a[k].rows; ++v)
        for (int u = 0; u < a[k].cols; ++u) {
          if (la[k].at<uchar>(v, u) != uchar(Label::kGround)) continue;
          const cv::Vec3b x = a[k].at<cv::Vec3b>(v, u), y = b[k].at<cv::Vec3b>(v, u);
          for (int ch = 0; ch < 3; ++ch) {
            if (y[ch] < 8 || y[ch] > 247) continue;  // clipped
            const double d = double(x[ch]) - y[ch];
            measured += d * d;
            expected += p.read_noise * p.read_noise + p.shot_noise * y[ch] + 1.0 / 6.0;
            ++n;
          }
        }
    ASSERT_GT(n, 100000u) << name;
    const double ratio = std::sqrt(measured / expected);
    std::printf("preset %-13s noise sigma measured / model %.3f (%zu samples)\n", name.c_str(),
                ratio, n);
    EXPECT_NEAR(ratio, 1.0, 0.08) << name;
  }
}

TEST_F(RendererTest, CarInFrontOccludesTheGround) {
  const World with_car = HandWorld(true), without = HandWorld(false);
  RenderOptions opt;
  opt.sensor_noise = false;
  auto r_car = Renderer::Create(rig_, &with_car, opt);
  auto r_free = Renderer::Create(rig_, &without, opt);
  ASSERT_TRUE(r_car.ok() && r_free.ok());
  const Eigen::Isometry3d pose = Pose(0.0, 0.0, 0.0);  // car centre 13.5 m ahead
  std::vector<cv::Mat> bgr_car, lab_car, bgr_free, lab_free;
  r_car->Render(pose, 0, &bgr_car, &lab_car);
  r_free->Render(pose, 0, &bgr_free, &lab_free);
  const CameraInfo& front = rig_.cameras[0];
  const Eigen::Isometry3d camera_from_world = (pose * front.body_from_camera).inverse();
  auto pixel = [&](const Eigen::Vector3d& pw) {
    Eigen::Vector2d uv;
    EXPECT_TRUE(front.model.RayToPixel((camera_from_world * pw).normalized(), &uv));
    return cv::Point(int(std::lround(uv.x())), int(std::lround(uv.y())));
  };
  // The car's rear face (x = 11.2) seen at mid height, and ground just behind the car that
  // the car hides: kOther with the car, ground without it.
  for (const Eigen::Vector3d& pw : {Eigen::Vector3d(11.2, 0.0, 0.8), Eigen::Vector3d(11.2, 0.5, 0.3),
                                    Eigen::Vector3d(12.5, 0.0, 0.0), Eigen::Vector3d(14.0, -0.4, 0.0)}) {
    const cv::Point p = pixel(pw);
    EXPECT_EQ(lab_car[0].at<uchar>(p), uchar(Label::kOther)) << pw.transpose();
    if (pw.z() == 0.0) {
      EXPECT_NE(lab_free[0].at<uchar>(p), uchar(Label::kOther)) << pw.transpose();
    }
  }
  // Ground before the car is still visible.
  EXPECT_NE(lab_car[0].at<uchar>(pixel({9.0, 0.0, 0.0})), uchar(Label::kOther));
  // The car is red: its pixels are redder than the ground's.
  cv::Mat car_mask = (lab_car[0] == uchar(Label::kOther)) & (lab_free[0] != uchar(Label::kOther));
  ASSERT_GT(cv::countNonZero(car_mask), 500);
  const cv::Scalar m = cv::mean(bgr_car[0], car_mask);
  EXPECT_GT(m[2], m[0] + 20);
  // The rear camera does not see the car.
  cv::Mat rear_diff = lab_car[1] != lab_free[1];
  EXPECT_EQ(cv::countNonZero(rear_diff), 0);
}

TEST_F(RendererTest, UnknownPresetAndBadInputsAreRejected) {
  auto p = ParsePreset("foggy");
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(p.status().message().find("'foggy'"), std::string::npos);
  EXPECT_NE(p.status().message().find("sunny, dusk, cloudy, night_indoor"), std::string::npos);
  const World world = HandWorld(false);
  RenderOptions opt;
  opt.preset = "foggy";
  EXPECT_EQ(Renderer::Create(rig_, &world, opt).status().code(), absl::StatusCode::kInvalidArgument);
  opt = RenderOptions{};
  opt.max_range_m = -1;
  EXPECT_EQ(Renderer::Create(rig_, &world, opt).status().code(), absl::StatusCode::kInvalidArgument);
  World empty;
  empty.name = "empty";
  auto e = Renderer::Create(rig_, &empty, RenderOptions{});
  EXPECT_EQ(e.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(e.status().message().find("RasterizeWorld"), std::string::npos);
  EXPECT_EQ(Renderer::Create(rig_, nullptr, RenderOptions{}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(RendererTest, OneAndTwoThreadsRenderTheSameFrame) {
  const World world = HandWorld(true);
  RenderOptions one;
  one.num_threads = 1;
  RenderOptions two;
  two.num_threads = 2;
  auto r1 = Renderer::Create(rig_, &world, one);
  auto r2 = Renderer::Create(rig_, &world, two);
  ASSERT_TRUE(r1.ok() && r2.ok());
  std::vector<cv::Mat> a, la, b, lb;
  r1->Render(Pose(3, 0.2, 0.1), 9, &a, &la);
  r2->Render(Pose(3, 0.2, 0.1), 9, &b, &lb);
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(cv::norm(a[k], b[k], cv::NORM_L1), 0.0);
    EXPECT_EQ(cv::norm(la[k], lb[k], cv::NORM_L1), 0.0);
  }
}

}  // namespace
}  // namespace lessmap::sim
