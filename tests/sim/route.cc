#include "tests/sim/route.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace lessmap::sim {
namespace {

using Eigen::Vector2d;
using Polyline = std::vector<Vector2d>;

constexpr double kNodeMergeM = 1.0;       // aisle endpoints closer than this are one junction
constexpr double kCornerRadiusM = 5.5;    // fillet radius at junction turns
constexpr double kPathStepM = 0.1;        // dense path sampling
constexpr double kLatAccelMax = 1.0;      // m/s^2, comfortable in a car park
constexpr double kDecelPlan = 0.8;        // anticipatory braking for curves, m/s^2
constexpr double kStopDecel = 1.0;        // braking into a stop, m/s^2
constexpr double kAccelMax = 0.8;
constexpr double kBrakeMax = 1.8;
constexpr double kJerkMax = 2.0;          // m/s^3, keeps pitch excitation realistic
constexpr double kLoopMinTravelM = 50.0;  // a revisit counts after this much driving
constexpr double kLoopRadiusM = 1.0;
constexpr double kLoopRequiredM = 250.0;
constexpr int kMaxAttempts = 24;

struct DensePath {
  std::vector<Vector2d> p;
  std::vector<double> s, kappa;
  double length() const { return s.empty() ? 0.0 : s.back(); }
  // Point at arc length `q` (clamped), linear between samples.
  Vector2d At(double q) const {
    if (q <= 0) return p.front();
    if (q >= length()) return p.back();
    const size_t i = std::min(p.size() - 2, static_cast<size_t>(q / kPathStepM));
    size_t j = i;
    while (j + 1 < s.size() && s[j + 1] < q) ++j;
    while (j > 0 && s[j] > q) --j;
    const double u = (q - s[j]) / std::max(1e-9, s[j + 1] - s[j]);
    return (1 - u) * p[j] + u * p[j + 1];
  }
};

// Rounds the corners of a polyline with circular arcs and samples it every kPathStepM.
DensePath SmoothAndSample(const Polyline& in) {
  Polyline pts;
  for (const auto& q : in)
    if (pts.empty() || (q - pts.back()).norm() > 1e-3) pts.push_back(q);
  DensePath out;
  auto push = [&](const Vector2d& q, double kappa) {
    if (!out.p.empty()) {
      const double d = (q - out.p.back()).norm();
      if (d < 1e-6) return;
      out.s.push_back(out.s.back() + d);
    } else {
      out.s.push_back(0.0);
    }
    out.p.push_back(q);
    out.kappa.push_back(kappa);
  };
  auto line = [&](const Vector2d& a, const Vector2d& b) {
    const double len = (b - a).norm();
    const int n = std::max(1, static_cast<int>(std::ceil(len / kPathStepM)));
    for (int k = 0; k <= n; ++k) push(a + (b - a) * (static_cast<double>(k) / n), 0.0);
  };
  if (pts.size() < 2) {
    if (!pts.empty()) push(pts[0], 0.0);
    return out;
  }
  Vector2d cur = pts[0];
  for (size_t i = 1; i + 1 < pts.size(); ++i) {
    const Vector2d din = (pts[i] - pts[i - 1]).normalized();
    const Vector2d dout = (pts[i + 1] - pts[i]).normalized();
    const double turn = std::atan2(din.x() * dout.y() - din.y() * dout.x(), din.dot(dout));
    const double half = std::abs(turn) / 2;
    if (std::abs(turn) < 0.01 || std::abs(turn) > M_PI - 0.05) {
      line(cur, pts[i]);
      cur = pts[i];
      continue;
    }
    const double lin = (pts[i] - cur).norm(), lout = (pts[i + 1] - pts[i]).norm();
    const double t = std::min({kCornerRadiusM * std::tan(half), 0.45 * lin, 0.45 * lout});
    const double r = t / std::tan(half);
    const Vector2d a = pts[i] - t * din, b = pts[i] + t * dout;
    line(cur, a);
    const double sign = turn > 0 ? 1.0 : -1.0;
    const Vector2d nrm(-din.y() * sign, din.x() * sign);
    const Vector2d c = a + r * nrm;
    const int n = std::max(2, static_cast<int>(std::ceil(r * std::abs(turn) / kPathStepM)));
    const double a0 = std::atan2(a.y() - c.y(), a.x() - c.x());
    for (int k = 1; k <= n; ++k) {
      const double ang = a0 + sign * std::abs(turn) * k / n;
      push(c + r * Vector2d(std::cos(ang), std::sin(ang)), sign / r);
    }
    cur = b;
  }
  line(cur, pts.back());
  return out;
}

// The aisle network as a graph of junctions and the polylines between them.
struct Graph {
  struct Edge {
    int a, b;
    Polyline pts;  // from a to b
    bool alive = true;
  };
  std::vector<Vector2d> nodes;
  std::vector<Edge> edges;
  std::vector<std::vector<int>> incident;

