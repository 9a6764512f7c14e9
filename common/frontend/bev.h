// The bird's-eye grid around the vehicle and the precomputed remap tables that stitch the
// four cameras into it (DESIGN.md section 5.4).
//
// Grid layout: a top-down image of body frame B, forward up and left to the left. Cell
// (col, row) covers the body point
//   x = x_max - (row + 0.5) * cell,  y = y_max - (col + 0.5) * cell.
// Every cell is assigned once, at start, to the camera that sees it with the highest eq. (4)
// confidence; cells whose best confidence is below `min_confidence` (or that lie inside the
// vehicle footprint) have no owner and are "unknown". The stitcher's grid is the configured
// extent cropped to the bounding box of the known cells, so no frame pays for cells that no
// camera can see.
//
// Implementation: the camera images are stacked into one tall image and a single cv::remap
// with fixed-point tables fills the whole grid, so a frame costs one pass over the grid.
//
// Body attitude: the tables are for the nominal (level) body. Every known cell also stores
// the Jacobian of its sampled image position with respect to small body pitch and roll
// (BodyAttitude, common/sensor/attitude_estimator.h), by central differences at start; a
// frame with a non-level attitude rebuilds the fixed-point tables as position + J * (pitch,
// roll), so every cell samples the pixel whose ray meets the tilted ground at that cell
// (first order; the second-order term is below 0.01 px at 1 deg). The owner camera, the known
// cells and the eq. (4) confidence stay those of the nominal body: at 1 deg of tilt the
// confidence of a cell changes by under 0.02.
//
// Thread safety: BevStitcher is immutable after Create() except for the scratch buffer of
// RemapBgr / RemapLabels, so one instance serves one thread at a time.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/camera/rig.h"
#include "common/frontend/ipm.h"
#include "common/sensor/attitude_estimator.h"

namespace lessmap {

struct BevGridOptions {
  double cell_m = 0.025;
  // Extent in B [m]. The rear axle sits 1 m behind the body's middle, so x is shifted forward.
  double x_min_m = -8.5, x_max_m = 11.5;
  double y_min_m = -8.0, y_max_m = 8.0;
};

class BevGrid {
 public:
  BevGrid() = default;
  explicit BevGrid(const BevGridOptions& options);

  int cols() const { return cols_; }
  int rows() const { return rows_; }
  double cell_m() const { return cell_m_; }
  // Body point of a (sub-)cell position in image coordinates (col, row); integer values are
  // cell centres.
  Eigen::Vector2d CellToBody(double col, double row) const {
    return {x_max_ - (row + 0.5) * cell_m_, y_max_ - (col + 0.5) * cell_m_};
  }
  // Inverse of CellToBody: (col, row), not rounded.
  Eigen::Vector2d BodyToCell(const Eigen::Vector2d& p) const {
    return {(y_max_ - p.y()) / cell_m_ - 0.5, (x_max_ - p.x()) / cell_m_ - 0.5};
  }
  // The cell containing body point `p` (BodyToCell rounded); false outside the grid.
  bool CellOf(const Eigen::Vector2d& p, int* col, int* row) const {
    const Eigen::Vector2d c = BodyToCell(p);
    *col = static_cast<int>(std::lround(c.x()));
    *row = static_cast<int>(std::lround(c.y()));
    return *col >= 0 && *row >= 0 && *col < cols_ && *row < rows_;
  }
  // Rotates a body-frame direction into image (col, row) axes and back.
  static Eigen::Vector2d BodyDirToCell(const Eigen::Vector2d& d) { return {-d.y(), -d.x()}; }
  static Eigen::Vector2d CellDirToBody(const Eigen::Vector2d& d) { return {-d.y(), -d.x()}; }
  // The sub-grid of the cells in `roi` (same cell size and alignment).
  BevGrid Cropped(const cv::Rect& roi) const;

