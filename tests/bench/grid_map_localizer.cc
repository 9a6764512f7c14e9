#include "tests/bench/grid_map_localizer.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace lessmap::bench {
namespace {

double LogOdds(double p) { return std::log(p / (1.0 - p)); }

}  // namespace

void ProbabilityGridMap::AddFrame(const FrameFeatures& frame, const SE2& world_from_body) {
  frame_cells_.clear();
  const double inv = 1.0 / options_.cell_m;
  for (const ContourPoint& c : frame.points) {
    const Eigen::Vector2d p = world_from_body * c.position;
    frame_cells_.push_back(Key(static_cast<int>(std::floor(p.x() * inv)), static_cast<int>(std::floor(p.y() * inv))));
  }
  std::sort(frame_cells_.begin(), frame_cells_.end());
  frame_cells_.erase(std::unique(frame_cells_.begin(), frame_cells_.end()), frame_cells_.end());
  for (int64_t k : frame_cells_) ++hits_[k];
}

double ProbabilityGridMap::Probability(const Eigen::Vector2d& p) const {
  const double inv = 1.0 / options_.cell_m;
  auto it = hits_.find(Key(static_cast<int>(std::floor(p.x() * inv)), static_cast<int>(std::floor(p.y() * inv))));
  const double l = LogOdds(options_.prior_probability) +
                   (it == hits_.end() ? 0 : it->second) * LogOdds(options_.hit_probability);
  return 1.0 / (1.0 + std::exp(-l));
}

