// Test-only helper (header-only, used by the registration and fusion unit tests): a world of
// rectangular paint stripes and frames "seen" from a body pose, with contour points every
// `spacing_m` along the stripe edges (outward normals, contour id = stripe, line id = edge)
// and one exact line per visible edge. Not part of the library API.
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include "common/geometry/features.h"
#include "common/geometry/se2.h"

namespace lessmap::testing {

struct Stripe {
  Eigen::Vector2d centre;
  double yaw_rad;
  double length_m;
  double width_m = 0.15;
};

struct SceneOptions {
  double range_m = 8.0;
  double spacing_m = 0.025;
  double noise_m = 0.0;  // along the normal
  unsigned seed = 1;
};

// The frame seen from `world_from_body`, in body coordinates.
inline FrameFeatures SeeFrame(const std::vector<Stripe>& stripes, const SE2& world_from_body,
                              const SceneOptions& o = {}) {
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  const SE2 body_from_world = world_from_body.inverse();
  FrameFeatures f;
  for (size_t s = 0; s < stripes.size(); ++s) {
    const Stripe& st = stripes[s];
    const SE2 world_from_stripe(st.centre, st.yaw_rad);
    const double hl = 0.5 * st.length_m, hw = 0.5 * st.width_m;
    const Eigen::Vector2d c[4] = {{-hl, -hw}, {hl, -hw}, {hl, hw}, {-hl, hw}};  // CCW
    for (int e = 0; e < 4; ++e) {
      const Eigen::Vector2d a = world_from_stripe * c[e], b = world_from_stripe * c[(e + 1) % 4];
      const Eigen::Vector2d dir = (b - a).normalized();
      const Eigen::Vector2d normal(dir.y(), -dir.x());  // outward for a CCW polygon
      const double len = (b - a).norm();
      const int line_id = static_cast<int>(f.lines.size());
      double u_min = 1e9, u_max = -1e9;
      int count = 0;
      for (double u = 0.5 * o.spacing_m; u < len; u += o.spacing_m) {
        const Eigen::Vector2d pw = a + u * dir;
        if ((pw - world_from_body.translation()).norm() > o.range_m) continue;
        ContourPoint p;
        p.position = body_from_world * (pw + o.noise_m * noise(rng) * normal);
        p.normal = body_from_world.Rotate(normal);
        p.contour_id = static_cast<int32_t>(s);
        p.line_id = line_id;
        p.confidence = 0.9f;
        f.points.push_back(p);
        u_min = std::min(u_min, u);
        u_max = std::max(u_max, u);
        ++count;
      }
      if (count < 2) {
        // Drop the edge's points: no line was fitted to it.
        while (!f.points.empty() && f.points.back().line_id == line_id) f.points.pop_back();
        continue;
      }
      LineFeature l;
      l.p0 = body_from_world * (a + u_min * dir);
      l.p1 = body_from_world * (a + u_max * dir);
      l.normal = body_from_world.Rotate(normal);
      l.contour_id = static_cast<int32_t>(s);
      l.confidence = 0.9f;
      l.point_count = count;
      f.lines.push_back(l);
    }
  }
  return f;
}

// A parking row: `n` slot stripes 5 m long, 2.5 m apart, with a lane line across their ends,
// a second row facing it, and a few oblique stripes (arrow-like) so every direction is seen.
inline std::vector<Stripe> ParkingLayout() {
  std::vector<Stripe> s;
  for (int i = -4; i <= 4; ++i) {
    s.push_back({{2.5 * i, 5.7}, M_PI / 2, 5.0});
    s.push_back({{2.5 * i + 1.2, -5.7}, M_PI / 2, 5.0});
  }
  s.push_back({{0.0, 3.0}, 0.0, 22.0});
  s.push_back({{0.0, -3.0}, 0.0, 22.0});
  s.push_back({{1.5, 0.4}, 0.0, 2.0});        // arrow shaft
  s.push_back({{3.3, 0.8}, -0.6, 1.0});       // arrow head
  s.push_back({{3.3, 0.0}, 0.6, 1.0});
  return s;
}

// Two long lane lines: a corridor along x with nothing that fixes x.
inline std::vector<Stripe> CorridorLayout() {
  return {{{0.0, 1.8}, 0.0, 200.0}, {{0.0, -1.8}, 0.0, 200.0}};
}

}  // namespace lessmap::testing
