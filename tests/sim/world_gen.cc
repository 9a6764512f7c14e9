#include "tests/sim/world_gen.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace lessmap::sim {
namespace {

using Eigen::Vector2d;
using Polygon = std::vector<Vector2d>;

constexpr double kMargin = 1.5;          // unpainted border around the outer aisles, m
constexpr double kCentreZone = 4.5;      // aisle end kept free of centre line, m
constexpr double kEdgeInset = 0.25;      // outer edge line distance from the aisle edge, m
constexpr double kLaneFurniture = 0.8;   // stop lines / crosswalks start this far from edges
constexpr double kPillarSize = 0.6;      // square pillars, m
constexpr double kCarClearance = 0.05;   // car footprint to slot line, m

enum class SlotEnd { kOpen, kT, kU };

// A local frame: origin, unit axis `d` (along) and its left normal.
struct Frame {
  Vector2d o;
  Vector2d d;
  Vector2d At(double s, double t) const { return o + s * d + t * Vector2d(-d.y(), d.x()); }
};

Polygon Rect(const Frame& f, double s0, double s1, double t0, double t1) {
  return {f.At(s0, t0), f.At(s1, t0), f.At(s1, t1), f.At(s0, t1)};
}

class Builder {
 public:
  explicit Builder(uint64_t seed) : rng_(DeriveSeed(seed, 7)) {}
  double U(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng_); }
  bool Chance(double p) { return U(0.0, 1.0) < p; }
  std::mt19937_64& rng() { return rng_; }

  void Add(MarkingType type, Label colour, Polygon poly) {
    MakeCounterClockwise(&poly);
    Marking m;
    m.id = next_id_++;
    m.type = type;
    m.colour = colour;
    m.polygon = std::move(poly);
    world.markings.push_back(std::move(m));
  }
  World world;

 private:
  std::mt19937_64 rng_;
  int32_t next_id_ = 1;
};

// Transforms a polygon from an arrow/symbol frame (origin, heading) into W.
Polygon Place(const Polygon& local, const Vector2d& origin, double heading) {
  const Eigen::Rotation2Dd r(heading);
  Polygon out;
  for (const auto& p : local) out.push_back(origin + r * p);
  return out;
}

Polygon Mirror(Polygon p) {
  for (auto& v : p) v.y() = -v.y();
  std::reverse(p.begin(), p.end());
  return p;
}

struct Params {
  double slot_w, depth, aisle_h, aisle_v, line_w, lane_w, dash_len, dash_gap;
  Label slot_colour, lane_colour;
};

