#include "tests/bench/synthetic_frames.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

namespace lessmap::bench {
namespace {

MarkingPolygon Rect(const Eigen::Vector2d& centre, double yaw, double length, double width,
                    Label label = Label::kWhitePaint) {
  const SE2 w(centre, yaw);
  const double hl = 0.5 * length, hw = 0.5 * width;
  return {{w * Eigen::Vector2d(-hl, -hw), w * Eigen::Vector2d(hl, -hw),
           w * Eigen::Vector2d(hl, hw), w * Eigen::Vector2d(-hl, hw)},
          label};
}

// A straight arrow pointing along +x of its frame: shaft then a triangular head, CCW.
MarkingPolygon Arrow(const SE2& world_from_arrow) {
  const double shaft = 1.6, sw = 0.09, head = 0.8, hw = 0.3;
  const std::vector<Eigen::Vector2d> local = {
      {0, -sw}, {shaft, -sw}, {shaft, -hw}, {shaft + head, 0}, {shaft, hw}, {shaft, sw}, {0, sw}};
  MarkingPolygon p;
  for (const auto& v : local) p.vertices.push_back(world_from_arrow * v);
  return p;
}

// Segment a-b against the box [-h, h] (box frame), slab test.
bool SegmentHitsBox(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& h) {
  double t0 = 0.0, t1 = 1.0;
  const Eigen::Vector2d d = b - a;
  for (int k = 0; k < 2; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (a[k] < -h[k] || a[k] > h[k]) return false;
      continue;
    }
    double ta = (-h[k] - a[k]) / d[k], tb = (h[k] - a[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

}  // namespace

ParkingLot MakeParkingLot(std::mt19937* rng, const LotOptions& o) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  ParkingLot lot;
  const double aisle_half_width = 3.25 + 0.3 * u01(*rng);
  const double slot_width = 2.4 + 0.3 * u01(*rng);
  const double slot_depth = 5.0 + 0.4 * u01(*rng);
  const double half_len = 0.5 * o.slots_per_row * slot_width;
  lot.aisle_half_length_m = half_len;
  for (int side : {-1, 1}) {
    const double x_shift = side > 0 ? 0.0 : 0.5 * slot_width * u01(*rng);
    const double y_mid = side * (aisle_half_width + 0.5 * slot_depth);
    for (int k = 0; k <= o.slots_per_row; ++k) {
      const double x = -half_len + x_shift + k * slot_width;
      lot.markings.push_back(Rect({x, y_mid}, M_PI / 2, slot_depth, o.stripe_width_m));
      if (k < o.slots_per_row && u01(*rng) < o.occupied_fraction) {
        const Eigen::Vector2d c(x + 0.5 * slot_width + 0.15 * (u01(*rng) - 0.5), y_mid);
        lot.occluders.push_back({SE2(c, M_PI / 2 + 0.05 * (u01(*rng) - 0.5)), {2.3, 0.92}});
      }
    }
    // Back line of the row.
    lot.markings.push_back(Rect({x_shift, side * (aisle_half_width + slot_depth)}, 0.0,
                                2.0 * half_len, o.stripe_width_m));
  }
  // Dashed centre line.
  for (double x = -half_len + 1.0; x + 2.0 < half_len; x += 5.0)
    lot.markings.push_back(Rect({x + 1.0, 0.0}, 0.0, 2.0, 0.12, Label::kYellowPaint));
  // Arrows in both lanes, pointing with the traffic.
  for (double x = -half_len + 6.0; x < half_len - 6.0; x += 12.0) {
    lot.markings.push_back(Arrow(SE2(x, -1.6, 0.0)));
    lot.markings.push_back(Arrow(SE2(x + 6.0, 1.6, M_PI)));
  }
  // Stop lines across the aisle near both ends.
  lot.markings.push_back(Rect({half_len - 2.0, 0.0}, M_PI / 2, 2.0 * aisle_half_width - 0.6, 0.3));
  lot.markings.push_back(Rect({-half_len + 2.0, 0.0}, M_PI / 2, 2.0 * aisle_half_width - 0.6, 0.3));
  return lot;
}

SyntheticFrames::SyntheticFrames(uint32_t seed, const LotOptions& lot, const FrameOptions& frame)
    : rng_(seed), frame_(frame) {
  lot_ = MakeParkingLot(&rng_, lot);
}

bool SyntheticFrames::Occluded(const Eigen::Vector2d& eye, const Eigen::Vector2d& p) const {
  for (const Occluder& o : lot_.occluders) {
    if ((o.world_from_box.translation() - eye).norm() > frame_.max_range_m + 3.0) continue;
    const SE2 box_from_world = o.world_from_box.inverse();
    if (SegmentHitsBox(box_from_world * eye, box_from_world * p, o.half_extent)) return true;
  }
  return false;
}

FrameFeatures SyntheticFrames::See(const SE2& world_from_body) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const FrameOptions& o = frame_;
  const SE2 body_from_world = world_from_body.inverse();
  const Eigen::Vector2d eye = world_from_body.translation();
  FrameFeatures f;
  struct Sample {
    double u;
    ContourPoint p;
  };
  std::vector<Sample> run;
  for (size_t m = 0; m < lot_.markings.size(); ++m) {
    const MarkingPolygon& poly = lot_.markings[m];
    const size_t nv = poly.vertices.size();
    for (size_t e = 0; e < nv; ++e) {
      const Eigen::Vector2d a = poly.vertices[e], b = poly.vertices[(e + 1) % nv];
      const double len = (b - a).norm();
      const Eigen::Vector2d dir = (b - a) / len;
      const Eigen::Vector2d normal(dir.y(), -dir.x());  // outward for CCW
      const double u_eye = std::clamp(dir.dot(eye - a), 0.0, len);
      if ((a + u_eye * dir - eye).norm() > o.max_range_m) continue;
      const Eigen::Vector2d normal_body = body_from_world.Rotate(normal);
      // Emits the current run as points (+ a fitted line when long enough).
      auto flush = [&]() {
        if (run.empty()) return;
        const double run_len = run.back().u - run.front().u;
        int32_t line_id = -1;
        if (run_len >= o.min_run_m && run.size() >= 6) {
          Eigen::Vector2d c = Eigen::Vector2d::Zero();
          for (const Sample& s : run) c += s.p.position;
          c /= static_cast<double>(run.size());
          Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
          for (const Sample& s : run) cov += (s.p.position - c) * (s.p.position - c).transpose();
          Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
          const Eigen::Vector2d d = es.eigenvectors().col(1);
          Eigen::Vector2d n(-d.y(), d.x());
          if (n.dot(normal_body) < 0) n = -n;
          double lo = 1e9, hi = -1e9, sq = 0.0, conf = 0.0;
          for (const Sample& s : run) {
            const double t = d.dot(s.p.position - c);
            lo = std::min(lo, t);
            hi = std::max(hi, t);
            sq += std::pow(n.dot(s.p.position - c), 2);
            conf += s.p.confidence;
          }
          LineFeature l;
          l.p0 = c + lo * d;
          l.p1 = c + hi * d;
          if ((l.p1 - l.p0).dot(body_from_world.Rotate(dir)) < 0) std::swap(l.p0, l.p1);
          l.normal = n;
          l.label = poly.label;
          l.contour_id = static_cast<int32_t>(m);
          l.confidence = static_cast<float>(conf / run.size());
          l.point_count = static_cast<int32_t>(run.size());
          l.fit_rms = static_cast<float>(std::sqrt(sq / run.size()));
          line_id = static_cast<int32_t>(f.lines.size());
          f.lines.push_back(l);
        }
        for (Sample& s : run) {
          s.p.line_id = line_id;
          f.points.push_back(s.p);
        }
        run.clear();
      };
      double last_u = -1e9;
      const double start = o.spacing_m * u01(rng_);
      for (double u = start; u < len; u += o.spacing_m) {
        const Eigen::Vector2d pw = a + u * dir;
        const double r = (pw - eye).norm();
        bool visible = r <= o.max_range_m;
        if (visible) {
          const Eigen::Vector2d pb = body_from_world * pw;
          visible = !(std::abs(pb.x()) < o.body_half_length_m &&
                      std::abs(pb.y()) < o.body_half_width_m) &&
                    u01(rng_) >= o.dropout && !Occluded(eye, pw);
        }
        if (!visible) continue;
        if (u - last_u > o.run_gap_m) flush();
        last_u = u;
        const double sigma = o.noise_near_m + o.noise_per_m * r;
        const Eigen::Vector2d noisy =
            pw + sigma * gauss(rng_) * normal + 0.3 * o.spacing_m * gauss(rng_) * dir;
        const double normal_noise = 0.05 * gauss(rng_);  // ~3 deg from a short window
        ContourPoint p;
        p.position = body_from_world * noisy;
        p.normal = body_from_world.Rotate(SE2(0, 0, normal_noise).Rotate(normal));
        p.contour_id = static_cast<int32_t>(m);
        // Confidence falls with range (the shape of eq. (4) over distance).
        p.confidence = static_cast<float>(std::clamp(1.0 / (1.0 + std::exp(0.9 * (r - 6.5))), 0.05, 1.0));
        run.push_back({u, p});
      }
      flush();
    }
  }
  return f;
}

FramePair SyntheticFrames::NextPair(const PairOptions& o) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double l = std::max(1.0, lot_.aisle_half_length_m - 8.0);
  const double heading = (u01(rng_) < 0.5 ? 0.0 : M_PI) + 0.08 * gauss(rng_);
  FramePair p;
  p.world_from_target = SE2(-l + 2.0 * l * u01(rng_), 1.2 * (2.0 * u01(rng_) - 1.0), heading);
  const double step = o.min_step_m + (o.max_step_m - o.min_step_m) * u01(rng_);
  const double turn = (u01(rng_) < 0.5 ? -1.0 : 1.0) *
                      (o.min_turn_rad + (o.max_turn_rad - o.min_turn_rad) * u01(rng_));
  p.target_from_source = SE2(step, 0.02 * gauss(rng_), turn);
  p.world_from_source = p.world_from_target * p.target_from_source;
  p.initial_target_from_source =
      p.target_from_source * SE2(o.initial_sigma_m * gauss(rng_), o.initial_sigma_m * gauss(rng_),
                                 o.initial_sigma_rad * gauss(rng_));
  p.target = See(p.world_from_target);
  p.source = See(p.world_from_source);
  return p;
}

}  // namespace lessmap::bench
