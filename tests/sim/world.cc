#include "tests/sim/world.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace lessmap::sim {
namespace {

// Random streams of RasterizeWorld (see DeriveSeed).
constexpr uint64_t kTextureStream = 1;
constexpr uint64_t kStainStream = 2;
constexpr uint64_t kWearStreamBase = 1000;

constexpr double kMaxRasterPixels = 400e6;
constexpr int kShift = 8;  // fixed-point bits for sub-pixel polygon vertices
constexpr double kShiftScale = 1 << kShift;

struct GroundLook {
  double mean, low_amp, grain_sd;
  cv::Matx31f tint;  // B, G, R factors applied to the grey texture
};

// Pixel coordinates (OpenCV: integer = pixel centre) of a W point.
cv::Point2d ToPixel(const World& w, const Eigen::Vector2d& p) {
  return {(p.x() - w.raster_origin.x()) / w.raster_mpp - 0.5,
          (p.y() - w.raster_origin.y()) / w.raster_mpp - 0.5};
}

void BuildGroundTexture(World* w, uint64_t seed, const GroundLook& look) {
  const int cols = w->albedo.cols, rows = w->albedo.rows;
  cv::RNG rng(DeriveSeed(seed, kTextureStream));
  const Eigen::Vector2d size = w->bounds.sizes();
  // Two octaves of smooth variation: patches of ~4 m and ~0.5 m (repairs, wear, moisture).
  const cv::Size coarse_size(std::max(2, static_cast<int>(size.x() / 4.0) + 3),
                             std::max(2, static_cast<int>(size.y() / 4.0) + 3));
  const cv::Size fine_size(std::max(2, static_cast<int>(size.x() / 0.5) + 3),
                           std::max(2, static_cast<int>(size.y() / 0.5) + 3));
  cv::Mat coarse(coarse_size, CV_32F), fine(fine_size, CV_32F), coarse_up;
  rng.fill(coarse, cv::RNG::NORMAL, 0.0, 1.0);
  rng.fill(fine, cv::RNG::NORMAL, 0.0, 0.35);
  cv::resize(coarse, coarse_up, fine_size, 0, 0, cv::INTER_CUBIC);
  cv::Mat low = look.mean + look.low_amp * (coarse_up + fine);
  cv::Mat low8, gray;
  low.convertTo(low8, CV_8U);
  cv::resize(low8, gray, cv::Size(cols, rows), 0, 0, cv::INTER_LINEAR);
  cv::Mat grain(rows, cols, CV_8U);
  rng.fill(grain, cv::RNG::NORMAL, 128.0, look.grain_sd);
  cv::addWeighted(gray, 1.0, grain, 1.0, -128.0, gray);
  cv::transform(gray, w->albedo, look.tint);
}

// Draws the paint of one marking into albedo and labels.
void PaintMarking(World* w, const Marking& m, uint64_t seed, double ground_mean) {
  if (m.polygon.size() < 3 || m.wear >= 1.f) return;
  std::vector<cv::Point2d> px;
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (const auto& p : m.polygon) {
    px.push_back(ToPixel(*w, p));
    x0 = std::min(x0, px.back().x), x1 = std::max(x1, px.back().x);
    y0 = std::min(y0, px.back().y), y1 = std::max(y1, px.back().y);
  }
  const cv::Rect full(0, 0, w->albedo.cols, w->albedo.rows);
  const cv::Rect roi = cv::Rect(cv::Point(static_cast<int>(std::floor(x0)) - 2,
                                          static_cast<int>(std::floor(y0)) - 2),
                                cv::Point(static_cast<int>(std::ceil(x1)) + 3,
                                          static_cast<int>(std::ceil(y1)) + 3)) &
                       full;
  if (roi.empty()) return;
  // Label: the pixel's centre is inside the polygon. Paint coverage: the fraction of a
  // kCoverageSamples^2 grid of sample points inside, so a paint edge lies where the polygon
  // says (cv::fillPoly draws the outline too: LINE_8 is up to a pixel fat, LINE_AA 0.5-0.7 px
  // fat on every side, i.e. 1.0-1.4 cm at 2 cm per pixel).
  std::vector<Eigen::Vector2d> ring;
  for (const auto& p : px) ring.emplace_back(p.x - roi.x, p.y - roi.y);
  // Candidates: OpenCV's fat fill grown by a pixel holds every pixel the polygon touches.
  std::vector<cv::Point> pts;
  for (const auto& p : ring)
    pts.emplace_back(static_cast<int>(std::lround(p.x() * kShiftScale)),
                     static_cast<int>(std::lround(p.y() * kShiftScale)));
  const cv::Point* poly[] = {pts.data()};
  const int npts[] = {static_cast<int>(pts.size())};
  // Its core (2 px in from its border, so at least 1 px inside the polygon) is wholly painted.
  cv::Mat candidate = cv::Mat::zeros(roi.size(), CV_8U), core;
  cv::fillPoly(candidate, poly, npts, 1, cv::Scalar(255), cv::LINE_8, kShift);
  cv::erode(candidate, core, cv::Mat(), cv::Point(-1, -1), 2, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::dilate(candidate, candidate, cv::Mat());
  cv::Mat inside = cv::Mat::zeros(roi.size(), CV_8U), cover = cv::Mat::zeros(roi.size(), CV_8U);
  constexpr int kCoverageSamples = 4;
  for (int r = 0; r < roi.height; ++r)
    for (int c = 0; c < roi.width; ++c) {
      if (!candidate.at<uint8_t>(r, c)) continue;
      if (core.at<uint8_t>(r, c)) {
        inside.at<uint8_t>(r, c) = cover.at<uint8_t>(r, c) = 255;
        continue;
      }
      if (PointInPolygon(ring, Eigen::Vector2d(c, r))) inside.at<uint8_t>(r, c) = 255;
      int n = 0;
      for (int i = 0; i < kCoverageSamples; ++i)
        for (int j = 0; j < kCoverageSamples; ++j)
          n += PointInPolygon(ring, Eigen::Vector2d(c - 0.5 + (j + 0.5) / kCoverageSamples,
                                                    r - 0.5 + (i + 0.5) / kCoverageSamples));
      cover.at<uint8_t>(r, c) =
          static_cast<uint8_t>(std::lround(255.0 * n / (kCoverageSamples * kCoverageSamples)));
    }

  // Worn paint: erase patches of ~12 cm grain; the erased fraction equals the wear.
  cv::Mat keep(roi.size(), CV_8U, cv::Scalar(1));
  if (m.wear > 0.f) {
    const double cell_px = std::max(2.0, 0.12 / w->raster_mpp);
    cv::Mat noise(static_cast<int>(roi.height / cell_px) + 2,
                  static_cast<int>(roi.width / cell_px) + 2, CV_32F), up;
    cv::RNG rng(DeriveSeed(seed, kWearStreamBase + static_cast<uint64_t>(m.id)));
    rng.fill(noise, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::resize(noise, up, roi.size(), 0, 0, cv::INTER_LINEAR);
    std::vector<float> vals;
    for (int r = 0; r < roi.height; ++r)
      for (int c = 0; c < roi.width; ++c)
        if (inside.at<uint8_t>(r, c)) vals.push_back(up.at<float>(r, c));
    if (!vals.empty()) {
      const size_t k = std::min(vals.size() - 1, static_cast<size_t>(m.wear * vals.size()));
      std::nth_element(vals.begin(), vals.begin() + k, vals.end());
      const float thr = vals[k];
      for (int r = 0; r < roi.height; ++r)
        for (int c = 0; c < roi.width; ++c)
          keep.at<uint8_t>(r, c) = up.at<float>(r, c) >= thr ? 1 : 0;
    }
  }

  // Per-marking paint shade: fresh paint is not uniform across a lot; wear also fades it.
  std::mt19937_64 shade_rng(DeriveSeed(seed, kWearStreamBase + 500000 + m.id));
  std::uniform_real_distribution<double> shade(-10.0, 10.0);
  const double ds = shade(shade_rng);
  cv::Vec3d paint = m.colour == Label::kYellowPaint ? cv::Vec3d(40, 190 + ds, 220 + ds)
                                                    : cv::Vec3d(230 + ds, 230 + ds, 228 + ds);
  const double fade = 1.0 - 0.3 * m.wear;
  const uint8_t label = static_cast<uint8_t>(m.colour);
  for (int r = 0; r < roi.height; ++r) {
    auto* alb = w->albedo.ptr<cv::Vec3b>(roi.y + r) + roi.x;
    auto* lab = w->labels.ptr<uint8_t>(roi.y + r) + roi.x;
    const auto* in = inside.ptr<uint8_t>(r);
    const auto* cov = cover.ptr<uint8_t>(r);
    const auto* kp = keep.ptr<uint8_t>(r);
    for (int c = 0; c < roi.width; ++c) {
      if (!kp[c]) continue;
      if (in[c]) lab[c] = label;
      if (!cov[c]) continue;
      const double a = cov[c] / 255.0;
      const cv::Vec3b g = alb[c];
      // Paint picks up some of the surface texture underneath.
      const double tex = 0.3 * ((g[0] + g[1] + g[2]) / 3.0 - ground_mean);
      for (int ch = 0; ch < 3; ++ch) {
        const double p = g[ch] + fade * (paint[ch] - g[ch]) + tex;
        alb[c][ch] = cv::saturate_cast<uint8_t>((1.0 - a) * g[ch] + a * p);
      }
    }
  }
}

// Darkens the albedo by `factor` (< 1) where the mask (drawn by `draw` in ROI pixel
// coordinates, shifted by kShift bits) is set, softened by a Gaussian of sigma_m metres.
template <typename DrawFn>
void ApplyStain(World* w, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, double sigma_m,
                double factor, DrawFn draw) {
  const double sigma_px = std::max(0.5, sigma_m / w->raster_mpp);
  const cv::Point2d a = ToPixel(*w, lo), b = ToPixel(*w, hi);
  const int pad = static_cast<int>(std::ceil(3 * sigma_px)) + 2;
  const cv::Rect full(0, 0, w->albedo.cols, w->albedo.rows);
  const cv::Rect roi =
      cv::Rect(cv::Point(static_cast<int>(std::floor(a.x)) - pad,
                         static_cast<int>(std::floor(a.y)) - pad),
               cv::Point(static_cast<int>(std::ceil(b.x)) + pad,
                         static_cast<int>(std::ceil(b.y)) + pad)) &
      full;
  if (roi.empty()) return;
  cv::Mat mask = cv::Mat::zeros(roi.size(), CV_8U);
  auto to_roi = [&](const Eigen::Vector2d& p) {
    const cv::Point2d q = ToPixel(*w, p);
    return cv::Point(static_cast<int>(std::lround((q.x - roi.x) * kShiftScale)),
                     static_cast<int>(std::lround((q.y - roi.y) * kShiftScale)));
  };
  draw(mask, to_roi);
  cv::GaussianBlur(mask, mask, cv::Size(), sigma_px);
  for (int r = 0; r < roi.height; ++r) {
    auto* alb = w->albedo.ptr<cv::Vec3b>(roi.y + r) + roi.x;
    const auto* mk = mask.ptr<uint8_t>(r);
    for (int c = 0; c < roi.width; ++c) {
      if (!mk[c]) continue;
      const double f = 1.0 - (1.0 - factor) * mk[c] / 255.0;
      for (int ch = 0; ch < 3; ++ch) alb[c][ch] = cv::saturate_cast<uint8_t>(alb[c][ch] * f);
    }
  }
}

void DrawStains(World* w, uint64_t seed) {
  const double area = w->bounds.volume();
  const int n = static_cast<int>(std::lround(w->stain_density_per_100m2 * area / 100.0));
  // Each stain draws a fixed number of values from this stream, so stain i does not depend
  // on how many stains follow it.
  std::mt19937_64 rng(DeriveSeed(seed, kStainStream));
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  constexpr int kDrawsPerStain = 24;
  for (int i = 0; i < n; ++i) {
    double v[kDrawsPerStain];
    for (double& x : v) x = u01(rng);
    const Eigen::Vector2d c = w->bounds.min() + Eigen::Vector2d(v[1], v[2]).cwiseProduct(
                                                    w->bounds.sizes());
    const double ang = v[3] * M_PI;
    if (v[0] < 0.4) {  // oil spot: small, dark, crisp
      const double ax = 0.15 + 0.45 * v[4], ay = ax * (0.5 + 0.5 * v[5]);
      const Eigen::Vector2d r(ax, ax);
      ApplyStain(w, c - r, c + r, 0.04, 0.55 + 0.25 * v[6], [&](cv::Mat& m, auto to_roi) {
        cv::ellipse(m, to_roi(c), cv::Size(static_cast<int>(ax / w->raster_mpp * kShiftScale),
                                           static_cast<int>(ay / w->raster_mpp * kShiftScale)),
                    ang * 180 / M_PI, 0, 360, cv::Scalar(255), cv::FILLED, cv::LINE_AA, kShift);
      });
    } else if (v[0] < 0.75) {  // dirt blob: large, faint, several overlapping ellipses
      const Eigen::Vector2d r(3.0, 3.0);
      ApplyStain(w, c - r, c + r, 0.2, 0.84 + 0.1 * v[6], [&](cv::Mat& m, auto to_roi) {
        for (int k = 0; k < 4; ++k) {
          const Eigen::Vector2d ck = c + Eigen::Vector2d(v[7 + k] - 0.5, v[11 + k] - 0.5) * 2.0;
          const double ax = 0.4 + 1.1 * v[15 + k], ay = ax * (0.4 + 0.6 * v[19 + k % 4]);
          cv::ellipse(m, to_roi(ck),
                      cv::Size(static_cast<int>(ax / w->raster_mpp * kShiftScale),
                               static_cast<int>(ay / w->raster_mpp * kShiftScale)),
                      (ang + k) * 180 / M_PI, 0, 360, cv::Scalar(255), cv::FILLED, cv::LINE_AA,
                      kShift);
        }
      });
    } else {  // tyre marks: two parallel curved strokes a track width apart
      const double len = 3.0 + 5.0 * v[4], curv = (v[5] - 0.5) * 0.3, track = 1.6;
      const double width = 0.18;
      const Eigen::Vector2d r(len, len);
      ApplyStain(w, c - r, c + r, 0.03, 0.78 + 0.12 * v[6], [&](cv::Mat& m, auto to_roi) {
        for (double side : {-0.5, 0.5}) {
          // A constant-curvature arc, integrated from its midpoint both ways.
          std::vector<cv::Point> pts;
          constexpr int kSteps = 20;
          for (int k = 0; k <= kSteps; ++k) {
            const double s = (static_cast<double>(k) / kSteps - 0.5) * len;
            const double h = ang + curv * s;
            const Eigen::Vector2d nrm(-std::sin(h), std::cos(h));
            Eigen::Vector2d p = c;
            if (std::abs(curv) > 1e-9)
              p += Eigen::Vector2d(std::sin(h) - std::sin(ang), std::cos(ang) - std::cos(h)) / curv;
            else
              p += s * Eigen::Vector2d(std::cos(ang), std::sin(ang));
            pts.push_back(to_roi(p + side * track * nrm));
          }
          cv::polylines(m, pts, false, cv::Scalar(255),
                        std::max(1, static_cast<int>(width / w->raster_mpp)), cv::LINE_AA,
                        kShift);
        }
      });
    }
  }
}

}  // namespace

uint64_t DeriveSeed(uint64_t seed, uint64_t stream) {
  auto mix = [](uint64_t z) {
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  return mix(mix(seed) ^ (stream * 0xd6e8feb86659fd93ULL + 0x632be59bd9b4e019ULL));
}

const char* MarkingTypeName(MarkingType t) {
  switch (t) {
    case MarkingType::kSlotLine: return "slot_line";
    case MarkingType::kLaneSolid: return "lane_solid";
    case MarkingType::kLaneDashed: return "lane_dashed";
    case MarkingType::kStopLine: return "stop_line";
    case MarkingType::kArrow: return "arrow";
    case MarkingType::kCrosswalk: return "crosswalk";
    case MarkingType::kSymbol: return "symbol";
  }
  return "unknown";
}

bool MarkingTypeFromName(const std::string& name, MarkingType* type) {
  for (int i = 0; i <= static_cast<int>(MarkingType::kSymbol); ++i) {
    const auto t = static_cast<MarkingType>(i);
    if (name == MarkingTypeName(t)) {
      *type = t;
      return true;
    }
  }
  return false;
}

absl::Status RasterizeWorld(World* world, uint64_t seed) {
  if (world == nullptr) return absl::InvalidArgumentError("RasterizeWorld: null world");
  if (!(world->raster_mpp > 0.0) || !std::isfinite(world->raster_mpp))
    return absl::InvalidArgumentError(
        absl::StrCat("RasterizeWorld: raster_mpp must be positive, got ", world->raster_mpp));
  if (world->bounds.isEmpty() || !world->bounds.min().allFinite() ||
      !world->bounds.max().allFinite())
    return absl::InvalidArgumentError("RasterizeWorld: world bounds are empty or not finite");
  const Eigen::Vector2d size = world->bounds.sizes();
  const double cols_d = std::ceil(size.x() / world->raster_mpp);
  const double rows_d = std::ceil(size.y() / world->raster_mpp);
  if (cols_d * rows_d > kMaxRasterPixels)
    return absl::InvalidArgumentError(absl::StrCat(
        "RasterizeWorld: ", size.x(), " m x ", size.y(), " m at ", world->raster_mpp,
        " m/px is ", cols_d * rows_d / 1e6, " Mpx, over the limit of ", kMaxRasterPixels / 1e6));
  const int cols = std::max(1, static_cast<int>(cols_d));
  const int rows = std::max(1, static_cast<int>(rows_d));
  world->raster_seed = seed;
  world->raster_origin = world->bounds.min();
  // Fresh buffers: cv::Mat copies share pixels, and a copied World must not be repainted.
  world->albedo = cv::Mat(rows, cols, CV_8UC3);
  world->labels = cv::Mat(rows, cols, CV_8U, cv::Scalar(static_cast<int>(Label::kGround)));

  std::mt19937_64 look_rng(DeriveSeed(seed, kTextureStream + 100));
  std::uniform_real_distribution<double> jitter(-1.0, 1.0);
  const GroundLook look =
      world->indoor
          ? GroundLook{150 + 8 * jitter(look_rng), 9, 6, cv::Matx31f(0.95f, 1.0f, 1.04f)}
          : GroundLook{82 + 8 * jitter(look_rng), 8, 9, cv::Matx31f(1.04f, 1.0f, 0.97f)};
  BuildGroundTexture(world, seed, look);
  for (const Marking& m : world->markings) PaintMarking(world, m, seed, look.mean);
  DrawStains(world, seed);
  return absl::OkStatus();
}

double SignedArea(const std::vector<Eigen::Vector2d>& ring) {
  double a = 0.0;
  const size_t n = ring.size();
  for (size_t i = 0; i < n; ++i) {
    const auto& p = ring[i];
    const auto& q = ring[(i + 1) % n];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a;
}

void MakeCounterClockwise(std::vector<Eigen::Vector2d>* ring) {
  if (SignedArea(*ring) < 0.0) std::reverse(ring->begin(), ring->end());
}

bool PointInPolygon(const std::vector<Eigen::Vector2d>& ring, const Eigen::Vector2d& p) {
  bool in = false;
  const size_t n = ring.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const auto& a = ring[i];
    const auto& b = ring[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) &&
        p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x())
      in = !in;
  }
  return in;
}

namespace {
double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}
bool SegmentsIntersect(const Eigen::Vector2d& p1, const Eigen::Vector2d& p2,
                       const Eigen::Vector2d& q1, const Eigen::Vector2d& q2) {
  const double d1 = Cross(p2 - p1, q1 - p1), d2 = Cross(p2 - p1, q2 - p1);
  const double d3 = Cross(q2 - q1, p1 - q1), d4 = Cross(q2 - q1, p2 - q1);
  if (((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0)) && d1 != 0 && d2 != 0 && d3 != 0 &&
      d4 != 0)
    return true;
  auto on_seg = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& p,
                   double d) {
    return std::abs(d) < 1e-12 && p.x() >= std::min(a.x(), b.x()) - 1e-12 &&
           p.x() <= std::max(a.x(), b.x()) + 1e-12 && p.y() >= std::min(a.y(), b.y()) - 1e-12 &&
           p.y() <= std::max(a.y(), b.y()) + 1e-12;
  };
  return on_seg(p1, p2, q1, d1) || on_seg(p1, p2, q2, d2) || on_seg(q1, q2, p1, d3) ||
         on_seg(q1, q2, p2, d4);
}
double PointSegmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                            const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double l2 = ab.squaredNorm();
  const double t = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}
}  // namespace

