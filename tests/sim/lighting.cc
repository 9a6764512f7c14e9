#include "tests/sim/lighting.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace lessmap::sim {
namespace {

std::vector<LightingPreset> MakePresets() {
  std::vector<LightingPreset> p(4);
  // Bright midday sun: hard shadows, strong contrast, glare towards the sun.
  p[0].name = "sunny";
  p[0].gain = 1.12f;
  p[0].contrast = 1.2f;
  p[0].tint_bgr = {0.98f, 1.0f, 1.02f};
  p[0].sun = true;
  p[0].sun_elevation_deg = 42.0;
  p[0].sun_share = 0.55f;
  p[0].glare = 70.f;
  p[0].glare_bgr = {0.9f, 0.97f, 1.0f};
  p[0].contact_shadow = 0.45f;
  p[0].vignetting = 0.22f;
  p[0].blur_sigma_px = 0.55f;
  p[0].read_noise = 1.8f;
  p[0].shot_noise = 0.04f;
  p[0].exposure_spread = 0.05f;
  p[0].sky_bgr = {240, 212, 180};
  p[0].surround_bgr = {70, 110, 95};
  // Low warm sun after sunset: dark, low contrast, long faint shadows, more noise.
  p[1].name = "dusk";
  p[1].gain = 0.58f;
  p[1].contrast = 0.75f;
  p[1].black_level = 4.f;
  p[1].tint_bgr = {0.72f, 0.9f, 1.12f};
  p[1].sun = true;
  p[1].sun_elevation_deg = 9.0;
  p[1].sun_share = 0.25f;
  p[1].glare = 55.f;
  p[1].glare_bgr = {0.45f, 0.75f, 1.0f};
  p[1].contact_shadow = 0.3f;
  p[1].vignetting = 0.3f;
  p[1].blur_sigma_px = 0.7f;
  p[1].read_noise = 3.5f;
  p[1].shot_noise = 0.25f;
  p[1].exposure_spread = 0.07f;
  p[1].sky_bgr = {150, 150, 200};
  p[1].surround_bgr = {45, 60, 60};
  // Overcast: flat, soft light, no cast shadows, only soft contact shadows.
  p[2].name = "cloudy";
  p[2].gain = 0.95f;
  p[2].contrast = 0.88f;
  p[2].tint_bgr = {1.03f, 1.0f, 0.97f};
  p[2].contact_shadow = 0.4f;
  p[2].vignetting = 0.18f;
  p[2].blur_sigma_px = 0.6f;
  p[2].read_noise = 2.0f;
  p[2].shot_noise = 0.08f;
  p[2].exposure_spread = 0.04f;
  p[2].sky_bgr = {215, 210, 205};
  p[2].surround_bgr = {75, 95, 90};
  // Garage at night: dim ambient, pools of light under ceiling lamps, strong vignetting,
  // high noise.
  p[3].name = "night_indoor";
  p[3].gain = 0.62f;
  p[3].contrast = 0.95f;
  p[3].black_level = 5.f;
  p[3].tint_bgr = {0.85f, 1.0f, 1.05f};
  p[3].contact_shadow = 0.5f;
  p[3].light_pools = true;
  p[3].pool_spacing_m = 8.0;
  p[3].pool_radius_m = 2.6;
  p[3].pool_ambient = 0.3f;
  p[3].vignetting = 0.55f;
  p[3].blur_sigma_px = 0.8f;
  p[3].read_noise = 5.0f;
  p[3].shot_noise = 0.5f;
  p[3].exposure_spread = 0.08f;
  p[3].sky_bgr = {40, 40, 42};
  p[3].ceiling_bgr = {38, 40, 42};
  p[3].surround_bgr = {40, 42, 45};
  return p;
}

const std::vector<LightingPreset>& Presets() {
  static const std::vector<LightingPreset> kPresets = MakePresets();
  return kPresets;
}

// Raster pixel-centre coordinates (col, row) of a world point: pixel (c, r) is centred at
// origin + (c + 0.5, r + 0.5) * mpp.
cv::Point2d ToRaster(const World& w, const Eigen::Vector2d& p, double scale = 1.0) {
  return {((p.x() - w.raster_origin.x()) / w.raster_mpp - 0.5) / scale,
          ((p.y() - w.raster_origin.y()) / w.raster_mpp - 0.5) / scale};
}

std::vector<Eigen::Vector2d> Footprint(const Occluder& o, double grow) {
  const Eigen::Rotation2Dd r(o.yaw);
  const Eigen::Vector2d h = o.half_extent + Eigen::Vector2d::Constant(grow);
  return {o.center + r * Eigen::Vector2d(h.x(), h.y()), o.center + r * Eigen::Vector2d(-h.x(), h.y()),
          o.center + r * Eigen::Vector2d(-h.x(), -h.y()), o.center + r * Eigen::Vector2d(h.x(), -h.y())};
}

void FillPolygon(cv::Mat* img, const std::vector<cv::Point2d>& pts, double value) {
  constexpr int kShift = 4;
  std::vector<cv::Point> ip;
  for (const auto& p : pts)
    ip.emplace_back(cvRound(p.x * (1 << kShift)), cvRound(p.y * (1 << kShift)));
  std::vector<cv::Point> hull;
  cv::convexHull(ip, hull);
  cv::fillConvexPoly(*img, hull, cv::Scalar::all(value), cv::LINE_AA, kShift);
}

}  // namespace

