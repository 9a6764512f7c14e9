#include "server/merge/merge_engine.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "common/fusion/line_batch.h"
#include "common/fusion/log_odds.h"
#include "common/map/tile_codec.h"
#include "common/util/status_macros.h"
#include "server/merge/keyframe_registration.h"

namespace lessmap::server {
namespace {

// Clips the segment p0 + t (p1 - p0), t in [0, 1], to the axis-aligned box (Liang-Barsky).
bool ClipToBox(Eigen::Vector2d* p0, Eigen::Vector2d* p1, const Eigen::Vector2d& lo,
               const Eigen::Vector2d& hi) {
  const Eigen::Vector2d d = *p1 - *p0;
  double t0 = 0.0, t1 = 1.0;
  for (int a = 0; a < 2; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if ((*p0)[a] < lo[a] || (*p0)[a] > hi[a]) return false;
      continue;
    }
    double ta = (lo[a] - (*p0)[a]) / d[a], tb = (hi[a] - (*p0)[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 >= t1) return false;
  const Eigen::Vector2d q0 = *p0 + t0 * d, q1 = *p0 + t1 * d;
  *p0 = q0;
  *p1 = q1;
  return true;
}

// Confidence-weighted fusion of an observation `u` into map line `m` (same marking edge), by
// the batching's FuseLines, clipped to the tile's box.
void FuseGeometry(MapLine* m, const MapLine& u, double wm, double wu, const Eigen::Vector2d& lo,
                  const Eigen::Vector2d& hi) {
  const LineFeature fused = FuseLines(ToLineFeature(*m), wm, ToLineFeature(u), wu);
  Eigen::Vector2d p0 = fused.p0, p1 = fused.p1;
  if (!ClipToBox(&p0, &p1, lo, hi)) return;  // keep the old geometry
  m->normal = fused.normal;
  m->p0 = p0;
  m->p1 = p1;
}

struct WorkTile {
  Tile tile;
  bool dirty = false;
};

class MergeRun {
 public:
  MergeRun(const MergeOptions& options, const MergeRequest& req) : o_(options), req_(req) {}

  absl::StatusOr<MergeResult> Run(TileSource& source) {
    result_.next_line_id = req_.next_line_id;
    RETURN_IF_ERROR(LoadWorkingSet(source));
    for (const MapKeyframe& kf : req_.keyframes) MergeKeyframe(kf);
    ApplyGeometry();
    ApplyNegativeEvidence();
    Finish();
    return std::move(result_);
  }

 private:
  TileKey KeyOf(const Eigen::Vector2d& p) const {
    return TileKeyForPoint(req_.site, req_.level, p, req_.tile_size_m);
  }

  // Every tile the keyframes' lines (padded for registration) and masks touch.
  absl::Status LoadWorkingSet(TileSource& source) {
    std::set<TileKey> keys;
    auto add_box = [&](Eigen::Vector2d lo, Eigen::Vector2d hi) {
      const TileKey a = KeyOf(lo), b = KeyOf(hi);
      for (int32_t ix = a.ix; ix <= b.ix; ++ix) {
        for (int32_t iy = a.iy; iy <= b.iy; ++iy) keys.insert({req_.site, req_.level, ix, iy});
      }
    };
    const Eigen::Vector2d pad(2.0, 2.0);
    for (const MapKeyframe& kf : req_.keyframes) {
      for (const KeyframeLine& kl : kf.lines) {
        const Eigen::Vector2d a = kf.world_from_keyframe * kl.line.p0;
        const Eigen::Vector2d b = kf.world_from_keyframe * kl.line.p1;
        add_box(a.cwiseMin(b) - pad, a.cwiseMax(b) + pad);
      }
      if (!kf.observed.empty()) add_box(kf.observed.Min(), kf.observed.Max());
    }
    for (const TileKey& k : keys) {
      ASSIGN_OR_RETURN(std::optional<Tile> t, source.LoadTile(k));
      WorkTile w;
      if (t) {
        w.tile = std::move(*t);
      } else {
        w.tile.key = k;
        w.tile.size_m = req_.tile_size_m;
      }
      w.tile.size_m = req_.tile_size_m;
      tiles_.emplace(k, std::move(w));
    }
    return absl::OkStatus();
  }

  std::vector<LineFeature> PublishedLinesNear(const MapKeyframe& kf) const {
    std::vector<LineFeature> out;
    std::set<TileKey> near;
    for (const KeyframeLine& kl : kf.lines) {
      near.insert(KeyOf(kf.world_from_keyframe * kl.line.Midpoint()));
    }
    for (const TileKey& k : near) {
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          auto it = tiles_.find({k.site, k.level, k.ix + dx, k.iy + dy});
          if (it == tiles_.end() || visited_.count(it->first)) continue;
          visited_.insert(it->first);
          for (const MapLine& l : it->second.tile.lines) {
            if (!l.tentative) out.push_back(ToLineFeature(l));
          }
        }
      }
    }
    visited_.clear();
    return out;
  }

