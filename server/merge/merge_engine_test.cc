#include "server/merge/merge_engine.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "common/fusion/log_odds.h"
#include "common/map/tile_codec.h"
#include "server/merge/keyframe_registration.h"

namespace lessmap::server {
namespace {

// The current map of one site, as the store would hold it.
class FakeSource : public TileSource {
 public:
  absl::StatusOr<std::optional<Tile>> LoadTile(const TileKey& key) override {
    auto it = tiles.find(key);
    if (it == tiles.end()) return std::optional<Tile>();
    // Round trip through the codec like the real store.
    auto t = DecodeTile(EncodeTile(it->second));
    if (!t.ok()) return t.status();
    return std::optional<Tile>(*t);
  }
  std::map<TileKey, Tile> tiles;
};

// A synthetic lot: both edges of slot stripes along y = 0, plus an aisle line.
struct World {
  std::vector<LineFeature> lines;
  // Parked cars occlude these boxes (min, max), world frame.
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> cars;
};

World MakeWorld() {
  World w;
  for (int i = 0; i < 8; ++i) {
    const double x = 2.0 + 2.5 * i;
    for (int side = 0; side < 2; ++side) {
      LineFeature l;
      l.p0 = {x + 0.15 * side, 1.0};
      l.p1 = {x + 0.15 * side, 6.0};
      l.normal = side ? Eigen::Vector2d(1, 0) : Eigen::Vector2d(-1, 0);
      w.lines.push_back(l);
    }
  }
  LineFeature aisle;
  aisle.p0 = {1.0, 8.0};
  aisle.p1 = {22.0, 8.0};
  aisle.normal = {0, -1};
  w.lines.push_back(aisle);
  return w;
}

bool InBox(const Eigen::Vector2d& p, const std::pair<Eigen::Vector2d, Eigen::Vector2d>& b) {
  return p.x() >= b.first.x() && p.y() >= b.first.y() && p.x() <= b.second.x() &&
         p.y() <= b.second.y();
}

// One keyframe seeing the whole lot from `pose` (lines in K), with noise `sigma_m`.
MapKeyframe Observe(const World& w, const SE2& world_from_kf, std::mt19937* rng,
                    double sigma_m = 0.0) {
  std::normal_distribution<double> noise(0.0, sigma_m);
  MapKeyframe kf;
  kf.world_from_keyframe = world_from_kf;
  const SE2 kf_from_world = world_from_kf.inverse();
  for (const LineFeature& l : w.lines) {
    bool hidden = false;
    for (const auto& car : w.cars) hidden |= InBox(l.Midpoint(), car);
    if (hidden) continue;
    KeyframeLine kl;
    kl.line = l;
    kl.line.p0 = kf_from_world * l.p0 + Eigen::Vector2d(noise(*rng), noise(*rng));
    kl.line.p1 = kf_from_world * l.p1 + Eigen::Vector2d(noise(*rng), noise(*rng));
    kl.line.normal = kf_from_world.Rotate(l.normal);
    kl.log_odds = 5 * LogOdds(0.85);
    kl.observations = 5;
    kf.lines.push_back(kl);
  }
  kf.observed = ObservedMask::Covering({0, 0}, {24, 10}, 0.5);
  for (int r = 0; r < kf.observed.height; ++r) {
    for (int c = 0; c < kf.observed.width; ++c) {
      const Eigen::Vector2d centre = kf.observed.origin + 0.5 * Eigen::Vector2d(c + 0.5, r + 0.5);
      bool hidden = false;
      for (const auto& car : w.cars) hidden |= InBox(centre, car);
      kf.observed.Set(c, r, !hidden);
    }
  }
  return kf;
}

// A keyframe at (4, 2) that sees only the strip x0 <= x <= x1 of the lot: its observed area
// and its lines are cut to it.
MapKeyframe ObserveStrip(const World& w, std::mt19937* rng, double x0, double x1) {
  const SE2 pose(4, 2, 0.0);
  MapKeyframe kf = Observe(w, pose, rng);
  for (int r = 0; r < kf.observed.height; ++r)
    for (int c = 0; c < kf.observed.width; ++c) {
      const double x = kf.observed.origin.x() + 0.5 * (c + 0.5);
      if (x < x0 || x > x1) kf.observed.Set(c, r, false);
    }
  auto outside = [&](const KeyframeLine& kl) {
    const double a = (pose * kl.line.p0).x(), b = (pose * kl.line.p1).x();
    return std::min(a, b) < x0 || std::max(a, b) > x1;
  };
  kf.lines.erase(std::remove_if(kf.lines.begin(), kf.lines.end(), outside), kf.lines.end());
  return kf;
}

struct Site {
  FakeSource source;
  int64_t version = 0;
  uint64_t next_id = 1;
  MergeEngine engine;
  double tile_size_m = 16.0;  // the lot spans two tiles: exercises splitting