  int Node(const Vector2d& p) {
    for (size_t i = 0; i < nodes.size(); ++i)
      if ((nodes[i] - p).norm() < kNodeMergeM) return static_cast<int>(i);
    nodes.push_back(p);
    incident.emplace_back();
    return static_cast<int>(nodes.size() - 1);
  }
  int Other(int e, int n) const { return edges[e].a == n ? edges[e].b : edges[e].a; }
  // Points of edge e leaving node n.
  Polyline From(int e, int n) const {
    Polyline p = edges[e].pts;
    if (edges[e].a != n) std::reverse(p.begin(), p.end());
    return p;
  }
  int Degree(int n) const {
    int d = 0;
    for (int e : incident[n]) d += edges[e].alive;
    return d;
  }
  // Drops dead-end branches: a car cannot U-turn in an aisle, so only the cyclic core is
  // drivable without reversing.
  void PruneDeadEnds() {
    bool changed = true;
    while (changed) {
      changed = false;
      for (size_t n = 0; n < nodes.size(); ++n)
        if (Degree(static_cast<int>(n)) == 1)
          for (int e : incident[n])
            if (edges[e].alive) edges[e].alive = false, changed = true;
    }
  }
};

Graph BuildGraph(const std::vector<Polyline>& input) {
  // A closed polyline (a ring road) would be an edge from a node to itself: split it in two.
  std::vector<Polyline> aisles;
  for (const auto& a : input) {
    if (a.size() >= 3 && (a.front() - a.back()).norm() < kNodeMergeM) {
      const size_t mid = a.size() / 2;
      aisles.emplace_back(a.begin(), a.begin() + mid + 1);
      aisles.emplace_back(a.begin() + mid, a.end());
    } else {
      aisles.push_back(a);
    }
  }
  Graph g;
  for (const auto& a : aisles) {
    if (a.size() < 2) continue;
    double len = 0;
    for (size_t i = 1; i < a.size(); ++i) len += (a[i] - a[i - 1]).norm();
    if (len < kNodeMergeM) continue;
    Graph::Edge e{g.Node(a.front()), g.Node(a.back()), a};
    if (e.a == e.b) continue;
    e.pts.front() = g.nodes[e.a];
    e.pts.back() = g.nodes[e.b];
    g.edges.push_back(e);
    g.incident[e.a].push_back(static_cast<int>(g.edges.size() - 1));
    g.incident[e.b].push_back(static_cast<int>(g.edges.size() - 1));
  }
  return g;
}

// A seeded walk through the graph: no U-turns, a preferred turning direction that makes the
// route circle blocks (loops), with random deviations so routes differ.
Polyline RandomWalk(const Graph& g, double length, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::vector<int> alive;
  for (size_t e = 0; e < g.edges.size(); ++e)
    if (g.edges[e].alive) alive.push_back(static_cast<int>(e));
  int e = alive[static_cast<size_t>(u01(rng) * alive.size()) % alive.size()];
  int n = u01(rng) < 0.5 ? g.edges[e].a : g.edges[e].b;
  double prefer = u01(rng) < 0.5 ? 1.0 : -1.0;
  Polyline path = g.From(e, n);
  n = g.Other(e, n);
  double total = 0;
  for (size_t i = 1; i < path.size(); ++i) total += (path[i] - path[i - 1]).norm();
  while (total < length) {
    const Vector2d din = (path.back() - path[path.size() - 2]).normalized();
    std::vector<std::pair<int, double>> cand;  // edge, turn angle (+ left)
    for (int c : g.incident[n]) {
      if (!g.edges[c].alive || c == e) continue;
      const Polyline p = g.From(c, n);
      const Vector2d dout = (p[1] - p[0]).normalized();
      cand.emplace_back(c, std::atan2(din.x() * dout.y() - din.y() * dout.x(), din.dot(dout)));
    }
    if (cand.empty()) break;  // cannot happen after pruning; defensive
    if (u01(rng) < 0.15) prefer = -prefer;
    int pick;
    if (u01(rng) < 0.6) {
      pick = 0;
      for (size_t k = 1; k < cand.size(); ++k)
        if (prefer * cand[k].second > prefer * cand[pick].second) pick = static_cast<int>(k);
    } else {
      pick = static_cast<int>(u01(rng) * cand.size()) % static_cast<int>(cand.size());
    }
    e = cand[pick].first;
    const Polyline p = g.From(e, n);
    for (size_t i = 1; i < p.size(); ++i) {
      total += (p[i] - p[i - 1]).norm();
      path.push_back(p[i]);
    }
    n = g.Other(e, n);
  }
  return path;
}

bool HasRevisit(const DensePath& path, double from_s, double to_s) {
  std::vector<Vector2d> pts;
  std::vector<double> ss;
  for (double q = from_s; q <= to_s; q += 1.0) {
    pts.push_back(path.At(q));
    ss.push_back(q);
  }
  for (size_t j = 0; j < pts.size(); ++j)
    for (size_t i = 0; i < j; ++i) {
      if (ss[j] - ss[i] < kLoopMinTravelM) break;
      if ((pts[j] - pts[i]).norm() < kLoopRadiusM) return true;
    }
  return false;
}

// Returns the first planar pose whose body outline meets an occluder, if any.
bool HitsOccluder(const World& w, const std::vector<VehicleState>& states, double wheelbase,
                  Vector2d* where) {
  std::vector<std::vector<Vector2d>> fps;
  std::vector<std::pair<Vector2d, double>> circles;
  for (const auto& o : w.occluders) {
    fps.push_back(OccluderFootprint(o));
    circles.emplace_back(o.center, o.half_extent.norm());
  }
  if (fps.empty()) return false;
  const double body_r = std::hypot(wheelbase + kBodyFrontOverhangM, kBodyHalfWidthM);
  Vector2d last(1e18, 1e18);
  for (const auto& st : states) {
    const SE2 pose = SE2::FromIsometry3(st.world_from_body);
    if ((pose.translation() - last).norm() < 0.25) continue;
    last = pose.translation();
    const auto body = BodyFootprint(pose, wheelbase);
    for (size_t k = 0; k < fps.size(); ++k) {
      if ((circles[k].first - pose.translation()).norm() > circles[k].second + body_r) continue;
      if (PolygonsIntersect(body, fps[k])) {
        *where = pose.translation();
        return true;
      }
    }
  }
  return false;
}

struct Stop {
  double s;
  double dwell_s;
};

// Simulates the bicycle model along `path` from arc length s0 and fills planar states.
struct Planar {
  std::vector<double> t, x, y, yaw, v, a, steer, yaw_rate;
  std::vector<std::pair<int64_t, int64_t>> stops_ns;
};

absl::StatusOr<Planar> Drive(const DensePath& path, double s0, double drive_length,
                             bool stop_at_end, const RouteOptions& o, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double dt = 1.0 / kInternalRateHz;
  const double L = o.wheelbase_m;
  // Cruise speed: a seeded base with slow variations along the path, within [min, max].
  const double base = std::clamp(2.0 + u01(rng), o.min_speed_mps, o.max_speed_mps);
  const double l1 = 60 + 60 * u01(rng), l2 = 20 + 20 * u01(rng);
  const double p1 = 2 * M_PI * u01(rng), p2 = 2 * M_PI * u01(rng);
  const size_t n = path.p.size();
  std::vector<double> vprof(n);
  for (size_t i = 0; i < n; ++i) {
    const double q = path.s[i];
    double v = base * (1 + 0.2 * std::sin(2 * M_PI * q / l1 + p1) +
                       0.1 * std::sin(2 * M_PI * q / l2 + p2));
    // Look at the curvature over the next car length so the speed drops before the turn.
    double k = 0;
    for (size_t j = i; j < n && path.s[j] < q + 3.0; ++j) k = std::max(k, std::abs(path.kappa[j]));
    if (k > 1e-6) v = std::min(v, std::sqrt(kLatAccelMax / k));
    vprof[i] = std::clamp(v, o.min_speed_mps, o.max_speed_mps);
  }
  for (size_t i = n - 1; i-- > 0;) {
    const double ds = path.s[i + 1] - path.s[i];
    vprof[i] = std::min(vprof[i], std::sqrt(vprof[i + 1] * vprof[i + 1] + 2 * kDecelPlan * ds));
  }
  // Stop-and-go events along the drive (at least one on routes over 150 m).
  std::vector<Stop> stops;
  {
    double q = s0 + 40 + u01(rng) * std::min(100.0, o.mean_stop_spacing_m);
    while (q < s0 + drive_length - 15) {
      stops.push_back({q, 1.0 + 2.0 * u01(rng)});
      q += o.mean_stop_spacing_m * (0.5 + u01(rng));
    }
    if (stops.empty() && drive_length > 150) stops.push_back({s0 + drive_length / 2, 2.0});
    if (stop_at_end) stops.push_back({std::min(path.length() - 1.0, s0 + drive_length), 0.0});
  }

  Planar out;
  // Start on the path, facing along it, at rest.
  const Vector2d p0 = path.At(s0), p1v = path.At(s0 + 0.5);
  double x = p0.x(), y = p0.y(), yaw = std::atan2(p1v.y() - p0.y(), p1v.x() - p0.x());
  double v = 0, a = 0, delta = 0, odo = 0, t = 0;
  size_t proj = std::min(n - 1, static_cast<size_t>(s0 / kPathStepM));
  size_t next_stop = 0;
  enum class Mode { kDrive, kStopping, kDwell } mode = Mode::kDrive;
  double dwell_left = 0;
  int64_t stop_begin = 0;
  bool in_slow = true;  // starts from standstill
  bool final_stop = false;
  const int64_t max_steps = static_cast<int64_t>(4 * 3600 * kInternalRateHz);
  for (int64_t step = 0;; ++step) {
    if (step > max_steps)
      return absl::InternalError("route simulation did not finish in 4 hours of driving");
    // Project onto the path (searching forward only: the path may cross itself).
    while (proj + 1 < n && (path.p[proj + 1] - Vector2d(x, y)).squaredNorm() <
                               (path.p[proj] - Vector2d(x, y)).squaredNorm())
      ++proj;
    for (size_t k = proj + 1; k < std::min(n, proj + 20); ++k)
      if ((path.p[k] - Vector2d(x, y)).squaredNorm() <
          (path.p[proj] - Vector2d(x, y)).squaredNorm())
        proj = k;
    const double sp = path.s[proj];
    // Pure pursuit.
    const double ld = std::clamp(2.0 + 0.6 * v, 2.5, 5.0);
    const Vector2d target = path.At(sp + ld);
    const Vector2d rel = Eigen::Rotation2Dd(-yaw) * (target - Vector2d(x, y));
    const double alpha = std::atan2(rel.y(), rel.x());
    double delta_cmd = std::atan2(2 * L * std::sin(alpha), ld);
    delta_cmd = std::clamp(delta_cmd, -kMaxSteeringRad, kMaxSteeringRad);
    delta += std::clamp(delta_cmd - delta, -kMaxSteeringRateRadps * dt, kMaxSteeringRateRadps * dt);
    // Longitudinal control.
    double a_des = 0;
    const double vp = vprof[std::min(n - 1, proj + static_cast<size_t>(v * 0.5 / kPathStepM))];
    double v_target = vp;
    if (mode == Mode::kDrive && next_stop < stops.size()) {
      const double d = stops[next_stop].s - sp;
      const double v_stop = std::sqrt(2 * kStopDecel * std::max(0.0, d));
      if (v_stop < vp && !in_slow) {
        in_slow = true;
        stop_begin = static_cast<int64_t>(std::llround(t * 1e9));
      }
      v_target = std::min(v_target, v_stop);
      if (d < 0.3 || (d < 1.5 && v < 0.25)) mode = Mode::kStopping;
    }
    if (mode == Mode::kDrive) {
      a_des = std::clamp(1.5 * (v_target - v), -kBrakeMax, kAccelMax);
    } else if (mode == Mode::kStopping) {
      a_des = -std::clamp(v * v / 0.6 + 0.3, 0.3, kBrakeMax);
    } else {
      a_des = 0;
    }
    a += std::clamp(a_des - a, -kJerkMax * dt, kJerkMax * dt);
    v += a * dt;
    if (mode == Mode::kStopping && v <= 0.0) {
      v = 0, a = 0;  // the car rocks on its springs as it halts (see the pitch model)
      mode = Mode::kDwell;
      dwell_left = stops[next_stop].dwell_s;
      if (stops[next_stop].dwell_s == 0.0) final_stop = true;
    }
    v = std::max(0.0, v);
    if (mode == Mode::kDwell) {
      v = 0, a = 0;
      dwell_left -= dt;
      if (dwell_left <= 0) {
        mode = Mode::kDrive;
        ++next_stop;
      }
    }
    if (in_slow && mode == Mode::kDrive && v >= o.min_speed_mps &&
        (next_stop >= stops.size() ||
         std::sqrt(2 * kStopDecel * std::max(0.0, stops[next_stop].s - sp)) >= vp)) {
      in_slow = false;
      out.stops_ns.emplace_back(stop_begin, static_cast<int64_t>(std::llround(t * 1e9)));
    }
    const double w = v * std::tan(delta) / L;
    out.t.push_back(t);
    out.x.push_back(x);
    out.y.push_back(y);
    out.yaw.push_back(yaw);
    out.v.push_back(v);
    out.a.push_back(mode == Mode::kDwell ? 0.0 : a);
    out.steer.push_back(delta);
    out.yaw_rate.push_back(w);
    if (final_stop || (!stop_at_end && odo >= drive_length)) break;
    if (proj + 2 >= n) break;  // ran out of path
    const double yaw_mid = yaw + 0.5 * w * dt;
    x += v * std::cos(yaw_mid) * dt;
    y += v * std::sin(yaw_mid) * dt;
    yaw += w * dt;
    odo += v * dt;
    t += dt;
  }
  if (in_slow) out.stops_ns.emplace_back(stop_begin, static_cast<int64_t>(std::llround(t * 1e9)));
  return out;
}

// Damped body oscillations driven by longitudinal and lateral acceleration plus bumps.
struct Wobble {
  std::vector<double> pitch, pitch_rate, roll, roll_rate, z, z_rate, z_acc;
};

Wobble SimulateWobble(const Planar& pl, const RouteOptions& o, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double dt = 1.0 / kInternalRateHz;
  const double pitch_amp = o.wobble_pitch_deg * M_PI / 180, roll_amp = o.wobble_roll_deg * M_PI / 180;
  const double wp = 2 * M_PI * 1.6, wr = 2 * M_PI * 1.3, wz = 2 * M_PI * 1.8, zeta = 0.3;
  // Static gains: pitch_amp at 1.2 m/s^2 of braking, roll_amp at 1.0 m/s^2 lateral.
  const double kp = pitch_amp / 1.2, kr = roll_amp / 1.0;
  const double z_amp = 0.004;
  Wobble w;
  double th = 0, thd = 0, ph = 0, phd = 0, z = 0, zd = 0;
  const size_t n = pl.t.size();
  for (size_t i = 0; i < n; ++i) {
    // Bumps (expansion joints, drains, potholes): more often the faster the car rolls.
    if (u01(rng) < 0.35 * pl.v[i] * dt) {
      const double s = 0.3 + 0.7 * u01(rng);
      const double sgn = u01(rng) < 0.5 ? -1 : 1;
      thd += sgn * s * pitch_amp * wp;
      phd += (u01(rng) - 0.5) * 2 * s * roll_amp * wr;
      zd += sgn * s * z_amp * wz;
    }
    const double th_eq = -kp * pl.a[i];  // braking (a < 0): nose down (+pitch about y-left)
    const double ph_eq = kr * pl.v[i] * pl.yaw_rate[i];  // left turn: body leans right (+roll)
    const double thdd = -2 * zeta * wp * thd - wp * wp * (th - th_eq);
    const double phdd = -2 * zeta * wr * phd - wr * wr * (ph - ph_eq);
    const double zdd = -2 * zeta * wz * zd - wz * wz * z;
    w.pitch.push_back(th), w.pitch_rate.push_back(thd);
    w.roll.push_back(ph), w.roll_rate.push_back(phd);
    w.z.push_back(z), w.z_rate.push_back(zd), w.z_acc.push_back(zdd);
    thd += thdd * dt, th += thd * dt;
    phd += phdd * dt, ph += phd * dt;
    zd += zdd * dt, z += zd * dt;
  }
  return w;
}

Eigen::Matrix3d ZyxRotation(double yaw, double pitch, double roll) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

}  // namespace