  // Step 1-4 for one keyframe.
  void MergeKeyframe(const MapKeyframe& kf) {
    ++result_.stats.keyframes;
    const KeyframeRegistration reg = RegisterKeyframeToMap(kf, PublishedLinesNear(kf), o_);
    if (reg.applied) ++result_.stats.keyframes_registered;
    const SE2& world_from_kf = reg.world_from_keyframe;
    // Registered to the map: its pose is the map's; otherwise its own covariance says.
    const double sigma = reg.applied ? 0.0 : PositionSigma(kf.covariance);
    const double scale = sigma > o_.vote_sigma_m ? std::max(o_.min_vote_scale, o_.vote_sigma_m / sigma) : 1.0;
    if (sigma > o_.negative_max_sigma_m) {
      ++result_.stats.keyframes_uncertain;
    } else {
      negative_evidence_.push_back(&kf);
    }
    for (const KeyframeLine& kl : kf.lines) {
      const double vote = scale * std::min(kl.log_odds, o_.max_vote_log_odds);
      if (!(vote > 0.0) || kl.line.Length() < o_.min_line_length_m) continue;  // no evidence
      ++result_.stats.lines_in;
      MapLine u;
      u.p0 = world_from_kf * kl.line.p0;
      u.p1 = world_from_kf * kl.line.p1;
      u.normal = world_from_kf.Rotate(kl.line.normal);
      u.label = kl.line.label;
      u.log_odds = vote;
      for (const MapLine& piece : SplitAtTileBorders(u, req_.tile_size_m, o_.min_line_length_m)) {
        MergePiece(piece, vote);
      }
    }
  }

