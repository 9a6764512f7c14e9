#include "common/map/tile_codec.h"

#include <map>
#include <random>

#include <gtest/gtest.h>
#include <zstd.h>

namespace lessmap {
namespace {

// A synthetic parking-lot tile: slot lines (two edges per stripe) along an aisle.
Tile MakeTile(int num_slots, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.02, 0.02);
  Tile t;
  t.key = {"lot-a", 0, 3, -2};
  t.size_m = 32.0;
  t.version = 57;
  const Eigen::Vector2d o = t.Origin();
  uint64_t id = 1000;
  for (int i = 0; i < num_slots; ++i) {
    const double x = o.x() + 0.5 + i * 2.5 + jitter(rng);
    for (int side = 0; side < 2; ++side) {
      MapLine l;
      l.id = id += 1 + rng() % 3;
      l.p0 = Eigen::Vector2d(x + side * 0.15, o.y() + 2.0 + jitter(rng));
      l.p1 = Eigen::Vector2d(x + side * 0.15 + jitter(rng), o.y() + 7.0 + jitter(rng));
      const Eigen::Vector2d d = (l.p1 - l.p0).normalized();
      l.normal = side ? Eigen::Vector2d(d.y(), -d.x()) : Eigen::Vector2d(-d.y(), d.x());
      l.label = (i % 5 == 0) ? Label::kYellowPaint : Label::kWhitePaint;
      l.log_odds = 0.1 * static_cast<double>(rng() % 200);
      l.observations = static_cast<int32_t>(rng() % 40);
      l.last_version = 57 - static_cast<int64_t>(rng() % 10);
      l.first_version = l.last_version - static_cast<int64_t>(rng() % 10);
      l.tentative = (rng() % 7) == 0;
      t.lines.push_back(l);
    }
  }
  return t;
}

TEST(TileCodecTest, RoundTripWithinOneMillimetre) {
  const Tile t = MakeTile(12, 1);
  const std::string bytes = EncodeTile(t);
  auto decoded = DecodeTile(bytes);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(decoded->key, t.key);
  EXPECT_EQ(decoded->version, t.version);
  EXPECT_DOUBLE_EQ(decoded->size_m, t.size_m);
  ASSERT_EQ(decoded->lines.size(), t.lines.size());
  std::map<uint64_t, MapLine> by_id;
  for (const MapLine& l : decoded->lines) by_id[l.id] = l;
  ASSERT_EQ(by_id.size(), t.lines.size());
  for (const MapLine& in : t.lines) {
    const MapLine& out = by_id.at(in.id);
    EXPECT_LE((out.p0 - in.p0).cwiseAbs().maxCoeff(), 0.0005 + 1e-9);
    EXPECT_LE((out.p1 - in.p1).cwiseAbs().maxCoeff(), 0.0005 + 1e-9);
    EXPECT_GT(out.normal.dot(in.normal), 0.999);
    EXPECT_EQ(out.label, in.label);
    EXPECT_NEAR(out.log_odds, in.log_odds, kTileLogOddsQuantum / 2 + 1e-9);
    EXPECT_EQ(out.observations, in.observations);
    EXPECT_EQ(out.first_version, in.first_version);
    EXPECT_EQ(out.last_version, in.last_version);
    EXPECT_EQ(out.tentative, in.tentative);
  }
  // Encoding is canonical: decoded lines re-encode to the same bytes.
  EXPECT_EQ(EncodeTile(*decoded), bytes);
}

TEST(TileCodecTest, QuantizeLineMatchesDecode) {
  const Tile t = MakeTile(4, 2);
  auto decoded = DecodeTile(EncodeTile(t));
  ASSERT_TRUE(decoded.ok());
  std::map<uint64_t, MapLine> by_id;
  for (const MapLine& l : decoded->lines) by_id[l.id] = l;
  for (const MapLine& in : t.lines) {
    const MapLine q = QuantizeLine(in, t.Origin());
    EXPECT_EQ(q.p0, by_id[in.id].p0);
    EXPECT_EQ(q.p1, by_id[in.id].p1);
    EXPECT_EQ(q.log_odds, by_id[in.id].log_odds);
  }
}

TEST(TileCodecTest, EmptyTileRoundTrips) {
  Tile t;
  t.key = {"s", -1, -5, 7};
  auto d = DecodeTile(EncodeTile(t));
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->key, t.key);
  EXPECT_TRUE(d->lines.empty());
}

TEST(TileCodecTest, TruncatedAndCorruptInputIsAnErrorNeverACrash) {
  const std::string bytes = EncodeTile(MakeTile(12, 3));
  for (size_t n = 0; n < bytes.size(); ++n) {
    EXPECT_FALSE(DecodeTile(std::string_view(bytes.data(), n)).ok()) << "prefix " << n;
  }
  std::mt19937 rng(7);
  int rejected = 0;
  constexpr int kTrials = 3000;
  for (int trial = 0; trial < kTrials; ++trial) {
    std::string b = bytes;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) b[rng() % b.size()] ^= static_cast<char>(1 + rng() % 255);
    if (!DecodeTile(b).ok()) ++rejected;
  }
  // The zstd content checksum catches (almost) every corruption.
  EXPECT_GT(rejected, kTrials * 99 / 100);
  std::string garbage(300, '\0');
  for (char& c : garbage) c = static_cast<char>(rng());
  EXPECT_FALSE(DecodeTile(garbage).ok());
  EXPECT_FALSE(DecodeTile("").ok());
}

