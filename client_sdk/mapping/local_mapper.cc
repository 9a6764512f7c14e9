#include "client_sdk/mapping/local_mapper.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "common/fusion/log_odds.h"

namespace lessmap {
namespace {

double PointSegmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d d = b - a;
  const double t = std::clamp((p - a).dot(d) / std::max(d.squaredNorm(), 1e-12), 0.0, 1.0);
  return (p - a - t * d).norm();
}

// Key of the coarse cell holding `p`, on the lattice of cell centres through `origin`.
int64_t CoarseKey(const Eigen::Vector2d& p, const Eigen::Vector2d& origin, double cell_m) {
  const int64_t ix = std::llround((p.x() - origin.x()) / cell_m);
  const int64_t iy = std::llround((p.y() - origin.y()) / cell_m);
  return (ix << 32) ^ (iy & 0xffffffffLL);
}

}  // namespace

std::vector<LineFeature> LocalKeyframe::FusedLines() const {
  std::vector<LineFeature> out;
  out.reserve(batches.size());
  for (const LineBatch& b : batches) out.push_back(b.fused);
  return out;
}

MapKeyframe LocalKeyframe::ToMapKeyframe(uint64_t id, const SE2& world_from_frame,
                                         const Eigen::Matrix3d& covariance, bool valid,
                                         double cell_m) const {
  MapKeyframe m;
  m.id = id;
  m.timestamp_ns = timestamp_ns;
  m.world_from_keyframe = world_from_frame * frame_from_keyframe;
  m.covariance = covariance;
  m.valid = valid;
  for (const LineBatch& b : batches) m.lines.push_back({b.fused, b.log_odds, b.observations});
  if (!observed_cells.empty()) {
    Eigen::AlignedBox2d box;
    std::vector<Eigen::Vector2d> world;
    for (const auto& c : observed_cells) {
      world.push_back(m.world_from_keyframe * c);
      box.extend(world.back());
    }
    const Eigen::Vector2d pad(cell_m, cell_m);
    m.observed = ObservedMask::Covering(box.min() - pad, box.max() + pad, cell_m);
    for (const auto& w : world) {
      const Eigen::Vector2d rel = (w - m.observed.origin) / cell_m;
      const int col = static_cast<int>(std::floor(rel.x())), row = static_cast<int>(std::floor(rel.y()));
      if (col >= 0 && row >= 0 && col < m.observed.width && row < m.observed.height) m.observed.Set(col, row, true);
    }
  }
  return m;
}

std::vector<ObservedCell> ObservedCells(const cv::Mat& label, const BevGrid& grid, double cell_m,
                                        double min_fraction, const cv::Mat& confidence) {
  std::vector<ObservedCell> out;
  if (label.empty() || label.type() != CV_8U) return out;
  const bool with_confidence = confidence.type() == CV_32F && confidence.size() == label.size();
  const int k = std::max(1, static_cast<int>(std::round(cell_m / grid.cell_m())));
  for (int r0 = 0; r0 + k <= label.rows; r0 += k)
    for (int c0 = 0; c0 + k <= label.cols; c0 += k) {
      int seen = 0;
      double conf = 0.0;
      for (int r = r0; r < r0 + k; ++r) {
        const uint8_t* row = label.ptr<uint8_t>(r);
        const float* cf = with_confidence ? confidence.ptr<float>(r) : nullptr;
        for (int c = c0; c < c0 + k; ++c) {
          const Label l = static_cast<Label>(row[c]);
          const bool s = l == Label::kGround || IsMarking(l);
          seen += s;
          if (s && cf) conf += cf[c];
        }
      }
      if (seen >= min_fraction * k * k)
        out.push_back({grid.CellToBody(c0 + 0.5 * (k - 1), r0 + 0.5 * (k - 1)),
                       with_confidence ? static_cast<float>(conf / seen) : 1.f});
    }
  return out;
}

std::vector<ObservedCell> ObservedCells(const FrontEnd& front_end, const LocalMapperOptions& options) {
  return ObservedCells(front_end.last_bev_label(), front_end.grid(), options.observed_cell_m,
                       options.observed_min_fraction, front_end.stitcher().confidence());
}