bool PolygonsIntersect(const std::vector<Eigen::Vector2d>& a,
                       const std::vector<Eigen::Vector2d>& b) {
  if (a.size() < 3 || b.size() < 3) return false;
  for (size_t i = 0; i < a.size(); ++i)
    for (size_t j = 0; j < b.size(); ++j)
      if (SegmentsIntersect(a[i], a[(i + 1) % a.size()], b[j], b[(j + 1) % b.size()]))
        return true;
  return PointInPolygon(a, b[0]) || PointInPolygon(b, a[0]);
}

double DistanceToPolygonBoundary(const std::vector<Eigen::Vector2d>& ring,
                                 const Eigen::Vector2d& p) {
  double d = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < ring.size(); ++i)
    d = std::min(d, PointSegmentDistance(p, ring[i], ring[(i + 1) % ring.size()]));
  return d;
}

std::vector<Eigen::Vector2d> OccluderFootprint(const Occluder& o) {
  const Eigen::Rotation2Dd r(o.yaw);
  std::vector<Eigen::Vector2d> out;
  for (const auto& s : {Eigen::Vector2d(1, 1), Eigen::Vector2d(-1, 1), Eigen::Vector2d(-1, -1),
                        Eigen::Vector2d(1, -1)})
    out.push_back(o.center + r * s.cwiseProduct(o.half_extent));
  MakeCounterClockwise(&out);
  return out;
}

}  // namespace lessmap::sim
