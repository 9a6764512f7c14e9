#include "tests/sim/renderer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <thread>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"

namespace lessmap::sim {
namespace {

// Per-pixel kind byte: low bits the mip level, high bits what the pixel sees.
constexpr uint8_t kLevelMask = 0x07;
static_assert(kNumMipLevels - 1 <= kLevelMask, "mip level does not fit the kind byte");
constexpr uint8_t kOutside = 0x80;  // outside the image circle: black, kInvalid
constexpr uint8_t kEgo = 0x40;      // the vehicle's own body: fixed radiance, kOther

constexpr int kNoiseRows = 512, kNoiseCols = 4096;  // powers of two: wrap by mask
constexpr int kNoiseStride = kNoiseCols + 32;       // a row repeats its first 32 values
constexpr float kNoiseScale = 24.f;                 // int8 units per standard deviation
constexpr float kInf = std::numeric_limits<float>::infinity();
// Ray table entries are fixed point: a ray component times kRayScale as int16 (1.5e-5 rad
// worst case, 0.006 px), the vignetting gain times kVignetteScale as uint16. Half the
// bytes of floats: the tables of four cameras are read from memory every frame.
constexpr float kRayScale = 32767.f;
constexpr float kVignetteScale = 65535.f;

// Label cells: 8 x 8 raster pixels (16 cm at 2 cm per pixel).
constexpr int kLabelCellShift = 3;
constexpr uint8_t kMixedCell = 0xFF;

// Rows per work item: 4 cameras x 4 bands keep two threads busy even when one is
// descheduled by other load.
constexpr int kBandRows = 120;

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

// Per-thread scratch of one band, reused across frames.
struct BandScratch {
  std::vector<uchar> radiance;  // (rows + 1) x stride bytes, BGR before optics and sensor
  std::vector<uchar> dummy_labels;  // labels of the halo rows (discarded)
  // Per pixel of one row: ground point and ray z in W; texel (column, row) in the pixel's
  // mip level with its bilinear weights packed as (w << 16) | (256 - w); label raster cell.
  std::vector<float> px, py, dz;
  std::vector<int32_t> tu, tv, wu, wv, lc, lr;
  std::vector<uint16_t> vblur;      // one row, vertically blurred, 3 lanes per pixel
  std::vector<float> depth;         // occluder pass: nearest hit per pixel of the band
};

#if defined(__SSE2__)
// Four int16 / uint16 values to floats.
inline __m128 Int16x4ToFloat(const int16_t* p) {
  const __m128i x = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p));
  return _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpacklo_epi16(x, x), 16));
}
inline __m128 Uint16x4ToFloat(const uint16_t* p) {
  const __m128i x = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p));
  return _mm_cvtepi32_ps(_mm_unpacklo_epi16(x, _mm_setzero_si128()));
}
#endif

BandScratch& Scratch() {
  thread_local BandScratch s;
  return s;
}

}  // namespace

struct Renderer::CameraTables {
  int width = 0, height = 0;
  std::vector<float> ray_cam;       // 3 floats per pixel, camera frame (accessors only)
  std::vector<float> ray_body;      // 3 floats per pixel, body frame (accessors only)
  std::vector<int16_t> rx, ry, rz;  // body-frame rays x kRayScale, one plane per axis
  std::vector<uint8_t> kind;        // kOutside / kEgo / mip level
  std::vector<uint16_t> vignette;   // optical brightness falloff x kVignetteScale
  std::vector<int> span_begin, span_end;  // per row: pixels [begin, end) hold the circle
  std::vector<uint8_t> span_holes;        // per row: kOutside pixels inside the span
  cv::Mat3b ego_radiance;                 // radiance of ego-body pixels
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

// An occluder's pixel region in one camera: its projected bounding box.
struct Renderer::Region {
  const Box* box;
  int u0, v0, u1, v1;
  float o[3];  // camera centre in the box frame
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

  // Label cells.
  {
    const int rows = world->labels.rows, cols = world->labels.cols;
    const int ccols = ((cols - 1) >> kLabelCellShift) + 1;
    const int crows = ((rows - 1) >> kLabelCellShift) + 1;
    auto cells = std::make_shared<std::vector<uint8_t>>(size_t(ccols) * crows);
    for (int cr = 0; cr < crows; ++cr) {
      const int r0 = cr << kLabelCellShift, r1 = std::min(rows, r0 + (1 << kLabelCellShift));
      for (int cc = 0; cc < ccols; ++cc) {
        const int c0 = cc << kLabelCellShift, c1 = std::min(cols, c0 + (1 << kLabelCellShift));
        const uchar first = world->labels.at<uchar>(r0, c0);
        uchar cell = first;
        for (int rr = r0; rr < r1 && cell != kMixedCell; ++rr) {
          const uchar* row = world->labels.ptr<uchar>(rr);
          for (int c = c0; c < c1; ++c)
            if (row[c] != first) {
              cell = kMixedCell;
              break;
            }
        }
        (*cells)[size_t(cr) * ccols + cc] = cell;
      }
    }
    r.label_cells_ = std::move(cells);
    r.label_cell_cols_ = ccols;
  }