// One aisle segment between two junction edges: centre line, stop lines, crosswalks, arrows.
// Right-hand traffic: the lane on the right of `f.d` (t < 0) drives along +d.
void AddAisleSegment(Builder* b, const Params& prm, const Frame& f, double length,
                     double width, bool solid_centre) {
  const double hw = width / 2;
  if (length < 2 * kCentreZone + 1.0) return;
  const double shaft = std::clamp(prm.lane_w, 0.15, 0.2);
  // Centre line.
  const double c0 = kCentreZone, c1 = length - kCentreZone;
  if (solid_centre) {
    b->Add(MarkingType::kLaneSolid, prm.lane_colour,
           Rect(f, c0, c1, -prm.lane_w / 2, prm.lane_w / 2));
  } else {
    for (double s = c0; s + 0.5 < c1; s += prm.dash_len + prm.dash_gap)
      b->Add(MarkingType::kLaneDashed, prm.lane_colour,
             Rect(f, s, std::min(c1, s + prm.dash_len), -prm.lane_w / 2, prm.lane_w / 2));
  }
  // Ends: s = length for the right lane (approaching +d), s = 0 for the left lane.
  for (int end = 0; end < 2; ++end) {
    const bool far = end == 0;
    double furniture = 0.5;  // distance from the junction edge taken by crosswalk bars
    if (b->Chance(0.3)) {
      const double cl = 2.5, bar = 0.45;
      for (double t = -hw + kLaneFurniture; t + bar <= hw - kLaneFurniture; t += 2 * bar) {
        const double s0 = far ? length - 0.5 - cl : 0.5, s1 = s0 + cl;
        b->Add(MarkingType::kCrosswalk, Label::kWhitePaint, Rect(f, s0, s1, t, t + bar));
      }
      furniture = 0.5 + cl;
    }
    if (b->Chance(0.75)) {
      const double th = b->U(0.3, 0.45), gap = 0.8;
      const double s0 = far ? length - furniture - gap - th : furniture + gap;
      const double t0 = far ? -hw + kLaneFurniture : 0.15, t1 = far ? -0.15 : hw - kLaneFurniture;
      b->Add(MarkingType::kStopLine, Label::kWhitePaint, Rect(f, s0, s0 + th, t0, t1));
    }
  }
  // Arrows in both lanes, spaced along the aisle.
  const double step = b->U(12.0, 20.0);
  bool right_lane = b->Chance(0.5);
  for (double s = 7.0; s + 3.5 <= length - 7.0; s += step, right_lane = !right_lane) {
    const double r = b->U(0.0, 1.0);
    const ArrowShape shape = r < 0.35   ? ArrowShape::kStraight
                             : r < 0.5  ? ArrowShape::kLeft
                             : r < 0.65 ? ArrowShape::kRight
                             : r < 0.75 ? ArrowShape::kUTurn
                             : r < 0.87 ? ArrowShape::kStraightLeft
                                        : ArrowShape::kStraightRight;
    const double heading = std::atan2(f.d.y(), f.d.x());
    const Polygon local = ArrowPolygon(shape, shaft);
    if (right_lane)
      b->Add(MarkingType::kArrow, Label::kWhitePaint, Place(local, f.At(s, -width / 4), heading));
    else
      b->Add(MarkingType::kArrow, Label::kWhitePaint,
             Place(local, f.At(s + 3.0, width / 4), heading + M_PI));
  }
}

Polygon Diamond(double len, double wid) {
  return {{len / 2, 0}, {0, wid / 2}, {-len / 2, 0}, {0, -wid / 2}};
}
Polygon Cross(double arm, double th) {
  const double a = arm, t = th / 2;
  return {{t, -a}, {t, -t}, {a, -t}, {a, t}, {t, t}, {t, a},
          {-t, a}, {-t, t}, {-a, t}, {-a, -t}, {-t, -t}, {-t, -a}};
}

cv::Vec3b CarColour(Builder* b) {
  static const cv::Vec3b kPalette[] = {{235, 235, 235}, {30, 30, 30},    {160, 160, 160},
                                       {40, 40, 170},   {150, 80, 30},   {90, 110, 120},
                                       {30, 120, 200},  {60, 90, 40},    {200, 200, 190}};
  const int i = static_cast<int>(b->U(0, 9 - 1e-9));
  cv::Vec3b c = kPalette[i];
  for (int ch = 0; ch < 3; ++ch) c[ch] = cv::saturate_cast<uint8_t>(c[ch] + b->U(-12, 12));
  return c;
}