const std::vector<std::string>& PresetNames() {
  static const std::vector<std::string> kNames = [] {
    std::vector<std::string> n;
    for (const auto& p : Presets()) n.push_back(p.name);
    return n;
  }();
  return kNames;
}

absl::StatusOr<LightingPreset> ParsePreset(const std::string& name) {
  for (const auto& p : Presets())
    if (p.name == name) return p;
  return absl::InvalidArgumentError(absl::StrCat("unknown lighting preset '", name,
                                                 "' (valid: ", absl::StrJoin(PresetNames(), ", "),
                                                 ")"));
}

absl::StatusOr<BakedLighting> BakeLighting(const World& world, const LightingPreset& preset,
                                           uint64_t seed) {
  if (world.albedo.empty() || world.albedo.type() != CV_8UC3)
    return absl::FailedPreconditionError(
        absl::StrCat("world '", world.name, "' has no BGR ground raster (run RasterizeWorld)"));
  if (!(world.raster_mpp > 0.0))
    return absl::FailedPreconditionError("world raster_mpp must be positive");
  BakedLighting out;
  out.has_sun = preset.sun && !world.indoor;
  std::mt19937_64 rng(seed ^ 0xC0FFEE1234ull);
  const double azimuth = std::uniform_real_distribution<double>(0.0, 2.0 * M_PI)(rng);
  const double el = preset.sun_elevation_deg * M_PI / 180.0;
  out.sun_dir_world = Eigen::Vector3d(std::cos(el) * std::cos(azimuth),
                                      std::cos(el) * std::sin(azimuth), std::sin(el));

  const int rows = world.albedo.rows, cols = world.albedo.cols;
  // Low-frequency illumination (contact shadows, light pools) at a quarter resolution.
  constexpr int kLow = 4;
  const int lrows = (rows + kLow - 1) / kLow, lcols = (cols + kLow - 1) / kLow;
  const double lmpp = world.raster_mpp * kLow;
  cv::Mat1f illum(lrows, lcols, 1.f);
  if (preset.light_pools) {
    const double sp = preset.pool_spacing_m, r2 = 2.0 * preset.pool_radius_m * preset.pool_radius_m;
    const Eigen::Vector2d lamp0 = world.bounds.isEmpty()
                                      ? world.raster_origin
                                      : Eigen::Vector2d(world.bounds.min());
    for (int r = 0; r < lrows; ++r) {
      float* row = illum[r];
      const double y = world.raster_origin.y() + (r + 0.5) * lmpp;
      for (int c = 0; c < lcols; ++c) {
        const double x = world.raster_origin.x() + (c + 0.5) * lmpp;
        // Distance to the lamp grid (lamps at lamp0 + (i + 1/2) * spacing), nearest four.
        const double gx = (x - lamp0.x()) / sp - 0.5, gy = (y - lamp0.y()) / sp - 0.5;
        const double fx = gx - std::floor(gx), fy = gy - std::floor(gy);
        double light = 0.0;
        for (double dx : {fx, 1.0 - fx})
          for (double dy : {fy, 1.0 - fy})
            light += std::exp(-(dx * dx + dy * dy) * sp * sp / r2);
        row[c] = static_cast<float>(preset.pool_ambient +
                                    (1.0 - preset.pool_ambient) * std::min(light, 1.25));
      }
    }
  }
  if (preset.contact_shadow > 0.f && !world.occluders.empty()) {
    cv::Mat1f occ(lrows, lcols, 0.f);
    for (const auto& o : world.occluders) {
      std::vector<cv::Point2d> pts;
      for (const auto& p : Footprint(o, 0.05)) pts.push_back(ToRaster(world, p, kLow));
      FillPolygon(&occ, pts, 1.0);
    }
    const double sigma_px = 0.3 / lmpp;
    cv::GaussianBlur(occ, occ, cv::Size(), sigma_px);
    illum = illum.mul(1.f - preset.contact_shadow * cv::min(occ * 1.6f, 1.f));
  }
  cv::Mat1b illum8, illum_full;
  illum.convertTo(illum8, CV_8U, 200.0);  // 1.0 -> 200
  cv::resize(illum8, illum_full, cv::Size(cols, rows), 0, 0, cv::INTER_LINEAR);

  // Hard sun shadows of the occluders: the convex hull of the footprint and the roof
  // outline pushed along the sun rays onto the ground.
  cv::Mat1b shadow;
  if (out.has_sun && !world.occluders.empty()) {
    shadow = cv::Mat1b(rows, cols, uchar(0));
    const Eigen::Vector2d push =
        -out.sun_dir_world.head<2>() / std::max(out.sun_dir_world.z(), 0.05);
    for (const auto& o : world.occluders) {
      std::vector<cv::Point2d> pts;
      for (const auto& p : Footprint(o, 0.0)) {
        pts.push_back(ToRaster(world, p));
        pts.push_back(ToRaster(world, p + o.height * push));
      }
      FillPolygon(&shadow, pts, 255.0);
    }
  }

  // Final radiance: contrast around mid grey, illumination, sun shadow, tint.
  cv::Mat3b lit(rows, cols);
  const float con = preset.contrast;
  const float sun_share = out.has_sun ? preset.sun_share : 0.f;
  const Eigen::Vector3f tint = preset.tint_bgr / 200.f;
  for (int r = 0; r < rows; ++r) {
    const cv::Vec3b* a = world.albedo.ptr<cv::Vec3b>(r);
    const uchar* il = illum_full.ptr<uchar>(r);
    const uchar* sh = shadow.empty() ? nullptr : shadow.ptr<uchar>(r);
    cv::Vec3b* o = lit[r];
    for (int c = 0; c < cols; ++c) {
      float k = il[c];
      if (sh) k *= 1.f - sun_share * (sh[c] * (1.f / 255.f));
      for (int ch = 0; ch < 3; ++ch) {
        const float v = ((a[c][ch] - 128.f) * con + 128.f) * k * tint[ch];
        o[c][ch] = cv::saturate_cast<uchar>(v);
      }
    }
  }
  out.levels.push_back(lit);
  for (int l = 1; l < kNumMipLevels; ++l) {
    cv::Mat down;
    cv::pyrDown(out.levels.back(), down);
    out.levels.push_back(down);
  }
  return out;
}

Eigen::Vector3f ShadeFace(const LightingPreset& preset, const BakedLighting& light,
                          const Eigen::Vector3f& colour_bgr, const Eigen::Vector3f& n) {
  // Sky light: full on top faces, about 60% on vertical faces, less facing down.
  float k = 0.6f + 0.4f * n.z();
  if (light.has_sun) {
    const Eigen::Vector3f s = light.sun_dir_world.cast<float>();
    const float direct = std::max(0.f, n.dot(s)) / std::max(s.z(), 0.25f);
    k = (1.f - preset.sun_share) * k + preset.sun_share * std::min(direct, 1.6f);
  } else if (preset.light_pools) {
    k *= 0.5f * (1.f + preset.pool_ambient);
  }
  Eigen::Vector3f out;
  for (int ch = 0; ch < 3; ++ch)
    out[ch] = ((colour_bgr[ch] - 128.f) * preset.contrast + 128.f) * k * preset.tint_bgr[ch];
  return out;
}

}  // namespace lessmap::sim
