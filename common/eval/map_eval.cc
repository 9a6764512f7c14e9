#include "common/eval/map_eval.h"

#include <algorithm>
#include <cmath>

#include "common/registration/segment_index.h"

namespace lessmap {
namespace {

// Distance from `p` to the nearest line of `index` whose normal agrees with `n`, or a large
// number when none lies within reach.
double NearestAgreeing(const SegmentIndex& index, const std::vector<Eigen::Vector2d>& normals,
                       const Eigen::Vector2d& p, const Eigen::Vector2d& n, double min_cos) {
  double best = 1e9;
  const SegmentIndex::Range r = index.Candidates(p);
  for (const int32_t* it = r.begin; it != r.end; ++it) {
    if (normals[*it].dot(n) < min_cos) continue;
    best = std::min(best, index.SegmentDistanceSq(*it, p));
  }
  return std::sqrt(best);
}

template <typename Fn>
void Sample(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double step, Fn&& fn) {
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / step)));
  for (int i = 0; i < n; ++i) fn(a + (b - a) * ((i + 0.5) / n), len / n);
}

// Route poses at least `step_m` apart (the first always) and an index of their positions
// (each a 1 mm segment) that yields the poses within `reach_m` of a point.
struct RouteSamples {
  std::vector<SE2> poses;
  SegmentIndex index;
};

RouteSamples SampleRoute(const std::vector<StampedPose>& route, double step_m, double reach_m) {
  RouteSamples out;
  std::vector<LineFeature> segs;
  for (const StampedPose& p : route) {
    const SE2 pose = p.Planar();
    if (!out.poses.empty() && (out.poses.back().translation() - pose.translation()).norm() < step_m) continue;
    out.poses.push_back(pose);
    LineFeature f;
    f.p0 = pose.translation();
    f.p1 = f.p0 + Eigen::Vector2d(1e-3, 0);
    segs.push_back(f);
  }
  if (!segs.empty()) out.index.Build(segs, 1.0, reach_m);
  return out;
}

int Bin(double d) {
  return std::min(MapEvalResult::kHistogramBins - 1, static_cast<int>(std::floor(d / 0.01)));
}

}  // namespace

MapEvalResult EvaluateMap(const std::vector<MapLine>& map, const GroundTruth& truth,
                          const SE2& world_from_map, const std::vector<StampedPose>& route,
                          const MapEvalOptions& o, const VisibilityTest& visible) {
  MapEvalResult res;
  const double min_cos = std::cos(o.max_normal_angle_rad);
  // Map lines in W.
  std::vector<LineFeature> map_w;
  std::vector<Eigen::Vector2d> map_normals;
  for (const MapLine& m : map) {
    LineFeature f;
    f.p0 = world_from_map * m.p0;
    f.p1 = world_from_map * m.p1;
    f.normal = world_from_map.Rotate(m.normal);
    map_w.push_back(f);
    map_normals.push_back(f.normal);
  }
  std::vector<LineFeature> edges;
  std::vector<Eigen::Vector2d> edge_normals;
  for (const MarkingEdge& e : truth.edges) {
    LineFeature f;
    f.p0 = e.a;
    f.p1 = e.b;
    f.normal = e.normal;
    edges.push_back(f);
    edge_normals.push_back(e.normal);
  }
  SegmentIndex edge_index, map_index;
  // Reach beyond the tolerance only for the diagnostic histograms (the scores gate on it).
  const double reach = std::max(o.tolerance_m, 0.01 * MapEvalResult::kHistogramBins);
  edge_index.Build(edges, 0.25, reach);
  map_index.Build(map_w, 0.25, reach);

  double good = 0.0, sq = 0.0, nsq = 0.0;
  for (const LineFeature& f : map_w) {
    Sample(f.p0, f.p1, o.sample_step_m, [&](const Eigen::Vector2d& p, double w) {
      res.map_length_m += w;
      const double d = NearestAgreeing(edge_index, edge_normals, p, f.normal, min_cos);
      res.precision_histogram_m[Bin(d)] += w;
      if (d > o.tolerance_m && NearestAgreeing(edge_index, edge_normals, p, -f.normal, min_cos) <= o.tolerance_m)
        res.wrong_side_m += w;
      if (d <= o.tolerance_m) {
        good += w;
        sq += d * d;
        nsq += 1.0;
      }
    });
  }
  res.map_lines = map.size();
  res.precision = res.map_length_m > 0 ? good / res.map_length_m : 0.0;
  res.rms_m = nsq > 0 ? std::sqrt(sq / nsq) : 0.0;

  // Reachable edges: near the route (subsampled every ~0.5 m); seen edges: visible from a
  // route pose (every seen_step_m).
  const RouteSamples near_route = SampleRoute(route, 0.5, o.reach_m);
  const RouteSamples seen_from = visible ? SampleRoute(route, o.seen_step_m, o.reach_m) : RouteSamples{};
  double covered = 0.0;
  for (size_t i = 0; i < edges.size(); ++i) {
    Sample(edges[i].p0, edges[i].p1, o.sample_step_m, [&](const Eigen::Vector2d& p, double w) {
      int band = 0;
      if (!near_route.poses.empty()) {
        double best_sq = o.reach_m * o.reach_m;
        bool near = false;
        const SegmentIndex::Range r = near_route.index.Candidates(p);
        for (const int32_t* it = r.begin; it != r.end; ++it) {
          const double dsq = near_route.index.SegmentDistanceSq(*it, p);
          if (dsq <= best_sq) {
            best_sq = dsq;
            near = true;
          }
        }
        if (!near) return;
        band = std::min(MapEvalResult::kRouteBands - 1,
                        static_cast<int>(std::sqrt(best_sq) / o.reach_m * MapEvalResult::kRouteBands));
      }
      res.reachable_edge_length_m += w;
      res.reachable_band_m[band] += w;
      const double d = NearestAgreeing(map_index, map_normals, p, edge_normals[i], min_cos);
      res.recall_histogram_m[Bin(d)] += w;
      if (d <= o.tolerance_m) {
        covered += w;
        res.covered_band_m[band] += w;
      }
      if (seen_from.poses.empty()) return;
      const SegmentIndex::Range r = seen_from.index.Candidates(p);
      for (const int32_t* it = r.begin; it != r.end; ++it) {
        if (!visible(p, seen_from.poses[*it])) continue;
        res.seen_edge_length_m += w;
        if (d <= o.tolerance_m) res.seen_covered_m += w;
        break;
      }
    });
  }
  res.recall = res.reachable_edge_length_m > 0 ? covered / res.reachable_edge_length_m : 0.0;
  return res;
}

}  // namespace lessmap