  // Noise sigma [int8 noise units] as a quadratic in the level: cheap in SIMD where a table
  // lookup per channel is not (within 4% of sqrt(read^2 + shot * level) for the presets).
  if (options.sensor_noise) {
    Eigen::MatrixXd a(256, 3);
    Eigen::VectorXd b(256);
    for (int i = 0; i < 256; ++i) {
      const double t = i;
      a.row(i) << 1.0, t, t * t;
      b[i] = std::sqrt(double(preset->read_noise) * preset->read_noise +
                       double(preset->shot_noise) * i) /
             kNoiseScale;
    }
    const Eigen::Vector3d c = a.colPivHouseholderQr().solve(b);
    for (int k = 0; k < 3; ++k) r.noise_sigma_poly_[k] = static_cast<float>(c[k]);
  }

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
    t->rx.resize(n);
    t->ry.resize(n);
    t->rz.resize(n);
    t->kind.assign(n, 0);
    t->vignette.assign(n, 0);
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
        t->rx[i] = static_cast<int16_t>(std::lround(rb[0] * kRayScale));
        t->ry[i] = static_cast<int16_t>(std::lround(rb[1] * kRayScale));
        t->rz[i] = static_cast<int16_t>(std::lround(rb[2] * kRayScale));
        const double angle = std::acos(std::clamp(rc.z(), -1.0, 1.0));
        if (angle > circle_angle) {
          t->kind[i] = kOutside;
          continue;
        }
        const double rel = angle / circle_angle;
        t->vignette[i] = static_cast<uint16_t>(std::lround(
            std::clamp(1.0 - preset->vignetting * rel * rel, 0.0, 1.0) * kVignetteScale));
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
    // Per row, the span of pixels inside the image circle.
    t->span_begin.assign(h, 0);
    t->span_end.assign(h, 0);
    t->span_holes.assign(h, 0);
    for (int v = 0; v < h; ++v) {
      const uint8_t* kind = &t->kind[size_t(v) * w];
      int b = 0, e = w;
      while (b < w && (kind[b] & kOutside)) ++b;
      while (e > b && (kind[e - 1] & kOutside)) --e;
      t->span_begin[v] = b;
      t->span_end[v] = e;
      for (int u = b; u < e; ++u) t->span_holes[v] |= (kind[u] & kOutside) ? 1 : 0;
    }
    // Per-camera exposure and white balance differences.
    const float exposure = std::max(0.5f, 1.f + preset->exposure_spread * n01(rng));
    for (int k = 0; k < 3; ++k)
      t->exposure_bgr[k] = preset->gain * exposure * (1.f + 0.02f * n01(rng));
    r.cams_.push_back(std::move(t));
  }

  auto noise = std::make_shared<std::vector<int8_t>>(size_t(kNoiseRows) * kNoiseStride);
  for (int row = 0; row < kNoiseRows; ++row) {
    int8_t* p = noise->data() + size_t(row) * kNoiseStride;
    for (int c = 0; c < kNoiseCols; ++c)
      p[c] = static_cast<int8_t>(std::clamp(std::lround(n01(rng) * kNoiseScale), -127l, 127l));
    std::memcpy(p + kNoiseCols, p, kNoiseStride - kNoiseCols);
  }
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

  // Work items: row bands of every camera, the first band of a camera also finds its
  // occluder regions (the other bands wait for them).
  struct Item {
    size_t cam;
    int v0, v1;
  };
  std::vector<Item> items;
  for (size_t k = 0; k < ncam; ++k)
    for (int v0 = 0; v0 < cams_[k]->height; v0 += kBandRows)
      items.push_back({k, v0, std::min(cams_[k]->height, v0 + kBandRows)});
  std::vector<std::vector<Region>> regions(ncam);
  for (size_t k = 0; k < ncam; ++k) regions[k] = CameraRegions(k, world_from_body, boxes);

  std::atomic<size_t> next{0};
  auto worker = [&]() {
    for (size_t i; (i = next.fetch_add(1)) < items.size();) {
      const Item& it = items[i];
      RenderBand(it.cam, it.v0, it.v1, world_from_body, frame_index, regions[it.cam],
                 &(*bgr)[it.cam], &(*lab)[it.cam]);
    }
  };
  const int extra = std::min<int>(options_.num_threads, static_cast<int>(items.size())) - 1;
  std::vector<std::thread> threads;
  for (int i = 0; i < extra; ++i) threads.emplace_back(worker);
  worker();
  for (auto& th : threads) th.join();
}