void ProbabilityGridMap::Finish() {
  markings_.clear();
  field_.clear();
  nx_ = ny_ = 0;
  if (hits_.empty()) return;
  // Binary Bayes filter: l = l0 + hits * l_hit; a marking when l >= l(threshold).
  const double l0 = LogOdds(options_.prior_probability), lh = LogOdds(options_.hit_probability);
  const double lt = LogOdds(options_.marking_probability);
  int min_x = INT32_MAX, min_y = INT32_MAX, max_x = INT32_MIN, max_y = INT32_MIN;
  std::vector<std::pair<int, int>> cells;
  for (const auto& [key, hits] : hits_) {
    const int ix = static_cast<int32_t>(key >> 32), iy = static_cast<int32_t>(key & 0xffffffff);
    min_x = std::min(min_x, ix), max_x = std::max(max_x, ix);
    min_y = std::min(min_y, iy), max_y = std::max(max_y, iy);
    if (l0 + hits * lh >= lt) cells.push_back({ix, iy});
  }
  std::sort(cells.begin(), cells.end());
  for (const auto& [ix, iy] : cells) markings_.push_back(options_.cell_m * Eigen::Vector2d(ix + 0.5, iy + 0.5));
  // Likelihood field: exp(-d^2 / 2 sigma^2) of the distance to the nearest marking cell.
  const int margin = static_cast<int>(std::ceil(1.0 / options_.cell_m));
  ix0_ = min_x - margin, iy0_ = min_y - margin;
  nx_ = max_x - min_x + 1 + 2 * margin, ny_ = max_y - min_y + 1 + 2 * margin;
  cv::Mat free(ny_, nx_, CV_8U, cv::Scalar(255));
  for (const auto& [ix, iy] : cells) free.at<uint8_t>(iy - iy0_, ix - ix0_) = 0;
  cv::Mat dist;
  cv::distanceTransform(free, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  field_.resize(static_cast<size_t>(nx_) * ny_);
  const double s2 = 2.0 * options_.likelihood_sigma_m * options_.likelihood_sigma_m;
  for (int r = 0; r < ny_; ++r)
    for (int c = 0; c < nx_; ++c) {
      const double d = dist.at<float>(r, c) * options_.cell_m;
      field_[static_cast<size_t>(r) * nx_ + c] = static_cast<float>(std::exp(-d * d / s2));
    }
}

double ProbabilityGridMap::Likelihood(const Eigen::Vector2d& p) const {
  const int c = static_cast<int>(std::floor(p.x() / options_.cell_m)) - ix0_;
  const int r = static_cast<int>(std::floor(p.y() / options_.cell_m)) - iy0_;
  if (c < 0 || r < 0 || c >= nx_ || r >= ny_) return 0.0;
  return field_[static_cast<size_t>(r) * nx_ + c];
}

GridMapLocalizer::GridMapLocalizer(const ProbabilityGridMap* map, GridLocalizerOptions options)
    : map_(map), options_(options) {
  std::vector<ContourPoint> pts;
  pts.reserve(map->marking_cells().size());
  for (const Eigen::Vector2d& c : map->marking_cells()) {
    ContourPoint p;
    p.position = c;
    pts.push_back(p);
  }
  target_ = std::make_unique<PointIcpTarget>(pts);
}

std::optional<SE2> GridMapLocalizer::SearchInitialPose(const FrameFeatures& frame, const SE2& hint) const {
  if (frame.points.empty() || map_->marking_cells().empty()) return std::nullopt;
  std::vector<Eigen::Vector2d> sample;
  const size_t stride = std::max<size_t>(1, frame.points.size() / options_.init_score_points);
  for (size_t i = 0; i < frame.points.size(); i += stride) sample.push_back(frame.points[i].position);
  struct Candidate {
    double score;
    SE2 pose;
  };
  std::vector<Candidate> best;
  const int nr = static_cast<int>(std::round(options_.init_radius_m / options_.init_step_m));
  const int ny = static_cast<int>(std::round(options_.init_yaw_range_rad / options_.init_yaw_step_rad));
  std::vector<Eigen::Vector2d> rp(sample.size());
  for (int iy = -ny; iy <= ny; ++iy) {
    const double yaw = hint.yaw() + iy * options_.init_yaw_step_rad;
    const SE2 rot(0.0, 0.0, yaw);
    for (size_t k = 0; k < sample.size(); ++k) rp[k] = rot * sample[k];
    for (int ix = -nr; ix <= nr; ++ix)
      for (int jy = -nr; jy <= nr; ++jy) {
        const Eigen::Vector2d t = hint.translation() + options_.init_step_m * Eigen::Vector2d(ix, jy);
        if ((t - hint.translation()).norm() > options_.init_radius_m + 1e-9) continue;
        double score = 0.0;  // mean likelihood: correlative scan matching
        for (const Eigen::Vector2d& q : rp) score += map_->Likelihood(q + t);
        best.push_back({score / sample.size(), SE2(t, yaw)});
      }
  }
  const size_t keep = std::min<size_t>(best.size(), options_.init_refine);
  std::partial_sort(best.begin(), best.begin() + keep, best.end(),
                    [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  RegistrationOptions wide = options_.icp;
  wide.initial_gate_m = std::max(wide.initial_gate_m, options_.init_step_m);
  std::optional<SE2> found;
  double found_ratio = options_.init_min_inlier_ratio;
  for (size_t i = 0; i < keep; ++i) {
    const PointIcpResult r = PointToPointIcp(frame.points, *target_, best[i].pose, wide);
    const double ratio = static_cast<double>(r.num_inliers) / frame.points.size();
    if (r.converged && ratio > found_ratio) {
      found_ratio = ratio;
      found = r.target_from_source;
    }
  }
  return found;
}

GridLocalizationResult GridMapLocalizer::ProcessFrame(const FrameFeatures& frame, const SE2& odom_from_body) {
  GridLocalizationResult out;
  if (!initialized_) {
    if (!hint_) return out;
    const std::optional<SE2> pose = SearchInitialPose(frame, *hint_);
    if (!pose) {
      out.world_from_body = *hint_;
      return out;
    }
    initialized_ = true;
    last_odom_ = odom_from_body;
    last_world_ = *pose;
    out.world_from_body = *pose;
    out.initialized = out.valid = true;
    return out;
  }
  const SE2 predicted = last_world_ * (last_odom_.inverse() * odom_from_body);
  out.world_from_body = predicted;
  out.initialized = true;
  if (!frame.points.empty()) {
    const PointIcpResult r = PointToPointIcp(frame.points, *target_, predicted, options_.icp);
    out.inlier_ratio = static_cast<double>(r.num_inliers) / frame.points.size();
    const SE2 corr = predicted.inverse() * r.target_from_source;
    out.valid = r.converged && out.inlier_ratio >= options_.min_inlier_ratio &&
                corr.translation().norm() <= options_.max_correction_m &&
                std::abs(corr.yaw()) <= options_.max_correction_rad;
    if (out.valid) out.world_from_body = r.target_from_source;
  }
  last_odom_ = odom_from_body;
  last_world_ = out.world_from_body;
  return out;
}

}  // namespace lessmap::bench
