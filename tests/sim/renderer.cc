#include "tests/sim/renderer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <random>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace lessmap::sim {
namespace {

// Per-pixel kind byte: low bits the mip level, high bits what the pixel sees.
constexpr uint8_t kLevelMask = 0x03;
constexpr uint8_t kOutside = 0x80;  // outside the image circle: black, kInvalid
constexpr uint8_t kEgo = 0x40;      // the vehicle's own body: fixed radiance, kOther

constexpr int kNoiseRows = 512, kNoiseCols = 4096;  // powers of two: wrap by mask
constexpr float kNoiseScale = 24.f;                 // int8 units per standard deviation
constexpr float kInf = std::numeric_limits<float>::infinity();

// The vehicle's body as a box in B (cameras sit just outside it).
constexpr float kEgoMin[3] = {-0.95f, -0.90f, 0.32f};
constexpr float kEgoMax[3] = {3.65f, 0.90f, 1.45f};
const cv::Vec3b kEgoColour(150, 148, 145);

uint64_t SplitMix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Slab test of the ray o + t d against the axis-aligned box [lo, hi]; returns the entry
// distance (or kInf) and the entry axis (0..2) with its sign (+1: the max face).
inline float SlabHit(const float o[3], const float d[3], const float lo[3], const float hi[3],
                     int* axis, int* sign) {
  float tmin = 0.f, tmax = kInf;
  int ax = -1, sg = 0;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-9f) {
      if (o[i] < lo[i] || o[i] > hi[i]) return kInf;
      continue;
    }
    const float inv = 1.f / d[i];
    float t1 = (lo[i] - o[i]) * inv, t2 = (hi[i] - o[i]) * inv;
    int s = -1;
    if (t1 > t2) {
      std::swap(t1, t2);
      s = 1;
    }
    if (t1 > tmin) {
      tmin = t1;
      ax = i;
      sg = s;
    }
    tmax = std::min(tmax, t2);
    if (tmax < tmin) return kInf;
  }
  if (ax < 0) return kInf;  // origin inside the box
  *axis = ax;
  *sign = sg;
  return tmin;
}

}  // namespace

struct Renderer::CameraTables {
  int width = 0, height = 0;
  std::vector<float> ray_cam;   // 3 floats per pixel, camera frame
  std::vector<float> ray_body;  // 3 floats per pixel, body frame
  std::vector<uint8_t> kind;    // kOutside / kEgo / mip level
  std::vector<float> vignette;  // optical brightness falloff
  cv::Mat3b ego_radiance;       // radiance of ego-body pixels
  Eigen::Vector3f exposure_bgr{1.f, 1.f, 1.f};  // gain x exposure x white balance
  double circle_angle = M_PI / 2;               // image circle radius, angle from the axis
};

// An occluder prepared for one frame: its frame in W and its face radiances.
struct Renderer::Box {
  float c = 1.f, s = 0.f;             // yaw cos/sin
  float cx = 0.f, cy = 0.f;           // centre in W
  float lo[3], hi[3];                 // extent in the box frame
  Eigen::Vector3f face[3][2];         // radiance per axis and side (-, +)
  Eigen::Vector3f glass[2][2];        // car windows on the x/y side faces
  bool car = true;
  float glass_lo = 0.f, glass_hi = 0.f;  // window band heights
  const Occluder* occ = nullptr;
};