 private:
  double cell_m_ = 0.025;
  double x_max_ = 0.0, y_max_ = 0.0;
  int cols_ = 0, rows_ = 0;
};

struct StitchOptions {
  // Cells whose best camera confidence is below this are unknown. 0.5 = the resolution `a`
  // of eq. (4) (20 px/m by default): beyond it, 0.5 deg of calibration error and body wobble
  // move the ground by more than the few centimetres registration wants.
  double min_confidence = 0.5;
  // The vehicle's own footprint in B [m] (no camera sees the ground under the car).
  double footprint_x_min_m = -1.1, footprint_x_max_m = 3.8;
  double footprint_y_half_m = 1.0;
  // The vehicle's body as a box in B [m] (a mid-size car, bumper to bumper, sills to roof):
  // ground that a camera sees only through the body is not seen by that camera. Rays are
  // tested from 5 cm in front of the camera, so cameras mounted on the body's surface work.
  Eigen::Vector3d body_min_m{-1.0, -0.95, 0.3};
  Eigen::Vector3d body_max_m{3.7, 0.95, 1.5};
};

class BevStitcher {
 public:
  static absl::StatusOr<BevStitcher> Create(const Rig& rig, const BevGridOptions& grid,
                                            const IpmOptions& ipm,
                                            const StitchOptions& options);

  const BevGrid& grid() const { return grid_; }
  int num_cameras() const { return static_cast<int>(cameras_.size()); }
  // CV_8S owner camera per cell, -1 where unknown.
  const cv::Mat& owner() const { return owner_; }
  // The owner camera of the cell containing body point `p`; -1 where unknown or outside.
  int OwnerAt(const Eigen::Vector2d& p) const {
    int col, row;
    return grid_.CellOf(p, &col, &row) ? owner_.at<int8_t>(row, col) : -1;
  }
  // CV_32F confidence of the owning camera per cell (0 where unknown).
  const cv::Mat& confidence() const { return confidence_; }
  // CV_8U 255 where the cell has an owner.
  const cv::Mat& known_mask() const { return known_; }
  // CV_32F confidence of camera `cam` for every cell (0 where it does not see the cell).
  const cv::Mat& camera_confidence(int cam) const { return cameras_[cam].confidence; }
  const CameraIpm& ipm(int cam) const { return cameras_[cam].ipm; }

  // Samples each camera's BGR image into the cells it owns (bilinear). `bgr[i]` is camera
  // i's CV_8UC3 image at the calibrated size. `out` receives a CV_8UC3 grid image, black in
  // unknown cells.
  // With a non-level `attitude`, cells sample where the tilted body sees them.
  absl::Status RemapBgr(const std::vector<cv::Mat>& bgr, cv::Mat* out,
                        const BodyAttitude& attitude = {}) const;
  // The same for per-camera label images (CV_8U, nearest neighbour); unknown cells kInvalid.
  absl::Status RemapLabels(const std::vector<cv::Mat>& labels, cv::Mat* out,
                           const BodyAttitude& attitude = {}) const;
  // Position of cell (col, row) in its owner camera's image under `attitude` (pixels, u = column,
  // v = row); false for an unknown cell.
  bool CellPixel(int col, int row, const BodyAttitude& attitude, int* camera,
                 Eigen::Vector2d* uv) const;

 private:
  struct Camera {
    CameraIpm ipm;
    cv::Mat confidence;  // CV_32F, whole grid
    int width = 0, height = 0;
  };
  // A known cell's sample position in the stacked image, its attitude Jacobian
  // [du/dpitch, du/droll, dv/dpitch, dv/droll] (px/rad) and its camera's rows in the stack.
  struct CellSample {
    int32_t index;  // row * cols + col
    float u, v;
    float du_dp, du_dr, dv_dp, dv_dr;
    float v_lo, v_hi, u_hi;
  };
  absl::Status Stack(const std::vector<cv::Mat>& images, int type) const;
  // Fills the per-frame tables for `attitude` (interpolating or nearest form).
  void BuildTiltedMaps(const BodyAttitude& attitude, bool nearest) const;

  BevGrid grid_;
  std::vector<Camera> cameras_;
  cv::Mat owner_, confidence_, known_;
  // Remap tables from grid cells into the stacked camera images (cv::convertMaps forms).
  cv::Mat map_fixed_, map_interp_, map_nearest_;
  std::vector<CellSample> cells_;
  std::vector<int> camera_row_offset_;
  mutable cv::Mat stacked_;
  mutable cv::Mat frame_fixed_, frame_interp_, frame_nearest_;
};

}  // namespace lessmap
