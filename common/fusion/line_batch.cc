#include "common/fusion/line_batch.h"

#include <algorithm>
#include <cmath>

#include "common/fusion/log_odds.h"
#include "common/registration/point_to_line.h"

namespace lessmap {
namespace {

int64_t CellKey(int64_t ix, int64_t iy) { return (ix << 32) ^ (iy & 0xffffffffLL); }

}  // namespace

LineFeature FuseLines(const LineFeature& a, double wa, const LineFeature& b, double wb) {
  const Eigen::Vector2d da = a.Direction();
  Eigen::Vector2d db = b.Direction();
  if (da.dot(db) < 0) db = -db;
  const double w = std::max(wa + wb, 1e-12);
  const Eigen::Vector2d d = (wa * da + wb * db).normalized();
  const Eigen::Vector2d c = (wa * a.Midpoint() + wb * b.Midpoint()) / w;
  double tmin = 1e300, tmax = -1e300;
  for (const Eigen::Vector2d& p : {a.p0, a.p1, b.p0, b.p1}) {
    const double t = d.dot(p - c);
    tmin = std::min(tmin, t);
    tmax = std::max(tmax, t);
  }
  LineFeature out = a;
  out.p0 = c + tmin * d;
  out.p1 = c + tmax * d;
  const Eigen::Vector2d left(-d.y(), d.x());
  out.normal = left.dot(a.normal) >= 0 ? left : Eigen::Vector2d(-left);
  return out;
}

KeyframeBatcher::KeyframeBatcher(AssociationOptions association, BatchOptions options)
    : association_(association), options_(options) {}

void KeyframeBatcher::Add(const LineFeature& line) {
  Insert(line, LogOdds(line.confidence), 1, std::max<double>(line.confidence, 1e-3));
}

void KeyframeBatcher::AddWeighted(const LineFeature& line, double log_odds, int32_t observations) {
  // A fused batch votes with its log-odds; its geometry weighs by confidence and count.
  Insert(line, log_odds, observations, std::max<double>(line.confidence, 1e-3) * std::max(1, observations));
}

std::vector<int64_t> KeyframeBatcher::CellsOf(const LineFeature& l) const {
  const double m = association_.max_perpendicular_m;
  const int64_t x0 = static_cast<int64_t>(std::floor((std::min(l.p0.x(), l.p1.x()) - m) / cell_m_));
  const int64_t x1 = static_cast<int64_t>(std::floor((std::max(l.p0.x(), l.p1.x()) + m) / cell_m_));
  const int64_t y0 = static_cast<int64_t>(std::floor((std::min(l.p0.y(), l.p1.y()) - m) / cell_m_));
  const int64_t y1 = static_cast<int64_t>(std::floor((std::max(l.p0.y(), l.p1.y()) + m) / cell_m_));
  std::vector<int64_t> cells;
  for (int64_t ix = x0; ix <= x1; ++ix)
    for (int64_t iy = y0; iy <= y1; ++iy) cells.push_back(CellKey(ix, iy));
  return cells;
}

void KeyframeBatcher::IndexBatch(int id) {
  for (int64_t c : CellsOf(batches_[id].out.fused)) {
    auto& v = grid_[c];
    if (v.empty() || v.back() != id) v.push_back(id);
  }
}

void KeyframeBatcher::Insert(const LineFeature& line, double log_odds, int32_t observations, double weight) {
  if (!(line.Length() > 1e-6) || !line.p0.allFinite() || !line.p1.allFinite()) return;
  // Best-scoring batch that passes the association test.
  ++stamp_value_;
  stamp_.resize(batches_.size(), 0);
  int best = -1;
  double best_cost = 1e300;
  for (int64_t c : CellsOf(line)) {
    auto it = grid_.find(c);
    if (it == grid_.end()) continue;
    for (int id : it->second) {
      if (stamp_[id] == stamp_value_) continue;
      stamp_[id] = stamp_value_;
      const AssociationScore s = ScoreAssociation(line, batches_[id].out.fused, association_);
      if (!s.match) continue;
      const double cost = s.perpendicular_m - 0.01 * s.along_overlap;
      if (cost < best_cost) {
        best_cost = cost;
        best = id;
      }
    }
  }
  if (best < 0) {
    Batch b;
    b.out.fused = line;
    batches_.push_back(std::move(b));
    best = static_cast<int>(batches_.size()) - 1;
    stamp_.push_back(0);
  }
  Batch& b = batches_[best];
  b.out.log_odds += log_odds;  // eq. (6)
  b.out.observations += observations;
  b.label_weight[static_cast<int>(line.label) & 7] += weight;
  b.ends.push_back(line.p0);
  b.ends.push_back(line.p1);
  b.best.push_back({line, weight});
  std::stable_sort(b.best.begin(), b.best.end(), [](const Member& x, const Member& y) { return x.weight > y.weight; });
  if (static_cast<int>(b.best.size()) > options_.best_members) b.best.resize(options_.best_members);
  Refit(&b);
  IndexBatch(best);
}

void KeyframeBatcher::Refit(Batch* b) const {
  // Geometry: the best-observed members, fused by weight.
  LineFeature f = b->best.front().line;
  double w = b->best.front().weight;
  double conf = w * b->best.front().line.confidence, rms = w * b->best.front().line.fit_rms;
  int32_t points = 0;
  for (size_t i = 1; i < b->best.size(); ++i) {
    f = FuseLines(f, w, b->best[i].line, b->best[i].weight);
    w += b->best[i].weight;
    conf += b->best[i].weight * b->best[i].line.confidence;
    rms += b->best[i].weight * b->best[i].line.fit_rms;
  }
  for (const Member& m : b->best) points += m.line.point_count;
  // Extent: every member's endpoints projected on the fused line.
  const Eigen::Vector2d d = f.Direction(), c = f.Midpoint();
  double tmin = 1e300, tmax = -1e300;
  for (const auto& p : b->ends) {
    const double t = d.dot(p - c);
    tmin = std::min(tmin, t);
    tmax = std::max(tmax, t);
  }
  f.p0 = c + tmin * d;
  f.p1 = c + tmax * d;
  f.confidence = static_cast<float>(conf / w);
  f.fit_rms = static_cast<float>(rms / w);
  f.point_count = points;
  int label = static_cast<int>(f.label);
  for (int l = 0; l < 8; ++l)
    if (b->label_weight[l] > b->label_weight[label]) label = l;
  f.label = static_cast<Label>(label);
  b->out.fused = f;
}

std::vector<LineBatch> KeyframeBatcher::batches() const {
  std::vector<LineBatch> out;
  out.reserve(batches_.size());
  for (const Batch& b : batches_) out.push_back(b.out);
  return out;
}

std::vector<ContourPoint> KeyframeBatcher::SamplePoints(double spacing_m) const {
  std::vector<LineFeature> lines;
  lines.reserve(batches_.size());
  for (const Batch& b : batches_) lines.push_back(b.out.fused);
  return PointsAlongLines(lines, spacing_m);
}

}  // namespace lessmap
