#include "common/frontend/bev.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace lessmap {
namespace {

// True when the segment from + s (to - from), s in [s0, 1], meets the box.
bool SegmentHitsBox(const Eigen::Vector3d& from, const Eigen::Vector3d& to, double s0,
                    const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const Eigen::Vector3d d = to - from;
  double t0 = s0, t1 = 1.0;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (from[k] < lo[k] || from[k] > hi[k]) return false;
      continue;
    }
    double a = (lo[k] - from[k]) / d[k], b = (hi[k] - from[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return false;
  }
  return true;
}

// level_from_body for a body pitched by `pitch` and rolled by `roll` (Z-Y-X, yaw 0).
Eigen::Matrix3d Tilt(double pitch, double roll) {
  return (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// Fixed-point remap entries as cv::convertMaps writes them (INTER_BITS = 5).
constexpr int kInterBits = 5, kInterTab = 1 << kInterBits;

}  // namespace

BevGrid::BevGrid(const BevGridOptions& o)
    : cell_m_(o.cell_m), x_max_(o.x_max_m), y_max_(o.y_max_m),
      cols_(static_cast<int>(std::lround((o.y_max_m - o.y_min_m) / o.cell_m))),
      rows_(static_cast<int>(std::lround((o.x_max_m - o.x_min_m) / o.cell_m))) {}

BevGrid BevGrid::Cropped(const cv::Rect& roi) const {
  BevGrid g = *this;
  g.x_max_ = x_max_ - roi.y * cell_m_;
  g.y_max_ = y_max_ - roi.x * cell_m_;
  g.cols_ = roi.width;
  g.rows_ = roi.height;
  return g;
}

absl::StatusOr<BevStitcher> BevStitcher::Create(const Rig& rig, const BevGridOptions& grid,
                                                const IpmOptions& ipm_options,
                                                const StitchOptions& options) {
  if (!(grid.cell_m > 0.0) || !(grid.x_max_m > grid.x_min_m) || !(grid.y_max_m > grid.y_min_m))
    return absl::InvalidArgumentError("bird's-eye grid: cell size and extent must be positive");
  if (rig.cameras.empty()) return absl::InvalidArgumentError("bird's-eye grid: rig has no camera");
  BevStitcher s;
  s.grid_ = BevGrid(grid);
  const int rows = s.grid_.rows(), cols = s.grid_.cols();
  if (rows * static_cast<int64_t>(cols) > 16'000'000)
    return absl::InvalidArgumentError("bird's-eye grid: more than 16M cells");
  int stacked_rows = 0;
  for (const CameraInfo& cam : rig.cameras) {
    auto ipm = CameraIpm::Create(cam, ipm_options);
    if (!ipm.ok()) return ipm.status();
    Camera c;
    c.ipm = std::move(*ipm);
    c.width = cam.model.width();
    c.height = cam.model.height();
    c.confidence = cv::Mat::zeros(rows, cols, CV_32F);
    s.cameras_.push_back(std::move(c));
    stacked_rows += cam.model.height();
  }
  if (stacked_rows > 32000) return absl::InvalidArgumentError("bird's-eye grid: images too tall");

  s.owner_ = cv::Mat(rows, cols, CV_8S, cv::Scalar(-1));
  s.confidence_ = cv::Mat::zeros(rows, cols, CV_32F);
  cv::Mat map_x(rows, cols, CV_32F, cv::Scalar(-100.f)), map_y(rows, cols, CV_32F, cv::Scalar(-100.f));
  int row_offset = 0;
  for (size_t i = 0; i < rig.cameras.size(); ++i) {
    s.camera_row_offset_.push_back(row_offset);
    const CameraInfo& cam = rig.cameras[i];
    Camera& c = s.cameras_[i];
    const Eigen::Isometry3d camera_from_body = cam.body_from_camera.inverse();
    const Eigen::Vector3d centre = cam.body_from_camera.translation();
    for (int r = 0; r < rows; ++r) {
      float* conf = c.confidence.ptr<float>(r);
      for (int col = 0; col < cols; ++col) {
        const Eigen::Vector2d p = s.grid_.CellToBody(col, r);
        if (std::hypot(p.x() - centre.x(), p.y() - centre.y()) > ipm_options.max_range_m) continue;
        if (p.x() > options.footprint_x_min_m && p.x() < options.footprint_x_max_m &&
            std::abs(p.y()) < options.footprint_y_half_m)
          continue;
        const Eigen::Vector3d ground(p.x(), p.y(), 0.0);
        const double s0 = 0.05 / std::max((ground - centre).norm(), 0.05);
        if (SegmentHitsBox(centre, ground, s0, options.body_min_m, options.body_max_m)) continue;
        Eigen::Vector2d uv;
        if (!cam.model.RayToPixel(camera_from_body * Eigen::Vector3d(p.x(), p.y(), 0.0), &uv) ||
            !cam.model.InImage(uv))
          continue;
        const float cf = c.ipm.ConfidenceAt(uv);
        if (cf <= 0.f) continue;
        conf[col] = cf;
        if (cf > s.confidence_.at<float>(r, col)) {
          s.confidence_.at<float>(r, col) = cf;
          s.owner_.at<int8_t>(r, col) = static_cast<int8_t>(i);
          map_x.at<float>(r, col) = static_cast<float>(uv.x());
          map_y.at<float>(r, col) = static_cast<float>(uv.y() + row_offset);
        }
      }
    }
    row_offset += c.height;
  }
  // Cells seen, but not reliably, become unknown.
  for (int r = 0; r < rows; ++r) {
    for (int col = 0; col < cols; ++col) {
      if (s.confidence_.at<float>(r, col) < options.min_confidence) {
        s.confidence_.at<float>(r, col) = 0.f;
        s.owner_.at<int8_t>(r, col) = -1;
        map_x.at<float>(r, col) = -100.f;
        map_y.at<float>(r, col) = -100.f;
      }
    }
  }
  // Crop everything to the known cells' bounding box (plus a margin for the contour stage).
  cv::Mat known = s.owner_ >= 0;
  std::vector<cv::Point> pts;
  cv::findNonZero(known, pts);
  if (pts.empty()) return absl::InvalidArgumentError("bird's-eye grid: no camera sees any cell reliably");
  cv::Rect roi = cv::boundingRect(pts);
  roi = cv::Rect(roi.x - 2, roi.y - 2, roi.width + 4, roi.height + 4) & cv::Rect(0, 0, cols, rows);
  s.grid_ = s.grid_.Cropped(roi);
  s.owner_ = s.owner_(roi).clone();
  s.confidence_ = s.confidence_(roi).clone();
  for (Camera& c : s.cameras_) c.confidence = c.confidence(roi).clone();
  map_x = map_x(roi).clone();
  map_y = map_y(roi).clone();
  s.known_ = s.owner_ >= 0;
  // Attitude Jacobians of every known cell's sample position, by central differences.
  const double eps = 0.25 * M_PI / 180.0;
  const Eigen::Matrix3d tilts[4] = {Tilt(eps, 0.0).transpose(), Tilt(-eps, 0.0).transpose(),
                                    Tilt(0.0, eps).transpose(), Tilt(0.0, -eps).transpose()};
  for (int r = 0; r < s.grid_.rows(); ++r) {
    for (int col = 0; col < s.grid_.cols(); ++col) {
      const int cam = s.owner_.at<int8_t>(r, col);
      if (cam < 0) continue;
      const CameraInfo& info = rig.cameras[cam];
      const Eigen::Isometry3d camera_from_body = info.body_from_camera.inverse();
      const Eigen::Vector2d p = s.grid_.CellToBody(col, r);
      const Eigen::Vector3d ground(p.x(), p.y(), 0.0);
      Eigen::Vector2d uv[4];
      bool ok = true;
      for (int k = 0; k < 4 && ok; ++k)
        ok = info.model.RayToPixel(camera_from_body * (tilts[k] * ground), &uv[k]);
      CellSample c;
      c.index = r * s.grid_.cols() + col;
      c.u = map_x.at<float>(r, col);
      c.v = map_y.at<float>(r, col);
      const Eigen::Vector2d dp = ok ? Eigen::Vector2d((uv[0] - uv[1]) / (2 * eps)) : Eigen::Vector2d::Zero();
      const Eigen::Vector2d dr = ok ? Eigen::Vector2d((uv[2] - uv[3]) / (2 * eps)) : Eigen::Vector2d::Zero();
      c.du_dp = static_cast<float>(dp.x());
      c.dv_dp = static_cast<float>(dp.y());
      c.du_dr = static_cast<float>(dr.x());
      c.dv_dr = static_cast<float>(dr.y());
      c.v_lo = static_cast<float>(s.camera_row_offset_[cam]);
      c.v_hi = static_cast<float>(s.camera_row_offset_[cam] + s.cameras_[cam].height - 1);
      c.u_hi = static_cast<float>(s.cameras_[cam].width - 1);
      s.cells_.push_back(c);
    }
  }
  cv::convertMaps(map_x, map_y, s.map_fixed_, s.map_interp_, CV_16SC2, false);
  cv::Mat unused;
  cv::convertMaps(map_x, map_y, s.map_nearest_, unused, CV_16SC2, true);
  return s;
}

absl::Status BevStitcher::Stack(const std::vector<cv::Mat>& images, int type) const {
  if (images.size() != cameras_.size())
    return absl::InvalidArgumentError(absl::StrCat("front end: expected ", cameras_.size(),
                                                   " camera images, got ", images.size()));
  int total = 0;
  for (const Camera& c : cameras_) total += c.height;
  const int width = cameras_[0].width;
  int max_width = 0;
  for (const Camera& c : cameras_) max_width = std::max(max_width, c.width);
  stacked_.create(total, max_width, type);
  if (max_width != width) stacked_.setTo(cv::Scalar::all(0));
  int row = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    const cv::Mat& img = images[i];
    const Camera& c = cameras_[i];
    if (img.type() != type || img.cols != c.width || img.rows != c.height)
      return absl::InvalidArgumentError(
          absl::StrCat("front end: image of camera ", i, " is ", img.cols, "x", img.rows,
                       " type ", img.type(), ", expected ", c.width, "x", c.height, " type ",
                       type));
    img.copyTo(stacked_(cv::Rect(0, row, c.width, c.height)));
    row += c.height;
  }
  return absl::OkStatus();
}

void BevStitcher::BuildTiltedMaps(const BodyAttitude& a, bool nearest) const {
  cv::Mat& fixed = nearest ? frame_nearest_ : frame_fixed_;
  if (fixed.empty()) fixed = (nearest ? map_nearest_ : map_fixed_).clone();
  if (!nearest && frame_interp_.empty()) frame_interp_ = map_interp_.clone();
  const float dp = static_cast<float>(a.pitch_rad), dr = static_cast<float>(a.roll_rad);
  auto* xy = reinterpret_cast<int16_t*>(fixed.data);
  auto* tab = nearest ? nullptr : reinterpret_cast<uint16_t*>(frame_interp_.data);
  for (const CellSample& c : cells_) {
    // Clamped to the owner camera's image, so a sample never reads a neighbour in the stack.
    const float u = std::clamp(c.u + c.du_dp * dp + c.du_dr * dr, 0.f, c.u_hi);
    const float v = std::clamp(c.v + c.dv_dp * dp + c.dv_dr * dr, c.v_lo, c.v_hi);
    if (nearest) {
      xy[2 * c.index] = static_cast<int16_t>(std::lrint(u));
      xy[2 * c.index + 1] = static_cast<int16_t>(std::lrint(v));
    } else {
      const int iu = static_cast<int>(std::lrint(u * kInterTab));
      const int iv = static_cast<int>(std::lrint(v * kInterTab));
      xy[2 * c.index] = static_cast<int16_t>(iu >> kInterBits);
      xy[2 * c.index + 1] = static_cast<int16_t>(iv >> kInterBits);
      tab[c.index] = static_cast<uint16_t>((iv & (kInterTab - 1)) * kInterTab + (iu & (kInterTab - 1)));
    }
  }
}

bool BevStitcher::CellPixel(int col, int row, const BodyAttitude& a, int* camera,
                            Eigen::Vector2d* uv) const {
  if (col < 0 || row < 0 || col >= grid_.cols() || row >= grid_.rows()) return false;
  const int cam = owner_.at<int8_t>(row, col);
  if (cam < 0) return false;
  const int index = row * grid_.cols() + col;
  auto it = std::lower_bound(cells_.begin(), cells_.end(), index,
                             [](const CellSample& c, int i) { return c.index < i; });
  if (it == cells_.end() || it->index != index) return false;
  *camera = cam;
  *uv = Eigen::Vector2d(it->u + it->du_dp * a.pitch_rad + it->du_dr * a.roll_rad,
                        it->v + it->dv_dp * a.pitch_rad + it->dv_dr * a.roll_rad -
                            camera_row_offset_[cam]);
  return true;
}

absl::Status BevStitcher::RemapBgr(const std::vector<cv::Mat>& bgr, cv::Mat* out,
                                   const BodyAttitude& attitude) const {
  absl::Status st = Stack(bgr, CV_8UC3);
  if (!st.ok()) return st;
  const bool level = attitude.IsLevel();
  if (!level) BuildTiltedMaps(attitude, false);
  cv::remap(stacked_, *out, level ? map_fixed_ : frame_fixed_, level ? map_interp_ : frame_interp_,
            cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  return absl::OkStatus();
}

absl::Status BevStitcher::RemapLabels(const std::vector<cv::Mat>& labels, cv::Mat* out,
                                      const BodyAttitude& attitude) const {
  absl::Status st = Stack(labels, CV_8U);
  if (!st.ok()) return st;
  const bool level = attitude.IsLevel();
  if (!level) BuildTiltedMaps(attitude, true);
  cv::remap(stacked_, *out, level ? map_nearest_ : frame_nearest_, cv::Mat(), cv::INTER_NEAREST,
            cv::BORDER_CONSTANT, cv::Scalar::all(0));
  return absl::OkStatus();
}

}  // namespace lessmap