absl::StatusOr<Renderer> Renderer::Create(const Rig& true_rig, const World* world,
                                          RenderOptions options) {
  if (world == nullptr) return absl::InvalidArgumentError("Renderer: world is null");
  if (true_rig.cameras.empty()) return absl::InvalidArgumentError("Renderer: rig has no cameras");
  if (!(options.max_range_m > 0.0))
    return absl::InvalidArgumentError(
        absl::StrCat("Renderer: max_range_m must be positive, got ", options.max_range_m));
  if (options.num_threads < 1 || options.num_threads > 64)
    return absl::InvalidArgumentError(
        absl::StrCat("Renderer: num_threads must be 1..64, got ", options.num_threads));
  auto preset = ParsePreset(options.preset);
  if (!preset.ok()) return preset.status();
  if (world->labels.empty() || world->labels.type() != CV_8U ||
      world->labels.size() != world->albedo.size())
    return absl::FailedPreconditionError(absl::StrCat(
        "world '", world->name, "' has no label raster matching its albedo (run RasterizeWorld)"));
  auto baked = BakeLighting(*world, *preset, options.seed);
  if (!baked.ok()) return baked.status();

  Renderer r;
  r.rig_ = true_rig;
  r.world_ = world;
  r.options_ = options;
  r.preset_ = *preset;
  r.lighting_ = std::make_shared<BakedLighting>(*std::move(baked));

  // Ground that exists: the world bounds clipped to the raster.
  const double mpp = world->raster_mpp;
  Eigen::AlignedBox2d raster(world->raster_origin,
                             world->raster_origin +
                                 mpp * Eigen::Vector2d(world->albedo.cols, world->albedo.rows));
  const Eigen::AlignedBox2d area =
      world->bounds.isEmpty() ? raster : world->bounds.intersection(raster);
  r.ground_area_ = Eigen::AlignedBox2f(area.min().cast<float>(), area.max().cast<float>());

  std::mt19937_64 rng(SplitMix(options.seed ^ 0xA5A5));
  std::normal_distribution<float> n01(0.f, 1.f);
  const float ego_lo[3] = {kEgoMin[0], kEgoMin[1], kEgoMin[2]};
  const float ego_hi[3] = {kEgoMax[0], kEgoMax[1], kEgoMax[2]};
  for (const CameraInfo& cam : true_rig.cameras) {
    auto t = std::make_shared<CameraTables>();
    const int w = cam.model.width(), h = cam.model.height();
    t->width = w;
    t->height = h;
    const size_t n = static_cast<size_t>(w) * h;
    t->ray_cam.resize(3 * n);
    t->ray_body.resize(3 * n);
    t->kind.assign(n, 0);
    t->vignette.assign(n, 0.f);
    t->ego_radiance = cv::Mat3b(h, w, cv::Vec3b(0, 0, 0));
    const Eigen::Matrix3d rbc = cam.body_from_camera.linear();
    const Eigen::Vector3d cb = cam.body_from_camera.translation();
    const double half_fov = cam.model.MaxAngleFromAxis() > 0
                                ? std::min(cam.model.MaxAngleFromAxis(), M_PI)
                                : M_PI / 2;
    // The image circle: MakeFisheyeModel fits it to the width, so its rim is the angle at
    // the horizontal image edge through the centre.
    Eigen::Vector3d edge_ray = cam.model.PixelToRay(
        Eigen::Vector2d(0.0, cam.model.center_row()));
    const double circle_angle = std::min(half_fov, std::acos(std::clamp(edge_ray.z(), -1.0, 1.0)));
    t->circle_angle = circle_angle;
    // Ground points at the identity pose for the mip level footprint.
    std::vector<Eigen::Vector2f> ground(n, Eigen::Vector2f(NAN, NAN));
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const size_t i = static_cast<size_t>(v) * w + u;
        const Eigen::Vector3d rc = cam.model.PixelToRay(Eigen::Vector2d(u, v));
        const Eigen::Vector3d rb = rbc * rc;
        for (int k = 0; k < 3; ++k) {
          t->ray_cam[3 * i + k] = static_cast<float>(rc[k]);
          t->ray_body[3 * i + k] = static_cast<float>(rb[k]);
        }
        const double angle = std::acos(std::clamp(rc.z(), -1.0, 1.0));
        if (angle > circle_angle) {
          t->kind[i] = kOutside;
          continue;
        }
        const double rel = angle / circle_angle;
        t->vignette[i] = static_cast<float>(1.0 - preset->vignetting * rel * rel);
        if (options.render_ego_body) {
          const float o[3] = {float(cb.x()), float(cb.y()), float(cb.z())};
          const float d[3] = {float(rb.x()), float(rb.y()), float(rb.z())};
          int axis = 0, sign = 0;
          if (SlabHit(o, d, ego_lo, ego_hi, &axis, &sign) < kInf) {
            t->kind[i] = kEgo;
            Eigen::Vector3f nrm = Eigen::Vector3f::Zero();
            nrm[axis] = static_cast<float>(sign);
            BakedLighting flat;  // the body's own shading ignores the sun's azimuth
            const Eigen::Vector3f rad = ShadeFace(
                *preset, flat, Eigen::Vector3f(kEgoColour[0], kEgoColour[1], kEgoColour[2]), nrm);
            for (int k = 0; k < 3; ++k)
              t->ego_radiance(v, u)[k] = cv::saturate_cast<uchar>(rad[k]);
            continue;
          }
        }
        if (rb.z() < -1e-3) {
          const double s = -cb.z() / rb.z();
          ground[i] = Eigen::Vector2f(float(cb.x() + s * rb.x()), float(cb.y() + s * rb.y()));
        }
      }
    }
    // Mip level from the ground footprint (geometric mean of the two pixel steps).
    for (int v = 0; v + 1 < h; ++v) {
      for (int u = 0; u + 1 < w; ++u) {
        const size_t i = static_cast<size_t>(v) * w + u;
        if (t->kind[i] & (kOutside | kEgo)) continue;
        const Eigen::Vector2f& g = ground[i];
        const Eigen::Vector2f& gu = ground[i + 1];
        const Eigen::Vector2f& gv = ground[i + w];
        if (!g.allFinite() || !gu.allFinite() || !gv.allFinite()) {
          t->kind[i] |= kNumMipLevels - 1;
          continue;
        }
        const double foot = std::sqrt((gu - g).norm() * (gv - g).norm()) / mpp;
        const int level = foot <= 1.0 ? 0 : static_cast<int>(std::floor(std::log2(foot) + 0.5));
        t->kind[i] |= static_cast<uint8_t>(std::clamp(level, 0, kNumMipLevels - 1));
      }
    }
    // Per-camera exposure and white balance differences.
    const float exposure = std::max(0.5f, 1.f + preset->exposure_spread * n01(rng));
    for (int k = 0; k < 3; ++k)
      t->exposure_bgr[k] = preset->gain * exposure * (1.f + 0.02f * n01(rng));
    r.cams_.push_back(std::move(t));
  }

  auto noise = std::make_shared<std::vector<int8_t>>(size_t(kNoiseRows) * kNoiseCols);
  for (int8_t& v : *noise)
    v = static_cast<int8_t>(std::clamp(std::lround(n01(rng) * kNoiseScale), -127l, 127l));
  r.noise_ = std::move(noise);
  return r;
}