std::vector<Renderer::Region> Renderer::CameraRegions(size_t cam,
                                                      const Eigen::Isometry3d& world_from_body,
                                                      const std::vector<Box>& boxes) const {
  std::vector<Region> regions;
  if (boxes.empty()) return regions;
  const CameraTables& t = *cams_[cam];
  const CameraInfo& info = rig_.cameras[cam];
  const int w = t.width, h = t.height;
  const Eigen::Isometry3d camera_from_world = (world_from_body * info.body_from_camera).inverse();
  const Eigen::Vector3f cw = (world_from_body * info.body_from_camera.translation()).cast<float>();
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
    const float rx = cw.x() - b.cx, ry = cw.y() - b.cy;
    rg.o[0] = b.c * rx + b.s * ry;
    rg.o[1] = -b.s * rx + b.c * ry;
    rg.o[2] = cw.z();
    regions.push_back(rg);
  }
  return regions;
}

void Renderer::RenderBand(size_t cam, int v0, int v1, const Eigen::Isometry3d& world_from_body,
                          int64_t frame_index, const std::vector<Region>& regions,
                          cv::Mat* bgr_out, cv::Mat* label_out) const {
  const CameraTables& t = *cams_[cam];
  const CameraInfo& info = rig_.cameras[cam];
  const int w = t.width, h = t.height;
  // W from B, applied to the fixed-point rays (the scale folded in).
  const Eigen::Matrix3f rwb = (world_from_body.linear() / kRayScale).cast<float>();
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
  const uint8_t* cells = label_cells_->data();
  const size_t cell_cols = size_t(label_cell_cols_);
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

  // Radiance of the band plus one halo row on either side (the blur's support), in scratch.
  const int h0 = std::max(0, v0 - 1), h1 = std::min(h, v1 + 1);
  const size_t stride = size_t(3 * w + 16);  // room for 16-byte loads past the row's end
  BandScratch& sc = Scratch();
  if (sc.radiance.size() < stride * (h1 - h0 + 1)) sc.radiance.resize(stride * (h1 - h0 + 1));
  sc.dummy_labels.resize(w);
  for (auto* a : {&sc.px, &sc.py, &sc.dz}) a->resize(w);
  for (auto* a : {&sc.tu, &sc.tv, &sc.wu, &sc.wv, &sc.lc, &sc.lr}) a->resize(w);
  const float cols0 = float(lighting_->levels[0].cols), rows0 = float(lighting_->levels[0].rows);
  auto rad_row = [&](int v) { return sc.radiance.data() + size_t(v - h0) * stride; };
  auto lab_row = [&](int v) {
    return v >= v0 && v < v1 ? label_out->ptr<uchar>(v) : sc.dummy_labels.data();
  };

  // Pass 1: ground, sky and ego body radiance plus labels.
  for (int v = h0; v < h1; ++v) {
    const size_t row0 = size_t(v) * w;
    uchar* out = rad_row(v);
    uchar* lab = lab_row(v);
    const int ua = t.span_begin[v], ub = t.span_end[v];
    // The rays in W and where they meet the ground plane.
    const int16_t* rx = &t.rx[row0];
    const int16_t* ry = &t.ry[row0];
    const int16_t* rz = &t.rz[row0];
    float* gpx = sc.px.data();
    float* gpy = sc.py.data();
    float* gdz = sc.dz.data();
    int32_t *gtu = sc.tu.data(), *gtv = sc.tv.data(), *gwu = sc.wu.data(), *gwv = sc.wv.data();
    int32_t *glc = sc.lc.data(), *glr = sc.lr.data();
    const uint8_t* kind = &t.kind[row0];
    int u = ua;
#if defined(__SSE2__)
    {
      const __m128 m00 = _mm_set1_ps(r00), m01 = _mm_set1_ps(r01), m02 = _mm_set1_ps(r02);
      const __m128 m10 = _mm_set1_ps(r10), m11 = _mm_set1_ps(r11), m12 = _mm_set1_ps(r12);
      const __m128 m20 = _mm_set1_ps(r20), m21 = _mm_set1_ps(r21), m22 = _mm_set1_ps(r22);
      const __m128 ncz = _mm_set1_ps(-cz), vcx = _mm_set1_ps(cx), vcy = _mm_set1_ps(cy);
      const __m128 vox = _mm_set1_ps(ox), voy = _mm_set1_ps(oy), vinv = _mm_set1_ps(inv_mpp);
      const __m128 half = _mm_set1_ps(0.5f), one = _mm_set1_ps(1.f), vzero = _mm_setzero_ps();
      const __m128 edge = _mm_set1_ps(1.001f), v256 = _mm_set1_ps(256.f);
      const __m128 vcols = _mm_set1_ps(cols0), vrows = _mm_set1_ps(rows0);
      const __m128i level_mask = _mm_set1_epi32(kLevelMask), e127 = _mm_set1_epi32(127);
      const __m128i i256 = _mm_set1_epi32(256), izero = _mm_setzero_si128();
      // Texel coordinate (clamped to the level), its integer part and packed weights.
      auto texel = [&](__m128 s0, __m128 scale, __m128 size0, int32_t* ti, int32_t* wi) {
        const __m128 size = _mm_mul_ps(size0, scale);  // level size: ceil(size0 / 2^l)
        const __m128 fl = _mm_cvtepi32_ps(_mm_cvttps_epi32(size));
        const __m128 top = _mm_sub_ps(_mm_add_ps(fl, _mm_and_ps(_mm_cmplt_ps(fl, size), one)), edge);
        const __m128 sc = _mm_min_ps(_mm_max_ps(_mm_mul_ps(_mm_sub_ps(s0, half), scale), vzero), top);
        const __m128i i = _mm_cvttps_epi32(sc);
        const __m128i wt = _mm_cvttps_epi32(_mm_mul_ps(_mm_sub_ps(sc, _mm_cvtepi32_ps(i)), v256));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(ti), i);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(wi),
                         _mm_or_si128(_mm_slli_epi32(wt, 16), _mm_sub_epi32(i256, wt)));
      };
      for (; u + 4 <= ub; u += 4) {
        const __m128 x = Int16x4ToFloat(rx + u), y = Int16x4ToFloat(ry + u);
        const __m128 z = Int16x4ToFloat(rz + u);
        const __m128 dx =
            _mm_add_ps(_mm_add_ps(_mm_mul_ps(m00, x), _mm_mul_ps(m01, y)), _mm_mul_ps(m02, z));
        const __m128 dy =
            _mm_add_ps(_mm_add_ps(_mm_mul_ps(m10, x), _mm_mul_ps(m11, y)), _mm_mul_ps(m12, z));
        const __m128 dz =
            _mm_add_ps(_mm_add_ps(_mm_mul_ps(m20, x), _mm_mul_ps(m21, y)), _mm_mul_ps(m22, z));
        const __m128 tg = _mm_div_ps(ncz, dz);
        const __m128 px = _mm_add_ps(vcx, _mm_mul_ps(tg, dx));
        const __m128 py = _mm_add_ps(vcy, _mm_mul_ps(tg, dy));
        _mm_storeu_ps(gpx + u, px);
        _mm_storeu_ps(gpy + u, py);
        _mm_storeu_ps(gdz + u, dz);
        // Level-0 raster coordinates, the label cell, and 2^-level from the kind byte.
        const __m128 s0u = _mm_mul_ps(_mm_sub_ps(px, vox), vinv);
        const __m128 s0v = _mm_mul_ps(_mm_sub_ps(py, voy), vinv);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(glc + u), _mm_cvttps_epi32(s0u));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(glr + u), _mm_cvttps_epi32(s0v));
        int32_t k4;
        std::memcpy(&k4, kind + u, 4);
        const __m128i lvl = _mm_and_si128(
            _mm_unpacklo_epi16(_mm_unpacklo_epi8(_mm_cvtsi32_si128(k4), izero), izero), level_mask);
        const __m128 scale = _mm_castsi128_ps(_mm_slli_epi32(_mm_sub_epi32(e127, lvl), 23));
        texel(s0u, scale, vcols, gtu + u, gwu + u);
        texel(s0v, scale, vrows, gtv + u, gwv + u);
      }
    }