  MergeResult Upload(std::vector<MapKeyframe> kfs) {
    MergeRequest req;
    req.site = "lot";
    req.tile_size_m = tile_size_m;
    req.new_version = ++version;
    req.next_line_id = next_id;
    req.keyframes = std::move(kfs);
    auto r = engine.Merge(req, source);
    EXPECT_TRUE(r.ok()) << r.status();
    for (auto& [k, t] : r->changed_tiles) source.tiles[k] = t;
    next_id = r->next_line_id;
    return *r;
  }
  std::vector<MapLine> All() const {
    std::vector<MapLine> out;
    for (const auto& [k, t] : source.tiles) out.insert(out.end(), t.lines.begin(), t.lines.end());
    return out;
  }
  // Map lines (pieces) whose midpoint is within 5 cm of the segment `l`.
  std::vector<MapLine> Near(const LineFeature& l) const {
    std::vector<MapLine> out;
    for (const MapLine& m : All()) {
      if (std::abs(l.SignedDistance(m.Midpoint())) < 0.05 && m.normal.dot(l.normal) > 0.9 &&
          (m.Midpoint() - l.Midpoint()).norm() < l.Length() / 2 + 0.01) {
        out.push_back(m);
      }
    }
    return out;
  }
};

TEST(MergeEngineTest, NewMarkingIsTentativeThenPublished) {
  const World w = MakeWorld();
  std::mt19937 rng(1);
  Site site;
  const auto r1 = site.Upload({Observe(w, SE2(3, 2, 0.1), &rng)});
  EXPECT_EQ(r1.stats.matched, 0);
  EXPECT_GT(r1.stats.added, static_cast<int>(w.lines.size()));  // the aisle line is split
  for (const MapLine& m : site.All()) EXPECT_TRUE(m.tentative);
  const auto r2 = site.Upload({Observe(w, SE2(10, 1, -0.2), &rng)});
  EXPECT_EQ(r2.stats.added, 0);
  EXPECT_EQ(r2.stats.matched, r1.stats.added);
  for (const MapLine& m : site.All()) {
    EXPECT_FALSE(m.tentative) << m.id;
    EXPECT_EQ(m.observations, 2);
  }
  EXPECT_EQ(site.All().size(), static_cast<size_t>(r1.stats.added));
}

TEST(MergeEngineTest, GeometryFusionAveragesNoise) {
  const World w = MakeWorld();
  std::mt19937 rng(2);
  Site site;
  for (int pass = 0; pass < 8; ++pass) site.Upload({Observe(w, SE2(5, 3, 0.3 * pass), &rng, 0.02)});
  double worst = 0.0;
  for (const LineFeature& l : w.lines) {
    for (const MapLine& m : site.Near(l)) {
      worst = std::max({worst, std::abs(l.SignedDistance(m.p0)), std::abs(l.SignedDistance(m.p1))});
    }
  }
  EXPECT_LT(worst, 0.03);  // single observations have sigma 2 cm per endpoint
  // A running mean of 8 uploads: the midpoints' offsets shrink to about 2 / sqrt(8) cm.
  double sum2 = 0.0;
  int n = 0;
  for (const LineFeature& l : w.lines)
    for (const MapLine& m : site.Near(l)) {
      sum2 += std::pow(l.SignedDistance(m.Midpoint()), 2);
      ++n;
    }
  ASSERT_GT(n, 10);
  EXPECT_LT(std::sqrt(sum2 / n), 0.01);
}

// A vehicle mislocalized by 10 cm uploads three keyframes of a lot eight uploads confirmed:
// its observations are one sample of the lines' running mean over geometry_memory_uploads,
// so they move a line by 1 / (memory + 1) of the offset, not by a quarter or more per
// keyframe.
TEST(MergeEngineTest, OneMislocalizedUploadMovesConfirmedLinesLittle) {
  const World w = MakeWorld();
  std::mt19937 rng(4);
  Site site;
  for (int pass = 0; pass < 8; ++pass) site.Upload({Observe(w, SE2(5, 3, 0.0), &rng)});
  // The vehicle believes it is at (5, 3) but is 10 cm further along x: it sees the lot 10 cm
  // nearer, and places every line 10 cm short of where it is.
  std::vector<MapKeyframe> off;
  for (int k = 0; k < 3; ++k) {
    MapKeyframe kf = Observe(w, SE2(5.1, 3, 0.0), &rng);
    kf.world_from_keyframe = SE2(5, 3, 0.0);
    off.push_back(kf);
  }
  MergeOptions no_registration;
  no_registration.register_keyframes = false;  // the registration would undo the offset
  site.engine = MergeEngine(no_registration);
  site.Upload(off);
  double worst = 0.0;
  int n = 0;
  for (const LineFeature& l : w.lines) {
    if (std::abs(l.normal.x()) < 0.9) continue;  // the slot edges, across the offset
    for (const MapLine& m : site.Near(l)) {
      worst = std::max(worst, std::abs(m.Midpoint().x() - l.Midpoint().x()));
      ++n;
    }
  }
  EXPECT_GT(n, 10);
  const double expected = 0.10 / (no_registration.geometry_memory_uploads + 1);
  EXPECT_LT(worst, expected + 0.005);
  EXPECT_GT(worst, expected - 0.005);
}

TEST(MergeEngineTest, DeletedMarkingGoneWithinThreePassesOthersStay) {
  World w = MakeWorld();
  std::mt19937 rng(3);
  Site site;
  for (int pass = 0; pass < 4; ++pass) site.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  const LineFeature removed = w.lines[4];
  ASSERT_FALSE(site.Near(removed).empty());
  EXPECT_NEAR(site.Near(removed)[0].log_odds, site.engine.options().max_log_odds, 1e-6);
  w.lines.erase(w.lines.begin() + 4);  // repainted: this edge is gone
  int passes = 0;
  while (!site.Near(removed).empty() && passes < 10) {
    site.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
    ++passes;
  }
  EXPECT_GE(passes, 2);  // one missed detection does not delete a confirmed line
  EXPECT_LE(passes, 3);
  for (const LineFeature& l : w.lines) EXPECT_FALSE(site.Near(l).empty());
}

TEST(MergeEngineTest, LongLineSeenPieceByPieceIsRemovedWithinThreePasses) {
  // The aisle line (21 m) is longer than any one keyframe's view: each keyframe of an upload
  // sees a third of the lot; together they see all of it.
  World w = MakeWorld();
  std::mt19937 rng(9);
  Site site;
  for (int pass = 0; pass < 4; ++pass) site.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  const LineFeature aisle = w.lines.back();
  ASSERT_FALSE(site.Near(aisle).empty());
  w.lines.pop_back();  // repainted away
  int passes = 0;
  while (!site.Near(aisle).empty() && passes < 10) {
    site.Upload({ObserveStrip(w, &rng, 0, 9), ObserveStrip(w, &rng, 8, 17), ObserveStrip(w, &rng, 16, 24)});
    ++passes;
  }
  EXPECT_LE(passes, 3);
  for (const LineFeature& l : w.lines) EXPECT_FALSE(site.Near(l).empty());
}

TEST(MergeEngineTest, LongLineLongerThanAnUploadSeesIsRemovedByTheStretchItSaw) {
  // With 32 m tiles the aisle line (x 1-22) is one 21 m line. Each pass's upload sees the lot
  // only up to x = 10: 9 m of it, 43 %. A stretch that long seen without the line is a miss;
  // 4 m seen is not.
  World w = MakeWorld();
  std::mt19937 rng(10);
  Site site;
  site.tile_size_m = 32.0;
  for (int pass = 0; pass < 4; ++pass) site.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  const LineFeature aisle = w.lines.back();
  ASSERT_EQ(site.Near(aisle).size(), 1u);
  ASSERT_GT(site.Near(aisle)[0].Length(), 20.0);
  w.lines.pop_back();  // repainted away
  for (int pass = 0; pass < 3; ++pass) site.Upload({ObserveStrip(w, &rng, 0.0, 5.0)});
  EXPECT_EQ(site.Near(aisle).size(), 1u) << "4 m of a 21 m line seen is no miss";
  int passes = 0;
  while (!site.Near(aisle).empty() && passes < 10) {
    site.Upload({ObserveStrip(w, &rng, 0.0, 10.0)});
    ++passes;
  }
  EXPECT_LE(passes, 3);
  for (const LineFeature& l : w.lines) {
    if (l.p1.x() < 10.0) {
      EXPECT_FALSE(site.Near(l).empty()) << "a stripe in view stays";
    }
  }
}

TEST(MergeEngineTest, HalfSeenBesideACarRemovedMarkGoesPresentMarkStays) {
  // Cars parked over the north 2 m (y > 4) of two slots' 5 m stripes: every view sees the
  // stripes' south 3 m only (60 %, under the 80 % a whole-line view needed). Stripe edge 4 was
  // repainted away, stripe edge 8 is still there (its south part is seen and extracted).
  World w = MakeWorld();
  std::mt19937 rng(11);
  Site site;
  for (int pass = 0; pass < 4; ++pass) site.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  const LineFeature removed = w.lines[4], present = w.lines[8];
  ASSERT_EQ(site.Near(removed).size(), 1u);
  ASSERT_EQ(site.Near(present).size(), 1u);
  World seen = w;
  for (const LineFeature& l : {removed, present})
    seen.cars.push_back({{l.p0.x() - 0.3, 4.0}, {l.p0.x() + 0.45, 6.5}});
  seen.lines[8].p1.y() = 4.0;                    // the present stripe's visible part
  seen.lines.erase(seen.lines.begin() + 4);      // the removed one: nothing to see
  int passes = 0;
  while (!site.Near(removed).empty() && passes < 10) {
    site.Upload({Observe(seen, SE2(4, 2, 0.0), &rng)});
    ++passes;
  }
  EXPECT_LE(passes, 3) << "most of a removed mark seen without it is a miss";
  for (int pass = passes; pass < 5; ++pass) site.Upload({Observe(seen, SE2(4, 2, 0.0), &rng)});
  ASSERT_EQ(site.Near(present).size(), 1u) << "the present mark is matched by its seen part";
  EXPECT_NEAR(site.Near(present)[0].log_odds, site.engine.options().max_log_odds, 1e-6);
}

TEST(MergeEngineTest, LinesUnderParkedCarsKeepConfidence) {
  World w = MakeWorld();
  std::mt19937 rng(4);
  Site site;
  for (int pass = 0; pass < 2; ++pass) site.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  const LineFeature under = w.lines[6];
  const auto before = site.Near(under);
  ASSERT_EQ(before.size(), 1u);
  w.cars.push_back({under.p0 - Eigen::Vector2d(1.0, 0.5), under.p1 + Eigen::Vector2d(1.0, 0.5)});
  for (int pass = 0; pass < 5; ++pass) site.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  const auto after = site.Near(under);
  ASSERT_EQ(after.size(), 1u);
  EXPECT_EQ(after[0].log_odds, before[0].log_odds);
  EXPECT_EQ(after[0].last_version, before[0].last_version);
  EXPECT_FALSE(after[0].tentative);
}

TEST(MergeEngineTest, DeterministicForSameUploads) {
  const World w = MakeWorld();
  auto run = [&] {
    std::mt19937 rng(5);
    Site site;
    for (int pass = 0; pass < 5; ++pass) {
      site.Upload({Observe(w, SE2(pass, 2, 0.1 * pass), &rng, 0.02),
                   Observe(w, SE2(8, pass, -0.1), &rng, 0.02)});
    }
    std::string bytes;
    for (const auto& [k, t] : site.source.tiles) bytes += EncodeTile(t);
    return bytes;
  };
  EXPECT_EQ(run(), run());
}

TEST(MergeEngineTest, StrayLowConfidenceIsIgnoredAndOnePassCannotPublish) {
  const World w = MakeWorld();
  std::mt19937 rng(6);
  Site site;
  MapKeyframe kf = Observe(w, SE2(0, 0, 0), &rng);
  for (auto& l : kf.lines) l.log_odds = -1.0;  // batches the vehicle did not believe
  const auto r = site.Upload({kf});
  EXPECT_EQ(r.stats.added, 0);
  MapKeyframe strong = Observe(w, SE2(0, 0, 0), &rng);
  for (auto& l : strong.lines) l.log_odds = 100.0;  // one vehicle cannot outvote the fleet
  site.Upload({strong, strong});
  for (const MapLine& m : site.All()) EXPECT_TRUE(m.tentative);
}

TEST(MergeEngineTest, UncertainKeyframesVoteLessAndAreNoNegativeEvidence) {
  // Keyframes mapped on odometry through an unmapped stretch (1 m position sigma) that the
  // server cannot register (registration off here): two uploads do not publish what two
  // certain ones would, and they do not remove a confirmed line they did not see.
  World w = MakeWorld();
  std::mt19937 rng(8);
  MergeOptions o;
  o.register_keyframes = false;
  auto uncertain = [&](const World& world) {
    MapKeyframe kf = Observe(world, SE2(4, 2, 0.0), &rng);
    kf.covariance = Eigen::Vector3d(1.0, 1.0, 1e-3).asDiagonal();
    return kf;
  };
  Site a;
  a.engine = MergeEngine(o);
  a.Upload({uncertain(w)});
  const MergeResult ra = a.Upload({uncertain(w)});
  EXPECT_EQ(ra.stats.keyframes_uncertain, 1);
  for (const MapLine& m : a.All()) EXPECT_TRUE(m.tentative);
  Site b;
  b.engine = MergeEngine(o);
  b.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  b.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  for (const MapLine& m : b.All()) EXPECT_FALSE(m.tentative);

  // The confirmed map, then the edge repainted away: uncertain passes keep it, certain ones
  // remove it within three.
  for (int pass = 0; pass < 2; ++pass) b.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  const LineFeature removed = w.lines[4];
  w.lines.erase(w.lines.begin() + 4);
  for (int pass = 0; pass < 4; ++pass) b.Upload({uncertain(w)});
  EXPECT_FALSE(b.Near(removed).empty());
  for (int pass = 0; pass < 3; ++pass) b.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  EXPECT_TRUE(b.Near(removed).empty());
}

// The lot with a second row of slots at another x spacing, so registration is well
// constrained, mapped by three passes.
World MakeConstrainedWorld() {
  World w = MakeWorld();
  for (int i = 0; i < 5; ++i) {
    LineFeature l;
    l.p0 = {3.3 + 3.7 * i, 9.5};
    l.p1 = {4.0 + 3.7 * i, 9.5};
    l.normal = {0, 1};
    w.lines.push_back(l);
  }
  return w;
}

std::vector<LineFeature> PublishedLines(const Site& site) {
  std::vector<LineFeature> out;
  for (const MapLine& m : site.All()) {
    if (!m.tentative) out.push_back(ToLineFeature(m));
  }
  return out;
}

TEST(MergeEngineTest, DriftingKeyframeIsRegisteredToTheMap) {
  const World w = MakeConstrainedWorld();
  std::mt19937 rng(7);
  Site site;
  for (int pass = 0; pass < 3; ++pass) site.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  const size_t lines_before = site.All().size();
  // The vehicle believes it is at `reported` but is really at `truth` (8 cm, 0.6 deg drift),
  // and its covariance says it may be that far off (5 cm, 0.6 deg sigma).
  const SE2 truth(4, 2, 0.0), reported(4.06, 1.95, 0.01);
  MapKeyframe kf = Observe(w, truth, &rng);
  kf.world_from_keyframe = reported;
  kf.covariance = Eigen::Vector3d(0.05 * 0.05, 0.05 * 0.05, 0.01 * 0.01).asDiagonal();
  const auto r = site.Upload({kf});
  EXPECT_EQ(r.stats.keyframes_registered, 1);
  EXPECT_EQ(r.stats.added, 0);
  EXPECT_EQ(site.All().size(), lines_before);
  double worst = 0.0;
  for (const LineFeature& l : w.lines) {
    for (const MapLine& m : site.Near(l)) {
      worst = std::max({worst, std::abs(l.SignedDistance(m.p0)), std::abs(l.SignedDistance(m.p1))});
    }
  }
  EXPECT_LT(worst, 0.01);
}

// A correction far outside the keyframe's own covariance is refused: the vehicle placed it
// to 2 cm, and a registration that moves it 30 cm has matched the wrong markings (at the
// edge of the map, new markings beside mapped ones). The same keyframe with a covariance
// that allows the move is registered.
TEST(MergeEngineTest, CorrectionFarOutsideTheKeyframeCovarianceIsRefused) {
  const World w = MakeConstrainedWorld();
  std::mt19937 rng(7);
  Site site;
  for (int pass = 0; pass < 3; ++pass) site.Upload({Observe(w, SE2(4, 2, 0.0), &rng)});
  MapKeyframe kf = Observe(w, SE2(4, 2, 0.0), &rng);
  kf.world_from_keyframe = SE2(4.0, 2.3, 0.0);
  kf.covariance = Eigen::Vector3d(0.02 * 0.02, 0.02 * 0.02, 0.003 * 0.003).asDiagonal();
  const KeyframeRegistration sure = RegisterKeyframeToMap(kf, PublishedLines(site), MergeOptions{});
  EXPECT_FALSE(sure.applied);
  EXPECT_EQ((sure.world_from_keyframe.translation() - Eigen::Vector2d(4.0, 2.3)).norm(), 0.0);
  kf.covariance = Eigen::Vector3d(0.3 * 0.3, 0.3 * 0.3, 0.01 * 0.01).asDiagonal();
  const KeyframeRegistration unsure = RegisterKeyframeToMap(kf, PublishedLines(site), MergeOptions{});
  EXPECT_TRUE(unsure.applied);
  EXPECT_LT((unsure.world_from_keyframe.translation() - Eigen::Vector2d(4.0, 2.0)).norm(), 0.02);
}

}  // namespace
}  // namespace lessmap::server
