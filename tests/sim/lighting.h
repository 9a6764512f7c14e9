// Lighting presets of the camera simulator (DESIGN.md section 4) and the world-fixed part of
// the lighting, baked once per world: sun shadows of the occluders, contact shadows under
// them, ceiling light pools, contrast and tint. The per-image part (exposure, vignetting,
// glare, blur, sensor noise) is applied by the Renderer.
//
// Radiance values are 8-bit "scene brightness" before the camera's gain; frames: world W.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "tests/sim/world.h"

namespace lessmap::sim {

struct LightingPreset {
  std::string name;
  // Global camera response: out = radiance * gain * vignetting * exposure + black + glare.
  float gain = 1.f;
  float black_level = 2.f;
  float contrast = 1.f;                // scene contrast around mid grey (128), baked
  Eigen::Vector3f tint_bgr{1.f, 1.f, 1.f};
  // Sun (outdoor worlds only: indoors no sun reaches the floor).
  bool sun = false;
  double sun_elevation_deg = 45.0;
  float sun_share = 0.6f;              // fraction of the light that is direct sun
  float glare = 0.f;                   // veiling glare towards the sun, added at the image
  Eigen::Vector3f glare_bgr{1.f, 1.f, 1.f};
  // Ambient occlusion under and around occluders (soft contact shadow).
  float contact_shadow = 0.35f;
  // Ceiling lights on a grid (night_indoor): pools of light over a dim ambient.
  bool light_pools = false;
  double pool_spacing_m = 8.0;
  double pool_radius_m = 3.0;
  float pool_ambient = 0.3f;           // illumination between the pools
  // Optics and sensor.
  float vignetting = 0.2f;             // brightness loss at the image circle's rim
  float blur_sigma_px = 0.6f;
  float read_noise = 1.5f;             // Gaussian, in 8-bit levels
  float shot_noise = 0.05f;            // variance per level of signal
  float exposure_spread = 0.05f;       // relative per-camera exposure differences (1 sigma)
  // What the cameras see where no ground is: sky outdoors, ceiling indoors, and outside the
  // world's ground area.
  cv::Vec3b sky_bgr{235, 205, 170};
  cv::Vec3b ceiling_bgr{70, 72, 75};
  cv::Vec3b surround_bgr{70, 95, 85};
};

// The valid preset names, in documentation order: sunny, dusk, cloudy, night_indoor.
const std::vector<std::string>& PresetNames();
// Unknown name -> InvalidArgument listing the valid names.
absl::StatusOr<LightingPreset> ParsePreset(const std::string& name);

// World-fixed lighting of one world under one preset.
struct BakedLighting {
  // Lit ground radiance as a mip pyramid: level l has pixels of raster_mpp * 2^l, level 0
  // matches World::albedo. CV_8UC3.
  std::vector<cv::Mat> levels;
  Eigen::Vector3d sun_dir_world = Eigen::Vector3d::UnitZ();  // unit, towards the sun
  bool has_sun = false;  // preset.sun and an outdoor world
};

inline constexpr int kNumMipLevels = 6;

// Bakes shadows, contact shadows, light pools, contrast and tint into the ground texture.
// `seed` chooses the sun azimuth. Errors: FailedPrecondition when the world has no raster.
absl::StatusOr<BakedLighting> BakeLighting(const World& world, const LightingPreset& preset,
                                           uint64_t seed);

// Radiance of an occluder face with outward unit normal `normal_world` (W), colour
// `colour_bgr`, under `preset` (contrast and tint included, as in the baked ground).
Eigen::Vector3f ShadeFace(const LightingPreset& preset, const BakedLighting& light,
                          const Eigen::Vector3f& colour_bgr, const Eigen::Vector3f& normal_world);

}  // namespace lessmap::sim