std::vector<Eigen::Vector2d> BodyFootprint(const SE2& pose, double wheelbase_m) {
  const double xf = wheelbase_m + kBodyFrontOverhangM, xr = -kBodyRearOverhangM;
  const double h = kBodyHalfWidthM;
  return {pose * Vector2d(xr, -h), pose * Vector2d(xf, -h), pose * Vector2d(xf, h),
          pose * Vector2d(xr, h)};
}

absl::StatusOr<Trajectory> Trajectory::FromStates(
    std::vector<VehicleState> states, std::vector<std::pair<int64_t, int64_t>> stops) {
  if (states.size() < 2)
    return absl::InvalidArgumentError("a trajectory needs at least two states");
  Trajectory tr;
  for (size_t i = 1; i < states.size(); ++i)
    if (states[i].timestamp_ns <= states[i - 1].timestamp_ns)
      return absl::InvalidArgumentError(
          absl::StrCat("trajectory timestamps must increase (state ", i, ")"));
  double prev_yaw = 0;
  for (size_t i = 0; i < states.size(); ++i) {
    const Eigen::Matrix3d R = states[i].world_from_body.linear();
    const double pitch = -std::asin(std::clamp(R(2, 0), -1.0, 1.0));
    const double roll = std::atan2(R(2, 1), R(2, 2));
    double yaw = std::atan2(R(1, 0), R(0, 0));
    if (i > 0) yaw = prev_yaw + NormalizeAngle(yaw - prev_yaw);
    prev_yaw = yaw;
    tr.yaw_unwrapped_.push_back(yaw);
    tr.pitch_.push_back(pitch);
    tr.roll_.push_back(roll);
    if (i > 0)
      tr.length_m_ += (states[i].world_from_body.translation().head<2>() -
                       states[i - 1].world_from_body.translation().head<2>())
                          .norm();
  }
  tr.states_ = std::move(states);
  tr.stops_ = std::move(stops);
  return tr;
}