#endif
    for (; u < ub; ++u) {
      const float x = rx[u], y = ry[u], z = rz[u];
      const float dx = r00 * x + r01 * y + r02 * z;
      const float dy = r10 * x + r11 * y + r12 * z;
      const float dz = r20 * x + r21 * y + r22 * z;
      const float tg = -cz / dz;
      const float px = cx + tg * dx, py = cy + tg * dy;
      gpx[u] = px;
      gpy[u] = py;
      gdz[u] = dz;
      const float s0u = (px - ox) * inv_mpp, s0v = (py - oy) * inv_mpp;
      glc[u] = int(s0u);
      glr[u] = int(s0v);
      const float scale = 1.f / float(1 << (kind[u] & kLevelMask));
      auto texel = [&](float s0, float size0, int32_t* ti, int32_t* wi) {
        const float top = std::ceil(size0 * scale) - 1.001f;
        const float sc = std::min(std::max((s0 - 0.5f) * scale, 0.f), top);
        const int i = int(sc), wt = int((sc - float(i)) * 256.f);
        *ti = i;
        *wi = (wt << 16) | (256 - wt);
      };
      texel(s0u, cols0, gtu + u, gwu + u);
      texel(s0v, rows0, gtv + u, gwv + u);
    }
    const cv::Vec3b* ego = t.ego_radiance[v];
    for (u = ua; u < ub; ++u) {
      uchar* o = out + 3 * u;
      const uint8_t kd = kind[u];
      if (kd & (kOutside | kEgo)) {
        const cv::Vec3b e = (kd & kEgo) ? ego[u] : cv::Vec3b(0, 0, 0);
        o[0] = e[0];
        o[1] = e[1];
        o[2] = e[2];
        lab[u] = uchar((kd & kEgo) ? Label::kOther : Label::kInvalid);
        continue;
      }
      const float dz = gdz[u];
      if (dz > -1e-4f) {
        const float k = 0.82f + 0.18f * std::min(1.f, dz * 3.f);
        o[0] = uchar(sky[0] * k);
        o[1] = uchar(sky[1] * k);
        o[2] = uchar(sky[2] * k);
        lab[u] = uchar(Label::kInvalid);
        continue;
      }
      const float px = gpx[u], py = gpy[u];
      if (!(px >= gx0 && px < gx1 && py >= gy0 && py < gy1)) {
        o[0] = surround[0];
        o[1] = surround[1];
        o[2] = surround[2];
        lab[u] = uchar(Label::kInvalid);
        continue;
      }
      const Level& L = lv[kd & kLevelMask];
      const uchar* p0 = L.data + size_t(gtv[u]) * L.step + size_t(gtu[u]) * 3;
      const uchar* p1 = p0 + L.step;
#if defined(__SSE2__)
      {
        // Three channels at once: left/right texels interleaved in 16-bit lanes, weighted by
        // madd. [p + 2, p + 6) holds the right texel in its top three bytes, so no load
        // reaches past the texel pair. The 4-byte store spills one byte into the next pixel,
        // written after this one (or into the row padding).
        const __m128i zero = _mm_setzero_si128(), round = _mm_set1_epi32(128);
        auto pair = [&](const uchar* p) {
          int32_t l, r;
          std::memcpy(&l, p, 4);
          std::memcpy(&r, p + 2, 4);
          return _mm_unpacklo_epi16(
              _mm_unpacklo_epi8(_mm_cvtsi32_si128(l), zero),
              _mm_unpacklo_epi8(_mm_cvtsi32_si128(int32_t(uint32_t(r) >> 8)), zero));
        };
        const __m128i wu = _mm_shuffle_epi32(_mm_cvtsi32_si128(gwu[u]), 0);
        const __m128i wv = _mm_shuffle_epi32(_mm_cvtsi32_si128(gwv[u]), 0);
        const __m128i top = _mm_srai_epi32(_mm_add_epi32(_mm_madd_epi16(pair(p0), wu), round), 8);
        const __m128i bot = _mm_srai_epi32(_mm_add_epi32(_mm_madd_epi16(pair(p1), wu), round), 8);
        const __m128i tb = _mm_packs_epi32(top, bot);
        const __m128i mix = _mm_srai_epi32(
            _mm_add_epi32(_mm_madd_epi16(_mm_unpacklo_epi16(tb, _mm_srli_si128(tb, 8)), wv), round), 8);
        const __m128i m16 = _mm_packs_epi32(mix, mix);
        const int32_t bgr = _mm_cvtsi128_si32(_mm_packus_epi16(m16, m16));
        std::memcpy(o, &bgr, 4);
      }
#else
      {
        const int wx = gwu[u] >> 16, wy = gwv[u] >> 16;
        for (int ch = 0; ch < 3; ++ch) {
          const int top = (p0[ch] * (256 - wx) + p0[3 + ch] * wx + 128) >> 8;
          const int bot = (p1[ch] * (256 - wx) + p1[3 + ch] * wx + 128) >> 8;
          o[ch] = uchar((top * (256 - wy) + bot * wy + 128) >> 8);
        }
      }
#endif
      const float hx = px - cx, hy = py - cy;
      if (hx * hx + hy * hy > range2) {
        lab[u] = uchar(Label::kInvalid);
      } else {
        const int lc = glc[u], lr = glr[u];
        if (lc >= 0 && lr >= 0 && lc < wl_cols && lr < wl_rows) {
          uchar c = cells[size_t(lr >> kLabelCellShift) * cell_cols + (lc >> kLabelCellShift)];
          if (c == kMixedCell) c = wl_data[size_t(lr) * wl_step + lc];
          lab[u] = c;
        } else {
          lab[u] = uchar(Label::kInvalid);
        }
      }
    }
    std::memset(out, 0, 3 * size_t(ua));
    std::memset(out + 3 * ub, 0, 3 * size_t(w - ub));
    std::memset(lab, uchar(Label::kInvalid), size_t(ua));
    std::memset(lab + ub, uchar(Label::kInvalid), size_t(w - ub));
  }

  // Pass 2: occluders, inside each one's projected bounding box, nearest hit wins.
  if (!regions.empty()) {
    // Depth of what pass 1 saw (ground or nothing), only inside the regions.
    sc.depth.resize(size_t(w) * (h1 - h0));
    float* depth = sc.depth.data() - size_t(h0) * w;  // indexed by image pixel
    for (const Region& rg : regions)
      for (int v = std::max(rg.v0, h0); v <= std::min(rg.v1, h1 - 1); ++v)
        for (int u = rg.u0; u <= rg.u1; ++u) {
          const size_t i = size_t(v) * w + u;
          const float x = t.rx[i], y = t.ry[i], z = t.rz[i];
          const float dz = r20 * x + r21 * y + r22 * z;
          depth[i] = dz < -1e-4f ? -cz / dz : kInf;
        }
    for (const Region& rg : regions) {
      const Box& b = *rg.box;
      for (int v = std::max(rg.v0, h0); v <= std::min(rg.v1, h1 - 1); ++v) {
        uchar* out = rad_row(v);
        uchar* lab = lab_row(v);
        for (int u = rg.u0; u <= rg.u1; ++u) {
          const size_t i = size_t(v) * w + u;
          if (t.kind[i] & (kOutside | kEgo)) continue;
          const float x = t.rx[i], y = t.ry[i], z = t.rz[i];
          const float dx = r00 * x + r01 * y + r02 * z;
          const float dy = r10 * x + r11 * y + r12 * z;
          const float dz = r20 * x + r21 * y + r22 * z;
          const float d[3] = {b.c * dx + b.s * dy, -b.s * dx + b.c * dy, dz};
          int axis = 0, sign = 0;
          const float th = SlabHit(rg.o, d, b.lo, b.hi, &axis, &sign);
          if (!(th < depth[i])) continue;
          depth[i] = th;
          const int side = sign > 0 ? 1 : 0;
          const Eigen::Vector3f* rad = &b.face[axis][side];
          if (b.car && axis < 2) {
            const float zh = cz + th * dz;
            if (zh > b.glass_lo && zh < b.glass_hi) rad = &b.glass[axis][side];
          }
          for (int ch = 0; ch < 3; ++ch)
            out[3 * u + ch] = cv::saturate_cast<uchar>((*rad)[ch]);
          const float hx = th * dx, hy = th * dy;
          lab[u] = uchar(hx * hx + hy * hy > range2 ? Label::kInvalid : Label::kOther);
        }
      }
    }
  }

  // Pass 3: optics (3 x 3 Gaussian blur, reflected at the image border) then the sensor:
  // gain, vignetting, glare, noise. out = blur(radiance) * gain * vig + black + glare + n.
  // The blur runs in 16-bit fixed point: vertically in 1/128 levels (weights kq1, kq0 in
  // 1/128), horizontally keeping 1/128 levels (weights hq1, hq0 in 1/65536).
  const float blur_e =
      preset_.blur_sigma_px > 0.f
          ? std::exp(-1.f / (2.f * preset_.blur_sigma_px * preset_.blur_sigma_px))
          : 0.f;
  const float bw1 = blur_e / (1.f + 2.f * blur_e);
  const int kq1 = int(std::lround(bw1 * 128.f)), kq0 = 128 - 2 * kq1;
  const int hq1 = int(std::lround(bw1 * 65536.f)), hq0 = std::min(65535, 65536 - 2 * hq1);
  const uint64_t fh = SplitMix(options_.seed * 1315423911ull ^ SplitMix(frame_index * 4 + cam));
  const float flicker = 1.f + 0.01f * (float((fh >> 40) & 0xFFFF) / 65535.f - 0.5f) * 2.f;
  const Eigen::Vector3f gain = t.exposure_bgr * flicker * (1.f / 128.f);  // per 1/128 level
  const int noise_oy = int((fh >> 8) & (kNoiseRows - 1));
  const int noise_ox = int((fh >> 20) & (kNoiseCols - 1));
  const bool glare = lighting_->has_sun && preset_.glare > 0.f;
  const float glare_k = glare ? preset_.glare : 0.f;
  const Eigen::Vector3f sun_body =
      (world_from_body.linear().transpose() * lighting_->sun_dir_world).cast<float>();
  // Towards the sun in B, per fixed-point ray unit.
  const float sx = sun_body.x() / kRayScale, sy = sun_body.y() / kRayScale;
  const float sz = sun_body.z() / kRayScale;
  const float black = preset_.black_level;
  const float* poly = noise_sigma_poly_;
  const int8_t* noise = noise_->data();
  sc.vblur.resize(3 * size_t(w + 2) + 32);
  uint16_t* vb = sc.vblur.data();
  for (int v = v0; v < v1; ++v) {
    const size_t row0 = size_t(v) * w;
    uchar* out = bgr_out->ptr<uchar>(v);
    const int ua = t.span_begin[v], ub = t.span_end[v];
    std::memset(out, 0, 3 * size_t(ua));
    std::memset(out + 3 * ub, 0, 3 * size_t(w - ub));
    if (ua >= ub) continue;
    // Vertical blur of pixels [ua - 1, ub + 1) into vb; vb[3 * (u - ua + 1) + ch].
    const uchar* ra = rad_row(v > 0 ? v - 1 : std::min(1, h - 1));
    const uchar* rb = rad_row(v);
    const uchar* rc = rad_row(v < h - 1 ? v + 1 : std::max(h - 2, 0));
    const int ja = 3 * std::max(ua - 1, 0), jb = 3 * std::min(ub + 1, w);
    uint16_t* vbo = vb - 3 * (ua - 1);  // indexed by lane 3u + ch
    int j = ja;
#if defined(__SSE2__)
    {
      const __m128i k0 = _mm_set1_epi16(int16_t(kq0)), k1 = _mm_set1_epi16(int16_t(kq1));
      const __m128i zero = _mm_setzero_si128();
      for (; j < jb; j += 16) {
        const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(ra + j));
        const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rb + j));
        const __m128i c = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rc + j));
        const __m128i lo = _mm_add_epi16(
            _mm_mullo_epi16(k1, _mm_add_epi16(_mm_unpacklo_epi8(a, zero), _mm_unpacklo_epi8(c, zero))),
            _mm_mullo_epi16(k0, _mm_unpacklo_epi8(b, zero)));
        const __m128i hi = _mm_add_epi16(
            _mm_mullo_epi16(k1, _mm_add_epi16(_mm_unpackhi_epi8(a, zero), _mm_unpackhi_epi8(c, zero))),
            _mm_mullo_epi16(k0, _mm_unpackhi_epi8(b, zero)));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(vbo + j), lo);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(vbo + j + 8), hi);
      }
    }
