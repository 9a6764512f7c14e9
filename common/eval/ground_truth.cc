#include "common/eval/ground_truth.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace lessmap {
namespace {

double SignedArea(const std::vector<Eigen::Vector2d>& ring) {
  double a = 0.0;
  for (size_t i = 0; i < ring.size(); ++i) {
    const auto& p = ring[i];
    const auto& q = ring[(i + 1) % ring.size()];
    a += p.x() * q.y() - p.y() * q.x();
  }
  return 0.5 * a;
}

std::vector<Eigen::Vector2d> OpenRing(std::vector<Eigen::Vector2d> ring) {
  if (ring.size() >= 2 && (ring.front() - ring.back()).norm() < 1e-9) ring.pop_back();
  return ring;
}

}  // namespace

double MarkingEdge::Distance(const Eigen::Vector2d& p) const {
  const Eigen::Vector2d d = b - a;
  const double len2 = d.squaredNorm();
  const double s = len2 > 0.0 ? std::clamp((p - a).dot(d) / len2, 0.0, 1.0) : 0.0;
  return (a + s * d - p).norm();
}

bool InsideRings(const std::vector<std::vector<Eigen::Vector2d>>& rings, const Eigen::Vector2d& p) {
  bool inside = false;
  for (const auto& ring : rings) {
    for (size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
      const auto& a = ring[i];
      const auto& b = ring[j];
      if ((a.y() > p.y()) != (b.y() > p.y()) &&
          p.x() < (b.x() - a.x()) * (p.y() - a.y()) / (b.y() - a.y()) + a.x())
        inside = !inside;
    }
  }
  return inside;
}

