// The camera simulator (DESIGN.md section 4): renders the four fisheye images and their
// ground-truth label masks of a World seen from a body pose.
//
// Every pixel's ray (precomputed per camera, a "ray table") is moved to the world by the
// body pose, so pitch and roll wobble change where the rays meet the ground. A ray meets
// the ground plane z = 0 or an occluder box (parked car, pillar, or the vehicle's own body);
// the ground is sampled bilinearly from the world's lit albedo (a mip level chosen per pixel
// from its ground footprint), the labels nearest. Lighting comes from a preset (lighting.h).
//
// Frames: world W (z up, ground z = 0), body B (x forward, y left, z up). Units: metres.
// Labels (lessmap::Label): kInvalid outside the image circle, above the horizon, beyond
// `max_range_m` (horizontal distance from the camera), outside the world's ground area;
// kOther where an occluder or the vehicle's body is seen; otherwise the world label.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/camera/rig.h"
#include "tests/sim/lighting.h"
#include "tests/sim/world.h"

namespace lessmap::sim {

struct RenderOptions {
  std::string preset = "sunny";  // lighting preset, see PresetNames()
  uint64_t seed = 1;             // sun azimuth, exposure differences, noise
  double max_range_m = 25.0;     // labels beyond this horizontal distance are kInvalid
  int num_threads = 2;           // 1 = render on the calling thread only
  bool render_ego_body = true;   // the vehicle's own body occludes the image rims
  bool sensor_noise = true;      // Gaussian + shot noise (off only for exactness tests)
};

class Renderer {
 public:
  // `true_rig`: the rig that takes the pictures (not the perturbed calibration). `world`:
  // not owned, must outlive the Renderer and stay unchanged; it must be rasterized.
  // Errors: InvalidArgument for an unknown preset, a rig without cameras, non-positive
  // range or threads; FailedPrecondition for a world without raster.
  static absl::StatusOr<Renderer> Create(const Rig& true_rig, const World* world,
                                         RenderOptions options);

  // Renders one synchronized frame at `world_from_body`. `frame_index` seeds the per-frame
  // noise and exposure flicker (same index, same images). Resizes `bgr` (CV_8UC3) and
  // `labels` (CV_8U, may be null) to the camera count and writes into their Mats,
  // reallocating only when size or type differ: pass fresh Mats if earlier ones are still
  // in use elsewhere. Thread safety: const and reentrant; uses up to num_threads threads.
  void Render(const Eigen::Isometry3d& world_from_body, int64_t frame_index,
              std::vector<cv::Mat>* bgr, std::vector<cv::Mat>* labels) const;

  const Rig& rig() const { return rig_; }
  const World& world() const { return *world_; }
  const LightingPreset& preset() const { return preset_; }
  const RenderOptions& options() const { return options_; }
  const BakedLighting& lighting() const { return *lighting_; }
  size_t num_cameras() const { return cams_.size(); }
  // Unit ray of pixel (u, v) of camera `cam` in the camera frame and in the body frame.
  Eigen::Vector3f RayInCamera(size_t cam, int u, int v) const;
  Eigen::Vector3f RayInBody(size_t cam, int u, int v) const;
  // True where the pixel lies inside the camera's image circle (and is not the ego body).
  bool SeesScene(size_t cam, int u, int v) const;

 private:
  struct CameraTables;
  struct Box;
  struct Region;
  Renderer() = default;
  // The occluders' pixel regions in camera `cam` (their projected bounding boxes).
  std::vector<Region> CameraRegions(size_t cam, const Eigen::Isometry3d& world_from_body,
                                    const std::vector<Box>& boxes) const;
  // Renders rows [v0, v1) of camera `cam`; bands are independent (each recomputes the one
  // row of radiance on either side that the blur needs), so threads share no pixels.
  void RenderBand(size_t cam, int v0, int v1, const Eigen::Isometry3d& world_from_body,
                  int64_t frame_index, const std::vector<Region>& regions, cv::Mat* bgr,
                  cv::Mat* labels) const;

  Rig rig_;
  const World* world_ = nullptr;
  RenderOptions options_;
  LightingPreset preset_;
  std::shared_ptr<const BakedLighting> lighting_;
  std::vector<std::shared_ptr<const CameraTables>> cams_;
  std::shared_ptr<const std::vector<int8_t>> noise_;  // N(0,1) * kNoiseScale texture
  // The world's labels per cell of 2^kLabelCellShift raster pixels: the label when the
  // whole cell has it, else kMixedCell (look up the full raster). Far pixels mostly hit a
  // uniform cell, which keeps the big raster out of the cache.
  std::shared_ptr<const std::vector<uint8_t>> label_cells_;
  int label_cell_cols_ = 0;
  float noise_sigma_poly_[3] = {0.f, 0.f, 0.f};  // noise sigma(level), quadratic fit
  Eigen::AlignedBox2f ground_area_;                  // bounds within the raster, W
};

}  // namespace lessmap::sim