#endif
    for (; j < jb; ++j) vbo[j] = uint16_t(kq1 * (ra[j] + rc[j]) + kq0 * rb[j]);
    // Reflect at the left and right image borders.
    for (int ch = 0; ch < 3; ++ch) {
      if (ua == 0) vbo[-3 + ch] = vbo[3 * std::min(1, w - 1) + ch];
      if (ub == w) vbo[3 * w + ch] = vbo[3 * std::max(w - 2, 0) + ch];
    }
    // Horizontal blur and the sensor, 8 pixels (24 lanes) at a time.
    const uint16_t* vig = &t.vignette[row0];
    const int16_t* rx = &t.rx[row0];
    const int16_t* ry = &t.ry[row0];
    const int16_t* rz = &t.rz[row0];
    const int8_t* nrow = noise + size_t((v + noise_oy) & (kNoiseRows - 1)) * kNoiseStride;
    int u = ua;
#if defined(__SSE2__)
    {
      const __m128i h0q = _mm_set1_epi16(int16_t(uint16_t(hq0)));
      const __m128i h1q = _mm_set1_epi16(int16_t(uint16_t(hq1)));
      const __m128i zero = _mm_setzero_si128();
      const __m128 g0 = _mm_setr_ps(gain[0], gain[1], gain[2], gain[0]);
      const __m128 g1 = _mm_setr_ps(gain[1], gain[2], gain[0], gain[1]);
      const __m128 g2 = _mm_setr_ps(gain[2], gain[0], gain[1], gain[2]);
      const Eigen::Vector3f& gb = preset_.glare_bgr;
      const __m128 gl0 = _mm_setr_ps(gb[0], gb[1], gb[2], gb[0]);
      const __m128 gl1 = _mm_setr_ps(gb[1], gb[2], gb[0], gb[1]);
      const __m128 gl2 = _mm_setr_ps(gb[2], gb[0], gb[1], gb[2]);
      const __m128 vblack = _mm_set1_ps(black), vzero = _mm_setzero_ps();
      const __m128 v255 = _mm_set1_ps(255.f);
      const __m128 p0 = _mm_set1_ps(poly[0]), p1 = _mm_set1_ps(poly[1]);
      const __m128 p2 = _mm_set1_ps(poly[2]);
      const __m128 vsx = _mm_set1_ps(sx), vsy = _mm_set1_ps(sy), vsz = _mm_set1_ps(sz);
      const __m128 inv_vig = _mm_set1_ps(1.f / kVignetteScale);
      const __m128 vgk = _mm_set1_ps(glare_k), q25 = _mm_set1_ps(0.25f), q75 = _mm_set1_ps(0.75f);
      for (; u + 8 <= ub; u += 8) {
        // Horizontal blur: 3 x 8 lanes in 1/128 levels, then 6 x 4 floats.
        const uint16_t* c = vbo + 3 * u;
        __m128 val[6];
        for (int q = 0; q < 3; ++q) {
          const __m128i side =
              _mm_add_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c + 8 * q - 3)),
                            _mm_loadu_si128(reinterpret_cast<const __m128i*>(c + 8 * q + 3)));
          const __m128i mid = _mm_loadu_si128(reinterpret_cast<const __m128i*>(c + 8 * q));
          const __m128i hb = _mm_add_epi16(_mm_mulhi_epu16(side, h1q), _mm_mulhi_epu16(mid, h0q));
          val[2 * q] = _mm_cvtepi32_ps(_mm_unpacklo_epi16(hb, zero));
          val[2 * q + 1] = _mm_cvtepi32_ps(_mm_unpackhi_epi16(hb, zero));
        }
        const __m128 gains[3] = {g0, g1, g2}, glares[3] = {gl0, gl1, gl2};
        __m128 gv[2] = {vzero, vzero};
        if (glare) {
          for (int k = 0; k < 2; ++k) {
            const __m128 cs = _mm_max_ps(
                vzero, _mm_add_ps(_mm_add_ps(_mm_mul_ps(Int16x4ToFloat(rx + u + 4 * k), vsx),
                                             _mm_mul_ps(Int16x4ToFloat(ry + u + 4 * k), vsy)),
                                  _mm_mul_ps(Int16x4ToFloat(rz + u + 4 * k), vsz)));
            const __m128 c2 = _mm_mul_ps(cs, cs), c4 = _mm_mul_ps(c2, c2);
            gv[k] = _mm_mul_ps(vgk,
                               _mm_add_ps(_mm_mul_ps(q25, c2), _mm_mul_ps(q75, _mm_mul_ps(c4, c4))));
          }
        }
        for (int k = 0; k < 2; ++k) {
          // Pixel values (vignetting, glare) spread to the lanes [p0 p0 p0 p1] [p1 p1 p2 p2]
          // [p2 p3 p3 p3].
          const __m128 vg = _mm_mul_ps(Uint16x4ToFloat(vig + u + 4 * k), inv_vig);
          const __m128 vgs[3] = {_mm_shuffle_ps(vg, vg, _MM_SHUFFLE(1, 0, 0, 0)),
                                 _mm_shuffle_ps(vg, vg, _MM_SHUFFLE(2, 2, 1, 1)),
                                 _mm_shuffle_ps(vg, vg, _MM_SHUFFLE(3, 3, 3, 2))};
          const __m128 gls[3] = {_mm_shuffle_ps(gv[k], gv[k], _MM_SHUFFLE(1, 0, 0, 0)),
                                 _mm_shuffle_ps(gv[k], gv[k], _MM_SHUFFLE(2, 2, 1, 1)),
                                 _mm_shuffle_ps(gv[k], gv[k], _MM_SHUFFLE(3, 3, 3, 2))};
          for (int q = 0; q < 3; ++q) {
            __m128& x = val[3 * k + q];
            x = _mm_add_ps(_mm_mul_ps(_mm_mul_ps(x, gains[q]), vgs[q]), vblack);
            if (glare) x = _mm_add_ps(x, _mm_mul_ps(gls[q], glares[q]));
          }
        }
        // Noise: 24 int8 values, sigma from the signal level.
        const int8_t* np = nrow + ((3 * u + noise_ox) & (kNoiseCols - 1));
        const __m128i na = _mm_loadu_si128(reinterpret_cast<const __m128i*>(np));
        const __m128i nb = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(np + 16));
        const __m128i n16[3] = {_mm_srai_epi16(_mm_unpacklo_epi8(na, na), 8),
                                _mm_srai_epi16(_mm_unpackhi_epi8(na, na), 8),
                                _mm_srai_epi16(_mm_unpacklo_epi8(nb, nb), 8)};
        __m128i iv[6];
        for (int q = 0; q < 6; ++q) {
          const __m128i n32 = (q & 1) ? _mm_unpackhi_epi16(n16[q / 2], n16[q / 2])
                                      : _mm_unpacklo_epi16(n16[q / 2], n16[q / 2]);
          const __m128 nz = _mm_cvtepi32_ps(_mm_srai_epi32(n32, 16));
          // val >= black >= 0: only the top needs a clamp.
          const __m128 x = _mm_min_ps(val[q], v255);
          const __m128 sigma = _mm_add_ps(_mm_mul_ps(_mm_add_ps(_mm_mul_ps(p2, x), p1), x), p0);
          iv[q] = _mm_cvtps_epi32(_mm_add_ps(val[q], _mm_mul_ps(nz, sigma)));
        }
        const __m128i b16 = _mm_packus_epi16(_mm_packs_epi32(iv[0], iv[1]),
                                             _mm_packs_epi32(iv[2], iv[3]));
        const __m128i b8 = _mm_packus_epi16(_mm_packs_epi32(iv[4], iv[5]), zero);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 3 * u), b16);
        _mm_storel_epi64(reinterpret_cast<__m128i*>(out + 3 * u + 16), b8);
      }
    }