// One row of slots within [u0, u1) of a group. The row's frame: s along the row (east),
// t from the open (aisle) edge into the slot. `back_t` is where slot lines stop.
void AddSlotRowGroup(Builder* b, const Params& prm, const Frame& row, double u0, int nslots,
                     SlotEnd style, double back_t, double car_density) {
  const double w = style == SlotEnd::kU ? std::min(prm.line_w, 0.15) : prm.line_w;
  const double u_gap = 0.2;  // between the two legs of a U
  const double sep_half = style == SlotEnd::kU ? u_gap / 2 + w : w / 2;
  const double tbar = b->U(0.5, 0.8);
  for (int k = 0; k <= nslots; ++k) {
    const double x = u0 + k * prm.slot_w;
    switch (style) {
      case SlotEnd::kOpen:
        b->Add(MarkingType::kSlotLine, prm.slot_colour, Rect(row, x - w / 2, x + w / 2, 0, back_t));
        break;
      case SlotEnd::kT:
        b->Add(MarkingType::kSlotLine, prm.slot_colour,
               {row.At(x - tbar / 2, 0), row.At(x + tbar / 2, 0), row.At(x + tbar / 2, w),
                row.At(x + w / 2, w), row.At(x + w / 2, back_t), row.At(x - w / 2, back_t),
                row.At(x - w / 2, w), row.At(x - tbar / 2, w)});
        break;
      case SlotEnd::kU: {
        const double xl = x - sep_half, xr = x + sep_half;
        b->Add(MarkingType::kSlotLine, prm.slot_colour,
               {row.At(xl, 0), row.At(xr, 0), row.At(xr, back_t), row.At(xr - w, back_t),
                row.At(xr - w, w), row.At(xl + w, w), row.At(xl + w, back_t), row.At(xl, back_t)});
        break;
      }
    }
  }
  // Contents of each slot: a parked car, sometimes a symbol, else empty ground.
  const double t_min = (style == SlotEnd::kOpen ? 0.0 : w) + 0.1;
  const double t_max = back_t - kCarClearance;
  for (int k = 0; k < nslots; ++k) {
    const double x_lo = u0 + k * prm.slot_w + sep_half + kCarClearance;
    const double x_hi = u0 + (k + 1) * prm.slot_w - sep_half - kCarClearance;
    const double draw_car = b->U(0, 1);
    Occluder car;
    car.kind = Occluder::Kind::kCar;
    car.half_extent = Vector2d(b->U(2.15, 2.35), b->U(0.87, 0.93));
    car.height = b->U(1.4, 1.75);
    car.colour_bgr = CarColour(b);
    const double yaw_dev = b->U(-0.035, 0.035), shift = b->U(-1, 1), pull = b->U(0, 0.3);
    const bool nose_in = b->Chance(0.6);
    const double symbol_draw = b->U(0, 1);
    if (draw_car < car_density) {
      // Rotated footprint's half sizes across (hu) and along (hv) the slot.
      const double c = std::cos(yaw_dev), s = std::abs(std::sin(yaw_dev));
      const double hu = car.half_extent.y() * c + car.half_extent.x() * s;
      const double hv = car.half_extent.x() * c + car.half_extent.y() * s;
      const double slack_u = (x_hi - x_lo) / 2 - hu;
      if (slack_u < 0 || 2 * hv > t_max - t_min) continue;  // does not fit: leave it empty
      const double uc = 0.5 * (x_lo + x_hi) + shift * slack_u;
      const double vc = std::max(t_min + hv, t_max - hv - pull);
      car.center = row.At(uc, vc);
      const Vector2d into = row.At(0, 1) - row.At(0, 0);  // into the slot
      const double base = std::atan2(into.y(), into.x()) + (nose_in ? 0.0 : M_PI);
      car.yaw = base + yaw_dev;
      b->world.occluders.push_back(car);
    } else if (symbol_draw < 0.06) {
      const Vector2d centre = row.At(0.5 * (x_lo + x_hi), 0.5 * (t_min + t_max));
      const Vector2d into = row.At(0, 1) - row.At(0, 0);
      const double heading = std::atan2(into.y(), into.x());
      b->Add(MarkingType::kSymbol, prm.slot_colour,
             Place(symbol_draw < 0.03 ? Diamond(1.2, 0.7) : Cross(0.45, 0.15), centre, heading));
    }
  }
}

}  // namespace