Eigen::Vector3f Renderer::RayInCamera(size_t cam, int u, int v) const {
  const auto& t = *cams_[cam];
  const float* p = &t.ray_cam[3 * (size_t(v) * t.width + u)];
  return {p[0], p[1], p[2]};
}

Eigen::Vector3f Renderer::RayInBody(size_t cam, int u, int v) const {
  const auto& t = *cams_[cam];
  const float* p = &t.ray_body[3 * (size_t(v) * t.width + u)];
  return {p[0], p[1], p[2]};
}

bool Renderer::SeesScene(size_t cam, int u, int v) const {
  const auto& t = *cams_[cam];
  return (t.kind[size_t(v) * t.width + u] & (kOutside | kEgo)) == 0;
}

void Renderer::Render(const Eigen::Isometry3d& world_from_body, int64_t frame_index,
                      std::vector<cv::Mat>* bgr, std::vector<cv::Mat>* labels) const {
  const size_t ncam = cams_.size();
  bgr->resize(ncam);
  std::vector<cv::Mat> scratch_labels;
  std::vector<cv::Mat>* lab = labels ? labels : &scratch_labels;
  lab->resize(ncam);
  for (size_t k = 0; k < ncam; ++k) {
    (*bgr)[k].create(cams_[k]->height, cams_[k]->width, CV_8UC3);
    (*lab)[k].create(cams_[k]->height, cams_[k]->width, CV_8U);
  }

  // Occluders that can appear within range: test only these, per camera only inside their
  // projected bounding box.
  std::vector<Box> boxes;
  const Eigen::Vector2d body_xy = world_from_body.translation().head<2>();
  const double reach = options_.max_range_m + 8.0;
  for (const Occluder& o : world_->occluders) {
    if ((o.center - body_xy).norm() - o.half_extent.norm() > reach) continue;
    Box b;
    b.occ = &o;
    b.c = static_cast<float>(std::cos(o.yaw));
    b.s = static_cast<float>(std::sin(o.yaw));
    b.cx = static_cast<float>(o.center.x());
    b.cy = static_cast<float>(o.center.y());
    b.lo[0] = -float(o.half_extent.x());
    b.hi[0] = float(o.half_extent.x());
    b.lo[1] = -float(o.half_extent.y());
    b.hi[1] = float(o.half_extent.y());
    b.lo[2] = 0.f;
    b.hi[2] = float(o.height);
    b.car = o.kind == Occluder::Kind::kCar;
    const Eigen::Vector3f col(o.colour_bgr[0], o.colour_bgr[1], o.colour_bgr[2]);
    const Eigen::Vector3f glass_col(38.f, 34.f, 30.f);
    for (int axis = 0; axis < 3; ++axis) {
      for (int side = 0; side < 2; ++side) {
        Eigen::Vector3f n_box = Eigen::Vector3f::Zero();
        n_box[axis] = side ? 1.f : -1.f;
        const Eigen::Vector3f n_world(b.c * n_box.x() - b.s * n_box.y(),
                                      b.s * n_box.x() + b.c * n_box.y(), n_box.z());
        b.face[axis][side] = ShadeFace(preset_, *lighting_, col, n_world);
        if (axis < 2) b.glass[axis][side] = ShadeFace(preset_, *lighting_, glass_col, n_world);
      }
    }
    b.glass_lo = 0.58f * b.hi[2];
    b.glass_hi = 0.92f * b.hi[2];
    boxes.push_back(b);
  }

  std::atomic<size_t> next{0};
  auto worker = [&]() {
    for (size_t k; (k = next.fetch_add(1)) < ncam;)
      RenderCamera(k, world_from_body, frame_index, boxes, &(*bgr)[k], &(*lab)[k]);
  };
  const int extra = std::min<int>(options_.num_threads, static_cast<int>(ncam)) - 1;
  std::vector<std::thread> threads;
  for (int i = 0; i < extra; ++i) threads.emplace_back(worker);
  worker();
  for (auto& th : threads) th.join();
}