absl::StatusOr<GroundTruth> GroundTruthFromFeatures(const std::vector<GeoFeature>& features) {
  GroundTruth gt;
  for (const GeoFeature& f : features) {
    if (f.type != GeoFeature::Type::kPolygon || f.rings.empty()) continue;
    const std::string kind = f.properties.value("kind", std::string());
    if (kind == "marking") {
      GroundTruthMarking m;
      const std::string colour = f.properties.value("colour", std::string("white"));
      if (colour == "yellow") m.colour = Label::kYellowPaint;
      else if (colour == "white") m.colour = Label::kWhitePaint;
      else return absl::InvalidArgumentError(absl::StrCat("ground truth: marking colour '", colour, "'"));
      for (const auto& r : f.rings) {
        auto ring = OpenRing(r);
        if (ring.size() < 3) return absl::InvalidArgumentError("ground truth: ring with < 3 points");
        m.rings.push_back(std::move(ring));
      }
      gt.markings.push_back(std::move(m));
    } else if (kind == "occluder") {
      GroundTruthOccluder o;
      o.polygon = OpenRing(f.rings[0]);
      if (f.properties.contains("height") && f.properties["height"].is_number())
        o.height_m = f.properties["height"].get<double>();
      if (o.polygon.size() >= 3) gt.occluders.push_back(std::move(o));
    }
  }
  // Bounding boxes for the "inside another marking" test.
  std::vector<Eigen::AlignedBox2d> boxes;
  for (const auto& m : gt.markings) {
    Eigen::AlignedBox2d box;
    for (const auto& p : m.rings[0]) box.extend(p);
    boxes.push_back(box);
  }
  std::unordered_map<int64_t, std::vector<int>> grid;
  auto key = [](int64_t ix, int64_t iy) { return (ix << 32) ^ (iy & 0xffffffff); };
  for (size_t i = 0; i < boxes.size(); ++i)
    for (int64_t ix = std::floor(boxes[i].min().x()); ix <= std::floor(boxes[i].max().x()); ++ix)
      for (int64_t iy = std::floor(boxes[i].min().y()); iy <= std::floor(boxes[i].max().y()); ++iy)
        grid[key(ix, iy)].push_back(static_cast<int>(i));
  auto covered = [&](const Eigen::Vector2d& p, size_t self) {
    const auto it = grid.find(key(std::floor(p.x()), std::floor(p.y())));
    if (it == grid.end()) return false;
    for (int j : it->second)
      if (static_cast<size_t>(j) != self && boxes[j].contains(p) && InsideRings(gt.markings[j].rings, p))
        return true;
    return false;
  };
  // Edges: each ring side, cut into 2 cm pieces; pieces whose outside (1 cm beyond the edge)
  // is paint of another marking are dropped; runs of kept pieces become edges.
  constexpr double kPiece = 0.02, kProbe = 0.01;
  for (size_t mi = 0; mi < gt.markings.size(); ++mi) {
    const auto& m = gt.markings[mi];
    for (size_t ri = 0; ri < m.rings.size(); ++ri) {
      const auto& ring = m.rings[ri];
      const bool ccw = SignedArea(ring) > 0.0;
      // Outer ring: outward is to the right of travel when CCW. Hole: the opposite.
      const bool right_is_out = ccw == (ri == 0);
      for (size_t i = 0; i < ring.size(); ++i) {
        const Eigen::Vector2d a = ring[i], b = ring[(i + 1) % ring.size()];
        const double len = (b - a).norm();
        if (len < 1e-6) continue;
        const Eigen::Vector2d d = (b - a) / len;
        const Eigen::Vector2d n = right_is_out ? Eigen::Vector2d(d.y(), -d.x())
                                               : Eigen::Vector2d(-d.y(), d.x());
        const int pieces = std::max(1, static_cast<int>(std::ceil(len / kPiece)));
        int run_start = -1;
        for (int k = 0; k <= pieces; ++k) {
          bool keep = false;
          if (k < pieces) {
            const Eigen::Vector2d mid = a + (k + 0.5) / pieces * (b - a);
            keep = !covered(mid + kProbe * n, mi);
          }
          if (keep && run_start < 0) run_start = k;
          if (!keep && run_start >= 0) {
            MarkingEdge e;
            e.a = a + static_cast<double>(run_start) / pieces * (b - a);
            e.b = a + static_cast<double>(k) / pieces * (b - a);
            e.normal = n;
            e.colour = m.colour;
            e.marking_index = static_cast<int>(mi);
            gt.edges.push_back(e);
            run_start = -1;
          }
        }
      }
    }
  }
  return gt;
}

absl::StatusOr<GroundTruth> LoadGroundTruth(const std::string& path) {
  auto features = ReadGeoJson(path);
  if (!features.ok()) return features.status();
  return GroundTruthFromFeatures(*features);
}

EdgeGridIndex::EdgeGridIndex(const std::vector<MarkingEdge>& edges, double max_query_radius_m,
                           double cell_m)
    : cell_m_(cell_m) {
  for (size_t i = 0; i < edges.size(); ++i) {
    Eigen::AlignedBox2d box;
    box.extend(edges[i].a);
    box.extend(edges[i].b);
    const int64_t x0 = std::floor((box.min().x() - max_query_radius_m) / cell_m_);
    const int64_t x1 = std::floor((box.max().x() + max_query_radius_m) / cell_m_);
    const int64_t y0 = std::floor((box.min().y() - max_query_radius_m) / cell_m_);
    const int64_t y1 = std::floor((box.max().y() + max_query_radius_m) / cell_m_);
    for (int64_t ix = x0; ix <= x1; ++ix)
      for (int64_t iy = y0; iy <= y1; ++iy)
        cells_[(ix << 32) ^ (iy & 0xffffffff)].push_back(static_cast<int>(i));
  }
}

int64_t EdgeGridIndex::Key(const Eigen::Vector2d& p) const {
  const int64_t ix = std::floor(p.x() / cell_m_), iy = std::floor(p.y() / cell_m_);
  return (ix << 32) ^ (iy & 0xffffffff);
}

}  // namespace lessmap