std::vector<Eigen::Vector2d> ArrowPolygon(ArrowShape shape, double sw) {
  const double hw = 0.5, hl = 0.45, L = 3.0, Ls = L - 0.6;
  const double h = sw / 2;
  switch (shape) {
    case ArrowShape::kStraight:
      return {{0, -h}, {Ls, -h}, {Ls, -hw / 2}, {L, 0}, {Ls, hw / 2}, {Ls, h}, {0, h}};
    case ArrowShape::kLeft: {
      const double Lb = 1.8, Lr = 0.55;
      return {{0, -h},           {Lb + h, -h}, {Lb + h, Lr}, {Lb + hw / 2, Lr}, {Lb, Lr + hl},
              {Lb - hw / 2, Lr}, {Lb - h, Lr}, {Lb - h, h},  {0, h}};
    }
    case ArrowShape::kRight: return Mirror(ArrowPolygon(ArrowShape::kLeft, sw));
    case ArrowShape::kStraightLeft: {
      const double Lb = 1.2, Lr = 0.55;
      return {{0, -h},      {Ls, -h},          {Ls, -hw / 2}, {L, 0},
              {Ls, hw / 2}, {Ls, h},           {Lb + h, h},   {Lb + h, Lr},
              {Lb + hw / 2, Lr}, {Lb, Lr + hl}, {Lb - hw / 2, Lr}, {Lb - h, Lr},
              {Lb - h, h},  {0, h}};
    }
    case ArrowShape::kStraightRight: return Mirror(ArrowPolygon(ArrowShape::kStraightLeft, sw));
    case ArrowShape::kUTurn: {
      const double Lu = 2.2, r = 0.35, back = 0.9;
      std::vector<Eigen::Vector2d> p = {{0, -h}, {Lu, -h}};
      constexpr int kArc = 10;
      for (int k = 1; k < kArc; ++k) {
        const double a = -M_PI / 2 + M_PI * k / kArc;
        p.emplace_back(Lu + (r + h) * std::cos(a), r + (r + h) * std::sin(a));
      }
      p.insert(p.end(), {{Lu, 2 * r + h},
                         {Lu - back, 2 * r + h},
                         {Lu - back, 2 * r + hw / 2},
                         {Lu - back - hl, 2 * r},
                         {Lu - back, 2 * r - hw / 2},
                         {Lu - back, 2 * r - h},
                         {Lu, 2 * r - h}});
      for (int k = kArc - 1; k >= 1; --k) {
        const double a = -M_PI / 2 + M_PI * k / kArc;
        p.emplace_back(Lu + (r - h) * std::cos(a), r + (r - h) * std::sin(a));
      }
      p.insert(p.end(), {{Lu, h}, {0, h}});
      return p;
    }
  }
  return {};
}