std::optional<LocalKeyframe> LocalMapper::AddFrame(const FrameFeatures& frame, const SE2& pose,
                                                   const std::vector<ObservedCell>& observed) {
  std::optional<LocalKeyframe> closed;
  bool start = open_ == nullptr;
  if (!start) {
    const SE2 moved = open_->frame_from_keyframe.inverse() * pose;
    start = moved.translation().norm() > options_.keyframe_distance_m ||
            std::abs(moved.yaw()) > options_.keyframe_angle_rad;
    if (start) closed = Close();
  }
  if (start) {
    open_ = std::make_unique<Open>();
    open_->timestamp_ns = frame.timestamp_ns;
    open_->frame_from_keyframe = pose;
    open_->batcher = std::make_unique<KeyframeBatcher>(options_.association);
  }
  const SE2 kf_from_body = open_->frame_from_keyframe.inverse() * pose;
  Open::View* view = nullptr;
  if (!observed.empty() && options_.miss_log_odds > 0.0) {
    view = &open_->views.emplace_back();
    view->body_from_kf = kf_from_body.inverse();
    view->origin = observed.front().centre;
    for (const ObservedCell& c : observed)
      view->cells[CoarseKey(c.centre, view->origin, options_.observed_cell_m)] = c.confidence;
  }
  for (const LineFeature& line : frame.lines) {
    LineFeature moved = line;
    moved.p0 = kf_from_body * line.p0;
    moved.p1 = kf_from_body * line.p1;
    moved.normal = kf_from_body.Rotate(line.normal);
    open_->batcher->Add(moved);
    if (view) view->lines.push_back(moved);
  }
  for (const ObservedCell& c : observed) open_->observed.push_back(kf_from_body * c.centre);
  return closed;
}

std::optional<LocalKeyframe> LocalMapper::Flush() {
  if (!open_) return std::nullopt;
  return Close();
}

LocalKeyframe LocalMapper::Close() {
  LocalKeyframe kf;
  kf.timestamp_ns = open_->timestamp_ns;
  kf.frame_from_keyframe = open_->frame_from_keyframe;
  kf.batches = open_->batcher->batches();
  // Negative evidence: frames that saw a batch's middle and found no line there.
  const double min_cos = std::cos(options_.miss_max_normal_angle_rad);
  const double c0 = options_.miss_confidence_zero;
  const double span = std::max(options_.miss_confidence_full - c0, 1e-6);
  for (const Open::View& v : open_->views) {
    for (LineBatch& batch : kf.batches) {
      const Eigen::Vector2d mid = batch.fused.Midpoint();
      const auto cell = v.cells.find(CoarseKey(v.body_from_kf * mid, v.origin, options_.observed_cell_m));
      if (cell == v.cells.end()) continue;
      const double weight = std::clamp((cell->second - c0) / span, 0.0, 1.0);
      if (weight <= 0.0) continue;
      const bool found = std::any_of(v.lines.begin(), v.lines.end(), [&](const LineFeature& l) {
        return l.normal.dot(batch.fused.normal) >= min_cos &&
               PointSegmentDistance(mid, l.p0, l.p1) <= options_.miss_radius_m;
      });
      if (!found) batch.log_odds -= weight * options_.miss_log_odds;
    }
  }
  kf.points = open_->batcher->SamplePoints(options_.point_spacing_m);
  // Deduplicate observed cells on the coarse grid of the keyframe frame.
  std::set<std::pair<int, int>> cells;
  const double c = options_.observed_cell_m;
  for (const auto& p : open_->observed) {
    const std::pair<int, int> key{static_cast<int>(std::floor(p.x() / c)), static_cast<int>(std::floor(p.y() / c))};
    if (cells.insert(key).second) kf.observed_cells.push_back(Eigen::Vector2d((key.first + 0.5) * c, (key.second + 0.5) * c));
  }
  open_.reset();
  return kf;
}

}  // namespace lessmap