void Renderer::RenderCamera(size_t cam, const Eigen::Isometry3d& world_from_body,
                            int64_t frame_index, const std::vector<Box>& boxes, cv::Mat* bgr_out,
                            cv::Mat* label_out) const {
  const CameraTables& t = *cams_[cam];
  const CameraInfo& info = rig_.cameras[cam];
  const int w = t.width, h = t.height;
  const Eigen::Matrix3f rwb = world_from_body.linear().cast<float>();
  const Eigen::Vector3f cw = (world_from_body * info.body_from_camera.translation()).cast<float>();
  const float r00 = rwb(0, 0), r01 = rwb(0, 1), r02 = rwb(0, 2);
  const float r10 = rwb(1, 0), r11 = rwb(1, 1), r12 = rwb(1, 2);
  const float r20 = rwb(2, 0), r21 = rwb(2, 1), r22 = rwb(2, 2);
  const float cx = cw.x(), cy = cw.y(), cz = cw.z();
  const float range2 = static_cast<float>(options_.max_range_m * options_.max_range_m);
  const World& world = *world_;
  const float ox = float(world.raster_origin.x()), oy = float(world.raster_origin.y());
  const float inv_mpp = float(1.0 / world.raster_mpp);
  const uchar* wl_data = world.labels.data;
  const size_t wl_step = world.labels.step[0];
  const int wl_cols = world.labels.cols, wl_rows = world.labels.rows;
  const float gx0 = ground_area_.min().x(), gy0 = ground_area_.min().y();
  const float gx1 = ground_area_.max().x(), gy1 = ground_area_.max().y();

  struct Level {
    const uchar* data;
    size_t step;
    float scale, offx, offy, umax, vmax;
  };
  Level lv[kNumMipLevels];
  for (int l = 0; l < kNumMipLevels; ++l) {
    const cv::Mat& m = lighting_->levels[std::min<size_t>(l, lighting_->levels.size() - 1)];
    const float f = float(1 << l);
    lv[l] = {m.data, m.step[0], inv_mpp / f, -(ox * inv_mpp + 0.5f) / f,
             -(oy * inv_mpp + 0.5f) / f, float(m.cols) - 1.001f, float(m.rows) - 1.001f};
  }
  const cv::Vec3b sky = world.indoor ? preset_.ceiling_bgr : preset_.sky_bgr;
  const cv::Vec3b surround = preset_.surround_bgr;

  // Pass 1: ground, sky and ego body radiance plus labels.
  for (int v = 0; v < h; ++v) {
    const size_t row0 = size_t(v) * w;
    const float* ray = &t.ray_body[3 * row0];
    const uint8_t* kind = &t.kind[row0];
    uchar* out = bgr_out->ptr<uchar>(v);
    uchar* lab = label_out->ptr<uchar>(v);
    const cv::Vec3b* ego = t.ego_radiance[v];
    for (int u = 0; u < w; ++u, ray += 3, out += 3) {
      const uint8_t kd = kind[u];
      if (kd & (kOutside | kEgo)) {
        const cv::Vec3b e = (kd & kEgo) ? ego[u] : cv::Vec3b(0, 0, 0);
        out[0] = e[0];
        out[1] = e[1];
        out[2] = e[2];
        lab[u] = uchar((kd & kEgo) ? Label::kOther : Label::kInvalid);
        continue;
      }
      const float dx = r00 * ray[0] + r01 * ray[1] + r02 * ray[2];
      const float dy = r10 * ray[0] + r11 * ray[1] + r12 * ray[2];
      const float dz = r20 * ray[0] + r21 * ray[1] + r22 * ray[2];
      if (dz > -1e-4f) {
        const float k = 0.82f + 0.18f * std::min(1.f, dz * 3.f);
        out[0] = uchar(sky[0] * k);
        out[1] = uchar(sky[1] * k);
        out[2] = uchar(sky[2] * k);
        lab[u] = uchar(Label::kInvalid);
        continue;
      }
      const float tg = -cz / dz;
      const float px = cx + tg * dx, py = cy + tg * dy;
      if (!(px >= gx0 && px < gx1 && py >= gy0 && py < gy1)) {
        out[0] = surround[0];
        out[1] = surround[1];
        out[2] = surround[2];
        lab[u] = uchar(Label::kInvalid);
        continue;
      }
      const Level& L = lv[kd & kLevelMask];
      const float su = std::clamp(px * L.scale + L.offx, 0.f, L.umax);
      const float sv = std::clamp(py * L.scale + L.offy, 0.f, L.vmax);
      const int iu = int(su), iv = int(sv);
      const float fu = su - iu, fv = sv - iv;
      const uchar* p0 = L.data + iv * L.step + iu * 3;
      const uchar* p1 = p0 + L.step;
      for (int ch = 0; ch < 3; ++ch) {
        const float top = p0[ch] + fu * (p0[3 + ch] - p0[ch]);
        const float bot = p1[ch] + fu * (p1[3 + ch] - p1[ch]);
        out[ch] = uchar(top + fv * (bot - top) + 0.5f);
      }
      const float hx = px - cx, hy = py - cy;
      if (hx * hx + hy * hy > range2) {
        lab[u] = uchar(Label::kInvalid);
      } else {
        const int lc = int((px - ox) * inv_mpp), lr = int((py - oy) * inv_mpp);
        lab[u] = (lc >= 0 && lr >= 0 && lc < wl_cols && lr < wl_rows)
                     ? wl_data[size_t(lr) * wl_step + lc]
                     : uchar(Label::kInvalid);
      }
    }
  }

  // Pass 2: occluders, inside each one's projected bounding box, nearest hit wins.
  if (!boxes.empty()) {
    const Eigen::Isometry3d camera_from_world =
        (world_from_body * info.body_from_camera).inverse();
    struct Region {
      const Box* box;
      int u0, v0, u1, v1;
      float o[3];  // camera centre in the box frame
    };
    std::vector<Region> regions;
    for (const Box& b : boxes) {
      const Occluder& o = *b.occ;
      const Eigen::Vector2d rel = o.center - cw.head<2>().cast<double>();
      if (rel.norm() - o.half_extent.norm() > options_.max_range_m + 4.0) continue;
      // Sample the 12 edges. Samples beyond the field of view stand for the part of the
      // box outside it: they widen the region to the image circle's rim at their azimuth
      // (the visible part of such a box is bounded by its edges and the rim).
      const Eigen::Rotation2Dd rot(o.yaw);
      double umin = 1e9, vmin = 1e9, umax = -1e9, vmax = -1e9;
      int visible = 0;
      std::vector<double> failed_azimuths;
      auto corner = [&](int i) {
        const Eigen::Vector2d xy =
            o.center + rot * Eigen::Vector2d((i & 1) ? o.half_extent.x() : -o.half_extent.x(),
                                             (i & 2) ? o.half_extent.y() : -o.half_extent.y());
        return Eigen::Vector3d(xy.x(), xy.y(), (i & 4) ? o.height : 0.0);
      };
      auto extend = [&](const Eigen::Vector2d& uv) {
        umin = std::min(umin, uv.x());
        umax = std::max(umax, uv.x());
        vmin = std::min(vmin, uv.y());
        vmax = std::max(vmax, uv.y());
      };
      constexpr int kEdges[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                     {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
      constexpr int kSteps = 6;
      for (const auto& e : kEdges) {
        const Eigen::Vector3d a = corner(e[0]), bb = corner(e[1]);
        for (int s = 0; s <= kSteps; ++s) {
          const Eigen::Vector3d pc = camera_from_world * (a + (bb - a) * (double(s) / kSteps));
          Eigen::Vector2d uv;
          const Eigen::Vector3d dir = pc.normalized();
          if (std::acos(std::clamp(dir.z(), -1.0, 1.0)) > t.circle_angle ||
              !info.model.RayToPixel(dir, &uv)) {
            failed_azimuths.push_back(std::atan2(dir.y(), dir.x()));
            continue;
          }
          ++visible;
          extend(uv);
        }
      }
      if (visible == 0) continue;  // wholly outside the field of view
      if (!failed_azimuths.empty()) {
        // The smallest azimuth interval holding every failed sample, then its rim arc.
        std::sort(failed_azimuths.begin(), failed_azimuths.end());
        double gap = failed_azimuths.front() + 2 * M_PI - failed_azimuths.back();
        double start = failed_azimuths.front();
        for (size_t j = 1; j < failed_azimuths.size(); ++j)
          if (failed_azimuths[j] - failed_azimuths[j - 1] > gap) {
            gap = failed_azimuths[j] - failed_azimuths[j - 1];
            start = failed_azimuths[j];
          }
        const double span = 2 * M_PI - gap;
        const double rim = t.circle_angle - 1e-6;
        for (int j = 0; j <= 36; ++j) {
          const double az = start + span * j / 36.0;
          Eigen::Vector2d uv;
          const Eigen::Vector3d dir(std::sin(rim) * std::cos(az), std::sin(rim) * std::sin(az),
                                    std::cos(rim));
          if (info.model.RayToPixel(dir, &uv)) extend(uv);
        }
      }
      Region rg;
      rg.box = &b;
      constexpr double kMargin = 3.0;  // edges bulge between samples
      rg.u0 = std::max(0, int(std::floor(umin - kMargin)));
      rg.v0 = std::max(0, int(std::floor(vmin - kMargin)));
      rg.u1 = std::min(w - 1, int(std::ceil(umax + kMargin)));
      rg.v1 = std::min(h - 1, int(std::ceil(vmax + kMargin)));
      if (rg.u0 > rg.u1 || rg.v0 > rg.v1) continue;
      const float rx = cx - b.cx, ry = cy - b.cy;
      rg.o[0] = b.c * rx + b.s * ry;
      rg.o[1] = -b.s * rx + b.c * ry;
      rg.o[2] = cz;
      regions.push_back(rg);
    }
    if (!regions.empty()) {
      // Depth of what pass 1 saw (ground or nothing), only inside the regions.
      thread_local std::vector<float> depth;
      depth.resize(size_t(w) * h);
      for (const Region& rg : regions)
        for (int v = rg.v0; v <= rg.v1; ++v)
          for (int u = rg.u0; u <= rg.u1; ++u) {
            const size_t i = size_t(v) * w + u;
            const float* ray = &t.ray_body[3 * i];
            const float dz = r20 * ray[0] + r21 * ray[1] + r22 * ray[2];
            depth[i] = dz < -1e-4f ? -cz / dz : kInf;
          }
      for (const Region& rg : regions) {
        const Box& b = *rg.box;
        for (int v = rg.v0; v <= rg.v1; ++v) {
          uchar* out = bgr_out->ptr<uchar>(v);
          uchar* lab = label_out->ptr<uchar>(v);
          for (int u = rg.u0; u <= rg.u1; ++u) {
            const size_t i = size_t(v) * w + u;
            if (t.kind[i] & (kOutside | kEgo)) continue;
            const float* ray = &t.ray_body[3 * i];
            const float dx = r00 * ray[0] + r01 * ray[1] + r02 * ray[2];
            const float dy = r10 * ray[0] + r11 * ray[1] + r12 * ray[2];
            const float dz = r20 * ray[0] + r21 * ray[1] + r22 * ray[2];
            const float d[3] = {b.c * dx + b.s * dy, -b.s * dx + b.c * dy, dz};
            int axis = 0, sign = 0;
            const float th = SlabHit(rg.o, d, b.lo, b.hi, &axis, &sign);
            if (!(th < depth[i])) continue;
            depth[i] = th;
            const int side = sign > 0 ? 1 : 0;
            const Eigen::Vector3f* rad = &b.face[axis][side];
            if (b.car && axis < 2) {
              const float z = cz + th * dz;
              if (z > b.glass_lo && z < b.glass_hi) rad = &b.glass[axis][side];
            }
            for (int ch = 0; ch < 3; ++ch)
              out[3 * u + ch] = cv::saturate_cast<uchar>((*rad)[ch]);
            const float hx = th * dx, hy = th * dy;
            lab[u] = uchar(hx * hx + hy * hy > range2 ? Label::kInvalid : Label::kOther);
          }
        }
      }
    }
  }

  // Pass 3: optics (blur) then the sensor: gain, vignetting, glare, noise.
  if (preset_.blur_sigma_px > 0.f)
    cv::GaussianBlur(*bgr_out, *bgr_out, cv::Size(3, 3), preset_.blur_sigma_px);
  const uint64_t fh = SplitMix(options_.seed * 1315423911ull ^ SplitMix(frame_index * 4 + cam));
  const float flicker = 1.f + 0.01f * (float((fh >> 40) & 0xFFFF) / 65535.f - 0.5f) * 2.f;
  const Eigen::Vector3f gain = t.exposure_bgr * flicker;
  const int noise_oy = int((fh >> 8) & (kNoiseRows - 1));
  const int noise_ox = int((fh >> 20) & (kNoiseCols - 1));
  float sigma_lut[256];
  for (int i = 0; i < 256; ++i)
    sigma_lut[i] = options_.sensor_noise
                       ? std::sqrt(preset_.read_noise * preset_.read_noise + preset_.shot_noise * i) /
                             kNoiseScale
                       : 0.f;
  const bool glare = lighting_->has_sun && preset_.glare > 0.f;
  const Eigen::Vector3f sun_body =
      (world_from_body.linear().transpose() * lighting_->sun_dir_world).cast<float>();
  const float black = preset_.black_level;
  const int8_t* noise = noise_->data();
  for (int v = 0; v < h; ++v) {
    const size_t row0 = size_t(v) * w;
    const uint8_t* kind = &t.kind[row0];
    const float* vig = &t.vignette[row0];
    const float* ray = &t.ray_body[3 * row0];
    const int8_t* nrow = noise + size_t((v + noise_oy) & (kNoiseRows - 1)) * kNoiseCols;
    uchar* out = bgr_out->ptr<uchar>(v);
    for (int u = 0; u < w; ++u, out += 3, ray += 3) {
      if (kind[u] & kOutside) {
        out[0] = out[1] = out[2] = 0;
        continue;
      }
      float g = 0.f;
      if (glare) {
        const float c = std::max(0.f, ray[0] * sun_body.x() + ray[1] * sun_body.y() +
                                          ray[2] * sun_body.z());
        const float c2 = c * c, c4 = c2 * c2;
        g = preset_.glare * (0.25f * c2 + 0.75f * c4 * c4);
      }
      const int nbase = 3 * u + noise_ox;
      for (int ch = 0; ch < 3; ++ch) {
        float val = out[ch] * gain[ch] * vig[u] + black + g * preset_.glare_bgr[ch];
        const int vi = std::clamp(int(val), 0, 255);
        val += nrow[(nbase + ch) & (kNoiseCols - 1)] * sigma_lut[vi];
        out[ch] = cv::saturate_cast<uchar>(val);
      }
    }
  }
}

}  // namespace lessmap::sim