VehicleState Trajectory::StateAt(int64_t t_ns) const {
  if (states_.empty()) return VehicleState();
  if (t_ns <= states_.front().timestamp_ns) return states_.front();
  if (t_ns >= states_.back().timestamp_ns) return states_.back();
  auto it = std::upper_bound(states_.begin(), states_.end(), t_ns,
                             [](int64_t t, const VehicleState& s) { return t < s.timestamp_ns; });
  const size_t j = static_cast<size_t>(it - states_.begin()), i = j - 1;
  const VehicleState &s0 = states_[i], &s1 = states_[j];
  const double h = (s1.timestamp_ns - s0.timestamp_ns) * 1e-9;
  const double u = (t_ns - s0.timestamp_ns) * 1e-9 / h;
  auto lerp = [u](const auto& a, const auto& b) { return (1 - u) * a + u * b; };
  VehicleState s;
  s.timestamp_ns = t_ns;
  // Cubic Hermite position (C1 with the stored velocities), linear everything else.
  const double h00 = 2 * u * u * u - 3 * u * u + 1, h10 = u * u * u - 2 * u * u + u;
  const double h01 = -2 * u * u * u + 3 * u * u, h11 = u * u * u - u * u;
  const Eigen::Vector3d p = h00 * s0.world_from_body.translation() + h10 * h * s0.velocity_world +
                            h01 * s1.world_from_body.translation() + h11 * h * s1.velocity_world;
  s.world_from_body = Eigen::Isometry3d::Identity();
  s.world_from_body.linear() = ZyxRotation(lerp(yaw_unwrapped_[i], yaw_unwrapped_[j]),
                                           lerp(pitch_[i], pitch_[j]), lerp(roll_[i], roll_[j]));
  s.world_from_body.translation() = p;
  s.velocity_world = lerp(s0.velocity_world, s1.velocity_world);
  s.angular_velocity_body_radps =
      lerp(s0.angular_velocity_body_radps, s1.angular_velocity_body_radps);
  s.accel_world_mps2 = lerp(s0.accel_world_mps2, s1.accel_world_mps2);
  s.speed_mps = lerp(s0.speed_mps, s1.speed_mps);
  s.yaw_rate_radps = lerp(s0.yaw_rate_radps, s1.yaw_rate_radps);
  s.steering_rad = lerp(s0.steering_rad, s1.steering_rad);
  return s;
}

