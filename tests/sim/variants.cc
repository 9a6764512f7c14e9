#include "tests/sim/variants.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "tests/sim/world_gen.h"

namespace lessmap::sim {
namespace {

using Eigen::Vector2d;
using Polygon = std::vector<Vector2d>;

constexpr double kClearanceM = 0.3;

Eigen::AlignedBox2d Box(const Polygon& p) {
  Eigen::AlignedBox2d b;
  for (const auto& q : p) b.extend(q);
  return b;
}

// Distance between two polygons' regions (0 if they touch or overlap).
double PolygonDistance(const Polygon& a, const Polygon& b) {
  if (PolygonsIntersect(a, b)) return 0.0;
  double d = std::numeric_limits<double>::infinity();
  for (const auto& p : a) d = std::min(d, DistanceToPolygonBoundary(b, p));
  for (const auto& p : b) d = std::min(d, DistanceToPolygonBoundary(a, p));
  return d;
}

// True if `poly` keeps kClearanceM from all paint (except marking index `skip`) and
// occluders, and stays inside the bounds.
bool IsClear(const World& w, const Polygon& poly, size_t skip) {
  Eigen::AlignedBox2d b = Box(poly);
  Eigen::AlignedBox2d inner(w.bounds.min() + Vector2d(0.5, 0.5),
                            w.bounds.max() - Vector2d(0.5, 0.5));
  if (!inner.contains(b)) return false;
  b = Eigen::AlignedBox2d(b.min() - Vector2d(kClearanceM, kClearanceM),
                          b.max() + Vector2d(kClearanceM, kClearanceM));
  for (size_t k = 0; k < w.markings.size(); ++k) {
    if (k == skip || !b.intersects(Box(w.markings[k].polygon))) continue;
    if (PolygonDistance(poly, w.markings[k].polygon) < kClearanceM) return false;
  }
  for (const auto& o : w.occluders) {
    const Polygon fp = OccluderFootprint(o);
    if (b.intersects(Box(fp)) && PolygonDistance(poly, fp) < kClearanceM) return false;
  }
  return true;
}

int32_t MaxId(const World& w) {
  int32_t m = 0;
  for (const auto& k : w.markings) m = std::max(m, k.id);
  return m;
}

std::vector<size_t> Pick(size_t n, size_t k, std::mt19937_64& rng) {
  std::vector<size_t> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  std::shuffle(idx.begin(), idx.end(), rng);
  idx.resize(std::min(n, k));
  return idx;
}

}  // namespace

absl::StatusOr<Variant> ParseVariant(const std::string& name) {
  for (Variant v : {Variant::kNone, Variant::kRemoved, Variant::kAdded, Variant::kMoved,
                    Variant::kWorn, Variant::kDirt})
    if (name == VariantName(v)) return v;
  return absl::InvalidArgumentError(absl::StrCat(
      "unknown variant '", name, "'; valid: none, removed, added, moved, worn, dirt"));
}

const char* VariantName(Variant v) {
  switch (v) {
    case Variant::kNone: return "none";
    case Variant::kRemoved: return "removed";
    case Variant::kAdded: return "added";
    case Variant::kMoved: return "moved";
    case Variant::kWorn: return "worn";
    case Variant::kDirt: return "dirt";
  }
  return "unknown";
}

absl::StatusOr<World> ApplyVariant(const World& base, Variant v, uint64_t seed,
                                   double fraction) {
  if (!(fraction > 0.0 && fraction <= 1.0))
    return absl::InvalidArgumentError(
        absl::StrCat("variant fraction must be in (0, 1], got ", fraction));
  World w = base;
  w.albedo = cv::Mat();
  w.labels = cv::Mat();
  if (v != Variant::kNone) w.name = absl::StrCat(base.name, "+", VariantName(v));
  const size_t n = base.markings.size();
  if (n == 0 && v != Variant::kNone && v != Variant::kDirt && v != Variant::kAdded)
    return absl::FailedPreconditionError(
        absl::StrCat("variant '", VariantName(v), "' needs a world with markings"));
  const size_t k = std::max<size_t>(1, static_cast<size_t>(std::lround(fraction * n)));
  std::mt19937_64 rng(DeriveSeed(seed, 0x766172));
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  int32_t next_id = MaxId(base) + 1;

  switch (v) {
    case Variant::kNone:
      break;
    case Variant::kRemoved: {
      std::vector<size_t> drop = Pick(n, k, rng);
      std::sort(drop.rbegin(), drop.rend());
      for (size_t i : drop) w.markings.erase(w.markings.begin() + static_cast<long>(i));
      break;
    }
    case Variant::kWorn:
      for (size_t i : Pick(n, k, rng)) w.markings[i].wear = static_cast<float>(0.3 + 0.5 * u01(rng));
      break;
    case Variant::kDirt:
      w.stain_density_per_100m2 = std::max(1.0, 4.0 * base.stain_density_per_100m2);
      break;
    case Variant::kMoved: {
      size_t moved = 0;
      for (size_t i : Pick(n, n, rng)) {
        if (moved == k) break;
        for (int attempt = 0; attempt < 12; ++attempt) {
          const double ang = 2 * M_PI * u01(rng), dist = 0.3 + 0.7 * u01(rng);
          const Vector2d d(dist * std::cos(ang), dist * std::sin(ang));
          Polygon p = w.markings[i].polygon;
          for (auto& q : p) q += d;
          if (!IsClear(w, p, i)) continue;
          w.markings[i].polygon = p;
          w.markings[i].id = next_id++;  // new paint elsewhere: a new marking
          ++moved;
          break;
        }
      }
      if (moved == 0) return absl::FailedPreconditionError("no marking could be moved clear");
      break;
    }
    case Variant::kAdded: {
      const size_t want = n == 0 ? 1 : k;
      size_t added = 0;
      const Vector2d lo = base.bounds.min(), size = base.bounds.sizes();
      const double line_w = 0.1 + 0.1 * u01(rng);
      for (size_t attempt = 0; added < want && attempt < 400 * want; ++attempt) {
        const Vector2d c = lo + Vector2d(u01(rng), u01(rng)).cwiseProduct(size);
        const double heading = M_PI / 2 * std::floor(4 * u01(rng));
        Marking m;
        m.colour = Label::kWhitePaint;
        if (u01(rng) < 0.5) {
          m.type = MarkingType::kSlotLine;
          const double len = 4.5 + 0.8 * u01(rng);
          Polygon local = {{-len / 2, -line_w / 2}, {len / 2, -line_w / 2},
                           {len / 2, line_w / 2}, {-len / 2, line_w / 2}};
          const Eigen::Rotation2Dd r(heading);
          for (auto& q : local) q = c + r * q;
          m.polygon = local;
        } else {
          m.type = MarkingType::kArrow;
          const auto shape = static_cast<ArrowShape>(static_cast<int>(6 * u01(rng)) % 6);
          const Eigen::Rotation2Dd r(heading);
          for (const auto& q : ArrowPolygon(shape, 0.15)) m.polygon.push_back(c + r * q);
        }
        MakeCounterClockwise(&m.polygon);
        if (!IsClear(w, m.polygon, static_cast<size_t>(-1))) continue;
        m.id = next_id++;
        w.markings.push_back(std::move(m));
        ++added;
      }
      if (added == 0) return absl::FailedPreconditionError("no free ground to add markings on");
      break;
    }
  }
  if (!base.albedo.empty()) RETURN_IF_ERROR(RasterizeWorld(&w, base.raster_seed));
  return w;
}

}  // namespace lessmap::sim
