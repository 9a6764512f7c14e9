#include "client_sdk/net/tile_cache.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "common/map/tile_codec.h"

namespace lessmap::net {
namespace {

std::string TempDir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() /
                 ("lessmap_tile_cache_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  return d.string();
}

// A served tile (ix, iy) of 16 m with `n` published lines and one tentative line.
std::string Codec(int ix, int iy, int64_t version, int n, int level = 0) {
  Tile t;
  t.key = {"lot", level, ix, iy};
  t.size_m = 16.0;
  t.version = version;
  for (int i = 0; i < n + 1; ++i) {
    MapLine l;
    l.id = static_cast<uint64_t>(100 * ix + 10 * iy + i + 1);
    l.p0 = t.Origin() + Eigen::Vector2d(1.0 + i, 2.0);
    l.p1 = t.Origin() + Eigen::Vector2d(1.0 + i, 7.0);
    l.normal = Eigen::Vector2d(-1.0, 0.0);
    l.log_odds = 3.0;
    l.observations = 4;
    l.tentative = i == n;
    t.lines.push_back(l);
  }
  return EncodeTile(t);
}

TEST(TileCache, ServesPublishedLinesOfTheSquare) {
  auto c = TileCache::Open("", "lot", 0, 16.0);
  ASSERT_TRUE(c.ok());
  ASSERT_TRUE((*c)->Put(0, 0, 3, Codec(0, 0, 3, 2)).ok());
  ASSERT_TRUE((*c)->Put(5, 0, 4, Codec(5, 0, 4, 3)).ok());
  const MapView near = (*c)->Query({8.0, 8.0}, 10.0);
  EXPECT_EQ(near.lines.size(), 2u);  // tentative line not served, far tile outside
  for (const MapLine& l : near.lines) EXPECT_FALSE(l.tentative);
  const MapView all = (*c)->Query({40.0, 8.0}, 60.0);
  EXPECT_EQ(all.lines.size(), 5u);
  EXPECT_NE(near.signature, all.signature);
  // A changed version changes the signature even with the same lines.
  ASSERT_TRUE((*c)->Put(0, 0, 9, Codec(0, 0, 9, 2)).ok());
  EXPECT_NE((*c)->Query({8.0, 8.0}, 10.0).signature, near.signature);
  EXPECT_EQ((*c)->version_of(0, 0), 9);
}

TEST(TileCache, KnownInDiscUsesTheServersRangeTest) {
  auto c = TileCache::Open("", "lot", 0, 16.0);
  ASSERT_TRUE(c.ok());
  ASSERT_TRUE((*c)->Put(0, 0, 1, Codec(0, 0, 1, 1)).ok());
  ASSERT_TRUE((*c)->Put(2, 2, 2, Codec(2, 2, 2, 1)).ok());  // square [32,48)^2
  // Disc at the origin of radius 40: nearest point of tile (2,2) is at 32*sqrt(2) = 45 m.
  auto known = (*c)->KnownInDisc({0.0, 0.0}, 40.0);
  ASSERT_EQ(known.size(), 1u);
  EXPECT_EQ(known[0].ix, 0);
  EXPECT_EQ((*c)->KnownInDisc({0.0, 0.0}, 46.0).size(), 2u);
}

TEST(TileCache, RejectsCorruptCodecAndKeepsOldTile) {
  auto c = TileCache::Open("", "lot", 0, 16.0);
  ASSERT_TRUE(c.ok());
  ASSERT_TRUE((*c)->Put(0, 0, 1, Codec(0, 0, 1, 2)).ok());
  std::string bad = Codec(0, 0, 2, 2);
  bad[bad.size() / 2] ^= 0x5a;
  EXPECT_FALSE((*c)->Put(0, 0, 2, bad).ok());
  EXPECT_EQ((*c)->version_of(0, 0), 1);
  // A codec of another tile is refused too.
  EXPECT_FALSE((*c)->Put(1, 0, 2, Codec(0, 0, 2, 2)).ok());
}

TEST(TileCache, PersistsAcrossReopenAndDropsRemoveFiles) {
  const std::string dir = TempDir("persist");
  MapView before;
  {
    auto c = TileCache::Open(dir, "lot", 1, 16.0);
    ASSERT_TRUE(c.ok());
    ASSERT_TRUE((*c)->SetTileSize(16.0).ok());
    ASSERT_TRUE((*c)->Put(0, 0, 3, Codec(0, 0, 3, 2, 1)).ok());
    ASSERT_TRUE((*c)->Put(1, 0, 5, Codec(1, 0, 5, 3, 1)).ok());
    ASSERT_TRUE((*c)->Put(-1, -1, 6, Codec(-1, -1, 6, 1, 1)).ok());
    ASSERT_TRUE((*c)->Drop(-1, -1).ok());
    before = (*c)->Query({16.0, 8.0}, 20.0);
  }
  {
    auto c = TileCache::Open(dir, "lot", 1, 32.0);  // the persisted size wins
    ASSERT_TRUE(c.ok());
    EXPECT_EQ((*c)->tile_size_m(), 16.0);
    EXPECT_EQ((*c)->size(), 2u);
    EXPECT_EQ((*c)->version_of(1, 0), 5);
    EXPECT_EQ((*c)->version_of(-1, -1), -1);
    const MapView after = (*c)->Query({16.0, 8.0}, 20.0);
    EXPECT_EQ(after.signature, before.signature);
    ASSERT_EQ(after.lines.size(), before.lines.size());
    EXPECT_EQ(after.lines.size(), 5u);
  }
  // A torn tile file (as if written without the atomic rename) is removed, not served.
  {
    std::ofstream f(dir + "/L1_1_0.tile", std::ios::binary | std::ios::trunc);
    f << "LMTC1234";
  }
  {
    auto c = TileCache::Open(dir, "lot", 1, 16.0);
    ASSERT_TRUE(c.ok());
    EXPECT_EQ((*c)->size(), 1u);
    EXPECT_EQ((*c)->corrupt_files_removed(), 1);
  }
  // Another site in the same directory starts empty.
  {
    auto c = TileCache::Open(dir, "garage", 1, 16.0);
    ASSERT_TRUE(c.ok());
    EXPECT_EQ((*c)->size(), 0u);
  }
  std::filesystem::remove_all(dir);
}

TEST(TileCache, TileSizeChangeDiscardsTiles) {
  const std::string dir = TempDir("resize");
  auto c = TileCache::Open(dir, "lot", 0, 16.0);
  ASSERT_TRUE(c.ok());
  ASSERT_TRUE((*c)->Put(0, 0, 3, Codec(0, 0, 3, 2)).ok());
  ASSERT_TRUE((*c)->SetTileSize(32.0).ok());
  EXPECT_EQ((*c)->size(), 0u);
  auto again = TileCache::Open(dir, "lot", 0, 16.0);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ((*again)->size(), 0u);
  EXPECT_EQ((*again)->tile_size_m(), 32.0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace lessmap::net