SE2 Trajectory::PlanarPoseAt(int64_t t_ns) const {
  return SE2::FromIsometry3(StateAt(t_ns).world_from_body);
}

absl::StatusOr<Trajectory> PlanRoute(const World& world, const RouteOptions& o) {
  if (!(o.length_m > 0) || !std::isfinite(o.length_m) || o.length_m > 1e6)
    return absl::InvalidArgumentError(
        absl::StrCat("route length must be in (0, 1e6] m, got ", o.length_m));
  if (!(o.min_speed_mps > 0) || !(o.max_speed_mps >= o.min_speed_mps) || o.max_speed_mps > 20)
    return absl::InvalidArgumentError(absl::StrCat(
        "speeds must satisfy 0 < min <= max <= 20 m/s, got min ", o.min_speed_mps, " max ",
        o.max_speed_mps));
  if (!(o.wheelbase_m > 0.5 && o.wheelbase_m < 10))
    return absl::InvalidArgumentError(
        absl::StrCat("wheelbase must be in (0.5, 10) m, got ", o.wheelbase_m));
  if (!(o.start_offset_m >= 0) || !std::isfinite(o.start_offset_m))
    return absl::InvalidArgumentError("start offset must be a finite, non-negative distance");
  if (!(o.mean_stop_spacing_m > 10))
    return absl::InvalidArgumentError("mean stop spacing must exceed 10 m");
  if (!(std::abs(o.wobble_pitch_deg) < 10 && std::abs(o.wobble_roll_deg) < 10))
    return absl::InvalidArgumentError("wobble amplitudes must be under 10 degrees");

  const bool by_waypoints = !o.waypoints.empty();
  std::mt19937_64 rng(DeriveSeed(o.seed, 0x70757465));
  Graph graph;
  Polyline base;
  bool closed = false;
  if (by_waypoints) {
    if (o.waypoints.size() < 2)
      return absl::InvalidArgumentError("a waypoint route needs at least two waypoints");
    for (const auto& p : o.waypoints)
      if (!p.allFinite()) return absl::InvalidArgumentError("waypoints must be finite");
    base = o.waypoints;
    closed = (base.front() - base.back()).norm() < 3.0;
  } else {
    if (world.aisles.empty())
      return absl::FailedPreconditionError(
          "world has no aisles and no waypoints were given: cannot plan a route");
    graph = BuildGraph(world.aisles);
    graph.PruneDeadEnds();
    if (std::none_of(graph.edges.begin(), graph.edges.end(),
                     [](const Graph::Edge& e) { return e.alive; }))
      return absl::FailedPreconditionError(
          "the aisle network has no loop (a car cannot turn in an aisle): give waypoints");
  }

  const double need = o.start_offset_m + o.length_m + 20.0;  // tail for the look-ahead
  std::string last_problem;
  for (int attempt = 0; attempt < kMaxAttempts; ++attempt) {
    Polyline route;
    if (by_waypoints) {
      route = base;
      double len = 0;
      for (size_t i = 1; i < route.size(); ++i) len += (route[i] - route[i - 1]).norm();
      if (closed && len > 5.0) {
        const double lap = len;
        while (len < need) {
          for (size_t i = 1; i < base.size(); ++i) route.push_back(base[i]);
          len += lap;
        }
      }
    } else {
      route = RandomWalk(graph, need, rng);
    }
    const DensePath path = SmoothAndSample(route);
    if (path.p.size() < 3 || path.length() < 2.0)
      return absl::InvalidArgumentError("the route path is shorter than 2 m");
    if (o.start_offset_m >= path.length() - 2.0)
      return absl::InvalidArgumentError(absl::StrCat(
          "start offset ", o.start_offset_m, " m is beyond the path (", path.length(), " m)"));
    const bool open_end = by_waypoints && path.length() < need;
    const double drive = open_end ? path.length() - o.start_offset_m - 1.0 : o.length_m;
    // Routes long enough to close a loop must revisit an earlier place; shorter ones
    // prefer to but accept the last attempt without.
    if (!by_waypoints && o.length_m >= 120.0 &&
        !HasRevisit(path, o.start_offset_m, o.start_offset_m + o.length_m) &&
        (o.length_m >= kLoopRequiredM || attempt + 1 < kMaxAttempts)) {
      last_problem = "no loop-closure opportunity";
      continue;
    }
    ASSIGN_OR_RETURN(Planar pl, Drive(path, o.start_offset_m, drive, open_end, o, rng));
    const Wobble wb = SimulateWobble(pl, o, rng);
    std::vector<VehicleState> states(pl.t.size());
    for (size_t i = 0; i < pl.t.size(); ++i) {
      VehicleState& s = states[i];
      s.timestamp_ns = o.start_ns + static_cast<int64_t>(std::llround(pl.t[i] * 1e9));
      const double yaw = pl.yaw[i], th = wb.pitch[i], ph = wb.roll[i];
      s.world_from_body = Eigen::Isometry3d::Identity();
      s.world_from_body.linear() = ZyxRotation(yaw, th, ph);
      s.world_from_body.translation() << pl.x[i], pl.y[i], wb.z[i];
      const double c = std::cos(yaw), sn = std::sin(yaw), v = pl.v[i], w = pl.yaw_rate[i];
      s.velocity_world << v * c, v * sn, wb.z_rate[i];
      s.accel_world_mps2 << pl.a[i] * c - v * w * sn, pl.a[i] * sn + v * w * c, wb.z_acc[i];
      // Body rates of Z-Y-X Euler angles.
      const double thd = wb.pitch_rate[i], phd = wb.roll_rate[i];
      s.angular_velocity_body_radps << phd - w * std::sin(th),
          thd * std::cos(ph) + w * std::sin(ph) * std::cos(th),
          -thd * std::sin(ph) + w * std::cos(ph) * std::cos(th);
      s.speed_mps = v;
      s.yaw_rate_radps = w;
      s.steering_rad = pl.steer[i];
    }
    Vector2d where;
    if (HitsOccluder(world, states, o.wheelbase_m, &where)) {
      last_problem = absl::StrCat("the body meets an occluder near (", where.x(), ", ",
                                  where.y(), ")");
      if (by_waypoints) return absl::FailedPreconditionError("waypoint route: " + last_problem);
      continue;
    }
    std::vector<std::pair<int64_t, int64_t>> stops;
    for (const auto& [a, b] : pl.stops_ns) stops.emplace_back(o.start_ns + a, o.start_ns + b);
    return Trajectory::FromStates(std::move(states), std::move(stops));
  }
  return absl::FailedPreconditionError(absl::StrCat(
      "could not plan a route of ", o.length_m, " m in ", kMaxAttempts,
      " attempts: ", last_problem));
}

absl::StatusOr<std::vector<Eigen::Vector2d>> ReadWaypointsCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open waypoint file '", path, "'"));
  std::vector<Eigen::Vector2d> out;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ss(line);
    double x, y;
    if (!(ss >> x >> y)) {
      if (out.empty() && lineno == 1) continue;  // header
      return absl::InvalidArgumentError(
          absl::StrCat(path, ":", lineno, ": expected 'x,y' in metres"));
    }
    if (!std::isfinite(x) || !std::isfinite(y))
      return absl::InvalidArgumentError(absl::StrCat(path, ":", lineno, ": non-finite value"));
    out.emplace_back(x, y);
  }
  if (out.size() < 2)
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": a waypoint file needs at least two points"));
  return out;
}

}  // namespace lessmap::sim