// Tiles stored by format 1 (each line's fields together) must keep decoding.
TEST(TileCodecTest, DecodesFormatOneRows) {
  // Hand-written format-1 tile: site "s", level 0, ix 1, iy -1, 32 m, version 5, two lines.
  const unsigned char raw[] = {
      'L', 'M', 'T', 1, 1, 's', 0, 2, 1, 0x80, 0xfa, 0x01 /* 32000 mm */, 10, 2,
      // line 1: p0 (1000, 2000) mm, p1 - p0 (0, 3000), white, not tentative, normal left,
      // log-odds 128/64 = 2, 4 observations, id 7, last version 5, first version 3.
      0xd0, 0x0f, 0xa0, 0x1f, 0, 0xf0, 0x2e, (2 << 2) | 1, 0x80, 0x02, 4, 14, 0, 4,
      // line 2: p0 + (10, 0), p1 - p0 (0, -10), yellow, tentative, right; log-odds -1/64.
      20, 0, 0, 19, (3 << 2) | 2, 1, 1, 2, 0, 0};
  std::string bytes(ZSTD_compressBound(sizeof(raw)), '\0');
  const size_t n = ZSTD_compress(bytes.data(), bytes.size(), raw, sizeof(raw), 3);
  ASSERT_FALSE(ZSTD_isError(n));
  bytes.resize(n);
  auto tile = DecodeTile(bytes);
  ASSERT_TRUE(tile.ok()) << tile.status();
  EXPECT_EQ(tile->key, (TileKey{"s", 0, 1, -1}));
  EXPECT_EQ(tile->version, 5);
  ASSERT_EQ(tile->lines.size(), 2u);
  const MapLine& a = tile->lines[0];
  EXPECT_NEAR(a.p0.x(), 32.0 + 1.0, 1e-9);
  EXPECT_NEAR(a.p0.y(), -32.0 + 2.0, 1e-9);
  EXPECT_NEAR(a.p1.y(), -32.0 + 5.0, 1e-9);
  EXPECT_EQ(a.label, Label::kWhitePaint);
  EXPECT_FALSE(a.tentative);
  EXPECT_NEAR(a.normal.x(), -1.0, 1e-12);  // left of p0 -> p1 (+y) is -x
  EXPECT_DOUBLE_EQ(a.log_odds, 2.0);
  EXPECT_EQ(a.observations, 4);
  EXPECT_EQ(a.id, 7u);
  EXPECT_EQ(a.last_version, 5);
  EXPECT_EQ(a.first_version, 3);
  const MapLine& b = tile->lines[1];
  EXPECT_NEAR(b.p0.x(), 32.0 + 1.01, 1e-9);
  EXPECT_NEAR(b.p1.y(), -32.0 + 2.0 - 0.01, 1e-9);
  EXPECT_EQ(b.label, Label::kYellowPaint);
  EXPECT_TRUE(b.tentative);
  EXPECT_DOUBLE_EQ(b.log_odds, -1.0 / 64.0);
  EXPECT_EQ(b.id, 8u);
  // Re-encoding writes format 2, which decodes to the same lines.
  auto again = DecodeTile(EncodeTile(*tile));
  ASSERT_TRUE(again.ok()) << again.status();
  ASSERT_EQ(again->lines.size(), 2u);
  EXPECT_EQ(again->lines[1].id, 8u);
  EXPECT_EQ(again->lines[0].p1, a.p1);
}

TEST(TileCodecTest, BytesPerLine) {
  const Tile t = MakeTile(12, 4);  // 24 lines, one aisle side of a 32 m tile
  const size_t bytes = EncodeTile(t).size();
  const double per_line = static_cast<double>(bytes) / static_cast<double>(t.lines.size());
  std::printf("[ metric ] tile codec: %zu lines -> %zu bytes = %.1f bytes/line\n", t.lines.size(),
              bytes, per_line);
  const Tile big = MakeTile(200, 5);  // dense tile (lines overlap, still a codec measure)
  const size_t big_bytes = EncodeTile(big).size();
  std::printf("[ metric ] tile codec: %zu lines -> %zu bytes = %.1f bytes/line\n",
              big.lines.size(), big_bytes,
              static_cast<double>(big_bytes) / static_cast<double>(big.lines.size()));
  // The raw fields (4 doubles, normal, ids...) take > 80 bytes/line; the codec must do far better.
  EXPECT_LT(per_line, 20.0);
}

}  // namespace
}  // namespace lessmap