absl::StatusOr<World> GenerateWorld(const WorldOptions& opt) {
  if (opt.slot_rows < 1 || opt.slot_rows > 60)
    return absl::InvalidArgumentError(
        absl::StrCat("slot_rows must be in [1, 60], got ", opt.slot_rows));
  if (opt.slots_per_row < 1 || opt.slots_per_row > 400)
    return absl::InvalidArgumentError(
        absl::StrCat("slots_per_row must be in [1, 400], got ", opt.slots_per_row));
  if (!(opt.car_density >= 0.0 && opt.car_density <= 1.0))
    return absl::InvalidArgumentError(
        absl::StrCat("car_density must be in [0, 1], got ", opt.car_density));
  if (opt.slots_per_block < 1)
    return absl::InvalidArgumentError("slots_per_block must be at least 1");

  Builder b(opt.seed);
  World& w = b.world;
  w.indoor = opt.indoor;
  w.name = absl::StrCat(opt.indoor ? "indoor" : "outdoor", "-seed-", opt.seed);
  w.raster_mpp = opt.raster_mpp;
  w.stain_density_per_100m2 = opt.stain_density_per_100m2;

  Params prm;
  prm.slot_w = b.U(2.5, 2.7);
  prm.depth = b.U(5.0, 5.5);
  prm.aisle_h = b.U(6.0, 7.0);
  prm.aisle_v = b.U(6.0, 7.0);
  prm.line_w = b.U(0.10, 0.20);
  prm.lane_w = b.U(0.10, 0.20);
  prm.dash_len = b.U(2.0, 3.0);
  prm.dash_gap = b.U(2.0, 3.0);
  prm.slot_colour = b.Chance(opt.indoor ? 0.5 : 0.2) ? Label::kYellowPaint : Label::kWhitePaint;
  prm.lane_colour = b.Chance(0.6) ? Label::kYellowPaint : Label::kWhitePaint;

  // Slot end style per row, mixed by seed.
  const int npairs = (opt.slot_rows + 1) / 2;
  std::vector<SlotEnd> styles;
  for (int r = 0; r < opt.slot_rows; ++r) {
    const double x = b.U(0, 1);
    styles.push_back(x < 0.4 ? SlotEnd::kOpen : x < 0.75 ? SlotEnd::kT : SlotEnd::kU);
  }
  // Indoor slot groups of three with a pillar gap between groups; the gap fits the widest
  // slot line (a U) on both sides of the pillar.
  const int group = opt.indoor ? 3 : 1 << 30;
  const double pillar_gap = kPillarSize + 2 * (0.1 + 0.15 + 0.15);

  // X layout: vertical aisle, block, vertical aisle, ..., vertical aisle.
  const int nblocks = (opt.slots_per_row + opt.slots_per_block - 1) / opt.slots_per_block;
  std::vector<int> block_slots(nblocks, opt.slots_per_row / nblocks);
  for (int i = 0; i < opt.slots_per_row % nblocks; ++i) ++block_slots[i];
  std::vector<double> xv;             // vertical aisle centres
  std::vector<double> bx0, bx1;       // block extents
  double x = kMargin;
  for (int v = 0; v <= nblocks; ++v) {
    xv.push_back(x + prm.aisle_v / 2);
    x += prm.aisle_v;
    if (v == nblocks) break;
    const int n = block_slots[v];
    const int ngroups = (n + std::min(group, n) - 1) / std::min(group, n);
    bx0.push_back(x);
    x += n * prm.slot_w + (ngroups - 1) * pillar_gap;
    bx1.push_back(x);
  }
  const double width = x + kMargin;
  // Y layout: horizontal aisle, row pair, ..., horizontal aisle.
  std::vector<double> yh, py0;
  double y = kMargin;
  for (int h = 0; h <= npairs; ++h) {
    yh.push_back(y + prm.aisle_h / 2);
    y += prm.aisle_h;
    if (h == npairs) break;
    py0.push_back(y);
    const int rows_in_pair = (2 * h + 1 < opt.slot_rows) ? 2 : 1;
    y += rows_in_pair * prm.depth;
  }
  const double height = y + kMargin;
  w.bounds = Eigen::AlignedBox2d(Vector2d(0, 0), Vector2d(width, height));

  // Aisle network: every segment between adjacent junctions.
  for (size_t h = 0; h < yh.size(); ++h)
    for (size_t v = 0; v + 1 < xv.size(); ++v)
      w.aisles.push_back({Vector2d(xv[v], yh[h]), Vector2d(xv[v + 1], yh[h])});
  for (size_t v = 0; v < xv.size(); ++v)
    for (size_t h = 0; h + 1 < yh.size(); ++h)
      w.aisles.push_back({Vector2d(xv[v], yh[h]), Vector2d(xv[v], yh[h + 1])});

  // Slot rows.
  for (int p = 0; p < npairs; ++p) {
    const bool two = 2 * p + 1 < opt.slot_rows;
    const double y0 = py0[p], ymid = y0 + prm.depth;
    const double back_w = prm.line_w;
    for (int bl = 0; bl < nblocks; ++bl) {
      const int n = block_slots[bl];
      const int gsize = std::min(group, n);
      double u = bx0[bl];
      for (int first = 0; first < n; first += gsize) {
        const int ng = std::min(gsize, n - first);
        const double g0 = u, g1 = u + ng * prm.slot_w;
        // Lower row faces the aisle to the south (t grows north); the upper row faces north.
        const Frame lower{Vector2d(0, y0), Vector2d(1, 0)};
        const double lower_back = two ? prm.depth - back_w / 2 : prm.depth - back_w;
        AddSlotRowGroup(&b, prm, lower, g0, ng, styles[2 * p], lower_back, opt.car_density);
        if (two) {
          // Upper row: s runs west (d = -x) so the left normal points south, into the
          // slots; its groups therefore start at s = -g1.
          const Frame upper{Vector2d(0, y0 + 2 * prm.depth), Vector2d(-1, 0)};
          AddSlotRowGroup(&b, prm, upper, -g1, ng, styles[2 * p + 1], prm.depth - back_w / 2,
                          opt.car_density);
        }
        // Back line of this group, widened to cover the outermost slot lines (U legs).
        const double ext = 0.1 + 0.15;
        const double by0 = two ? ymid - back_w / 2 : ymid - back_w;
        b.Add(MarkingType::kSlotLine, prm.slot_colour,
              Rect(Frame{Vector2d(0, 0), Vector2d(1, 0)}, g0 - ext, g1 + ext, by0, by0 + back_w));
        u = g1;
        if (first + gsize < n) {
          Occluder pillar;
          pillar.kind = Occluder::Kind::kPillar;
          pillar.center = Vector2d(u + pillar_gap / 2, two ? ymid : ymid - kPillarSize / 2);
          pillar.half_extent = Vector2d(kPillarSize / 2, kPillarSize / 2);
          pillar.height = 3.0;
          pillar.colour_bgr = cv::Vec3b(175, 180, 182);
          w.occluders.push_back(pillar);
          u += pillar_gap;
        }
      }
    }
  }

  // Aisle markings. Outer (ring) aisles get solid centre lines, inner ones dashed.
  for (size_t h = 0; h < yh.size(); ++h) {
    const bool outer = h == 0 || h + 1 == yh.size();
    for (int bl = 0; bl < nblocks; ++bl)
      AddAisleSegment(&b, prm, Frame{Vector2d(bx0[bl], yh[h]), Vector2d(1, 0)},
                      bx1[bl] - bx0[bl], prm.aisle_h, outer);
  }
  for (size_t v = 0; v < xv.size(); ++v) {
    const bool outer = v == 0 || v + 1 == xv.size();
    for (size_t h = 0; h + 1 < yh.size(); ++h) {
      const double s0 = yh[h] + prm.aisle_h / 2, s1 = yh[h + 1] - prm.aisle_h / 2;
      AddAisleSegment(&b, prm, Frame{Vector2d(xv[v], s0), Vector2d(0, 1)}, s1 - s0,
                      prm.aisle_v, outer);
    }
  }
  // Edge lines along the outside of the ring.
  {
    const double lw = prm.lane_w;
    const double xo0 = kMargin + kEdgeInset, xo1 = width - kMargin - kEdgeInset;
    const double yo0 = kMargin + kEdgeInset, yo1 = height - kMargin - kEdgeInset;
    const Frame world_frame{Vector2d(0, 0), Vector2d(1, 0)};
    b.Add(MarkingType::kLaneSolid, Label::kWhitePaint, Rect(world_frame, xo0, xo1, yo0, yo0 + lw));
    b.Add(MarkingType::kLaneSolid, Label::kWhitePaint, Rect(world_frame, xo0, xo1, yo1 - lw, yo1));
    for (double xe : {xo0, xo1 - lw})
      b.Add(MarkingType::kLaneSolid, Label::kWhitePaint,
            Rect(world_frame, xe, xe + lw, yo0 + lw + 0.3, yo1 - lw - 0.3));
  }

  if (opt.rasterize) RETURN_IF_ERROR(RasterizeWorld(&w, opt.seed));
  return std::move(b.world);
}

}  // namespace lessmap::sim