#endif
    for (; u < ub; ++u) {
      float gv = 0.f;
      if (glare) {
        const float cs =
            std::max(0.f, float(rx[u]) * sx + float(ry[u]) * sy + float(rz[u]) * sz);
        const float c2 = cs * cs, c4 = c2 * c2;
        gv = glare_k * (0.25f * c2 + 0.75f * (c4 * c4));
      }
      const int8_t* nz = nrow + ((3 * u + noise_ox) & (kNoiseCols - 1));
      for (int ch = 0; ch < 3; ++ch) {
        const int jj = 3 * u + ch;
        const uint32_t side = uint16_t(vbo[jj - 3] + vbo[jj + 3]);
        const int hb = int(((side * uint32_t(hq1)) >> 16) + ((uint32_t(vbo[jj]) * uint32_t(hq0)) >> 16));
        float val = float(hb) * gain[ch] * (float(vig[u]) * (1.f / kVignetteScale)) + black;
        if (glare) val = val + gv * preset_.glare_bgr[ch];
        const float x = std::min(val, 255.f);
        const float sigma = (poly[2] * x + poly[1]) * x + poly[0];
        const float r = std::nearbyint(val + float(nz[ch]) * sigma);
        out[jj] = uchar(std::clamp(r, 0.f, 255.f));
      }
    }
    if (t.span_holes[v]) {
      const uint8_t* kind = &t.kind[row0];
      for (u = ua; u < ub; ++u)
        if (kind[u] & kOutside) out[3 * u] = out[3 * u + 1] = out[3 * u + 2] = 0;
    }
  }
}

}  // namespace lessmap::sim