  void MergePiece(const MapLine& u, double vote) {
    const LineFeature uf = ToLineFeature(u);
    const TileKey home = KeyOf(u.Midpoint());
    // Best match among the home tile and its neighbours (lines near borders).
    MapLine* best = nullptr;
    WorkTile* best_tile = nullptr;
    double best_perp = 1e300;
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        auto it = tiles_.find({home.site, home.level, home.ix + dx, home.iy + dy});
        if (it == tiles_.end()) continue;
        for (MapLine& m : it->second.tile.lines) {
          const AssociationScore s = ScoreAssociation(uf, ToLineFeature(m), o_.association);
          if (!s.match) continue;
          if (s.perpendicular_m < best_perp ||
              (s.perpendicular_m == best_perp && best && m.id < best->id)) {
            best = &m;
            best_tile = &it->second;
            best_perp = s.perpendicular_m;
          }
        }
      }
    }
    if (best) {
      ++result_.stats.matched;
      // The geometry waits for the end of the upload (ApplyGeometry): its observations of
      // this line first fuse among themselves.
      const double wu = std::max(0.1, vote);
      auto [pending, fresh] = pending_.try_emplace(best->id);
      if (fresh) {
        const auto index = static_cast<size_t>(best - best_tile->tile.lines.data());
        pending->second = {best_tile->tile.key, index, u, wu, best->observations};
      } else {
        const LineFeature f = FuseLines(ToLineFeature(pending->second.line), pending->second.weight, uf, wu);
        pending->second.line.p0 = f.p0;
        pending->second.line.p1 = f.p1;
        pending->second.line.normal = f.normal;
        pending->second.weight += wu;
      }
      pending->second.vote = std::max(pending->second.vote, wu);
      // One vote per upload and line: the strongest of its observations in this upload.
      double& applied = applied_votes_[best->id];
      if (vote > applied) {
        if (applied == 0.0) ++best->observations;
        best->log_odds = std::min(o_.max_log_odds, best->log_odds + vote - applied);
        applied = vote;
      }
      best->last_version = req_.new_version;
      seen_.insert(best->id);
      best_tile->dirty = true;
      return;
    }
    auto it = tiles_.find(home);
    if (it == tiles_.end()) {  // only when registration moved a line far (bounded by pad)
      WorkTile w;
      w.tile.key = home;
      w.tile.size_m = req_.tile_size_m;
      it = tiles_.emplace(home, std::move(w)).first;
    }
    MapLine n = u;
    n.id = result_.next_line_id++;
    n.log_odds = std::min(vote, o_.max_log_odds);
    n.observations = 1;
    n.first_version = n.last_version = req_.new_version;
    n.tentative = true;
    applied_votes_[n.id] = vote;
    seen_.insert(n.id);
    it->second.tile.lines.push_back(n);
    it->second.dirty = true;
    ++result_.stats.added;
  }

  // Step 3's geometry, once per line and upload: the upload's fused observation moves the map
  // line as one more sample of a running mean over its last `geometry_memory_uploads`
  // uploads. An upload's keyframes see a line with one localization error, so they count as
  // one sample, weighted by its strongest vote.
  void ApplyGeometry() {
    for (const auto& [id, p] : pending_) {
      Tile& tile = tiles_.at(p.tile).tile;
      const double samples = std::clamp<double>(p.prior_observations, 1.0, o_.geometry_memory_uploads);
      const Eigen::Vector2d lo = tile.Origin();
      FuseGeometry(&tile.lines[p.index], p.line, samples * o_.max_vote_log_odds, p.vote, lo,
                   lo + Eigen::Vector2d::Constant(req_.tile_size_m));
    }
  }

  // Step 5: map lines the upload saw the place of, but not the line.
  void ApplyNegativeEvidence() {
    for (auto& [key, w] : tiles_) {
      std::vector<MapLine> kept;
      kept.reserve(w.tile.lines.size());
      for (MapLine& m : w.tile.lines) {
        if (!seen_.count(m.id) && ObservedByUpload(m)) {
          m.log_odds -= o_.miss_log_odds;
          m.last_version = req_.new_version;
          w.dirty = true;
          ++result_.stats.penalized;
          if (m.log_odds <= o_.remove_log_odds) {
            ++result_.stats.removed;
            continue;
          }
        }
        kept.push_back(m);
      }
      w.tile.lines = std::move(kept);
    }
  }

  // The upload saw the place of `m`: enough of its length lies in the union of the
  // keyframes' observed areas (a long lane line is seen piece by piece along the drive), as a
  // fraction of the line or, for a long line, as a length.
  bool ObservedByUpload(const MapLine& m) const {
    constexpr double kStepM = 0.25;
    const double len = (m.p1 - m.p0).norm();
    const int n = std::max(1, static_cast<int>(std::ceil(len / kStepM)));
    int seen = 0;
    for (int i = 0; i <= n; ++i) {
      const Eigen::Vector2d p = m.p0 + (m.p1 - m.p0) * (static_cast<double>(i) / n);
      for (const MapKeyframe* kf : negative_evidence_) {
        if (!kf->observed.empty() && kf->observed.Observed(p)) {
          ++seen;
          break;
        }
      }
    }
    return seen >= o_.min_observed_fraction * (n + 1) ||
           (seen > 0 ? (seen - 1) * len / n : 0.0) >= o_.min_observed_length_m;
  }
  // Largest position standard deviation of a keyframe covariance (x, y, yaw); a covariance
  // that is not finite counts as unknown (infinite).
  static double PositionSigma(const Eigen::Matrix3d& cov) {
    if (!cov.allFinite()) return std::numeric_limits<double>::infinity();
    const Eigen::Matrix2d p = cov.topLeftCorner<2, 2>();
    const double tr = 0.5 * (p(0, 0) + p(1, 1));
    const double det = p(0, 0) * p(1, 1) - p(0, 1) * p(1, 0);
    const double max_eig = tr + std::sqrt(std::max(0.0, tr * tr - det));
    return std::sqrt(std::max(0.0, max_eig));
  }

  // Step 6 and the output: publish, quantize as the codec stores, stamp versions.
  void Finish() {
    for (auto& [key, w] : tiles_) {
      if (!w.dirty) continue;
      for (MapLine& m : w.tile.lines) {
        if (m.last_version != req_.new_version) continue;
        if (m.tentative && m.log_odds >= o_.publish_log_odds) {
          m.tentative = false;
          ++result_.stats.published;
        }
        m = QuantizeLine(m, w.tile.Origin());
      }
      std::sort(w.tile.lines.begin(), w.tile.lines.end(),
                [](const MapLine& a, const MapLine& b) { return a.id < b.id; });
      w.tile.version = req_.new_version;
      result_.changed_tiles.emplace(key, std::move(w.tile));
    }
  }

  const MergeOptions& o_;
  const MergeRequest& req_;
  std::map<TileKey, WorkTile> tiles_;
  std::map<uint64_t, double> applied_votes_;  // this upload's vote per line id
  // This upload's observations of existing lines, fused, per line id (ApplyGeometry).
  struct PendingGeometry {
    TileKey tile;
    size_t index = 0;             // into the tile's lines (they are only appended to until then)
    MapLine line;                 // the observations fused
    double weight = 0.0;          // their summed votes (for fusing them)
    int32_t prior_observations = 1;  // the map line's uploads before this one
    double vote = 0.0;            // their strongest vote: the upload's weight
  };
  std::map<uint64_t, PendingGeometry> pending_;
  std::set<uint64_t> seen_;                   // lines matched or created by this upload
  std::vector<const MapKeyframe*> negative_evidence_;  // keyframes certain enough for it
  mutable std::set<TileKey> visited_;
  MergeResult result_;
};

}  // namespace

absl::StatusOr<MergeResult> MergeEngine::Merge(const MergeRequest& request,
                                               TileSource& source) const {
  if (!(request.tile_size_m > 0.0)) return absl::InvalidArgumentError("tile_size_m must be > 0");
  MergeRun run(options_, request);
  return run.Run(source);
}

}  // namespace lessmap::server
