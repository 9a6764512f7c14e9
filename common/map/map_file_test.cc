#include "common/map/map_file.h"

#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>

namespace lessmap {
namespace {

MapFile MakeMap() {
  MapFile m;
  m.site = "garage";
  for (int ix = 0; ix < 3; ++ix) {
    Tile t;
    t.key = {"garage", ix % 2, ix, -ix};
    t.version = 3 + ix;
    for (int i = 0; i < 5; ++i) {
      MapLine l;
      l.id = 10 * ix + i + 1;
      l.p0 = t.Origin() + Eigen::Vector2d(1.0 + i, 2.0);
      l.p1 = t.Origin() + Eigen::Vector2d(1.0 + i, 7.5);
      l.normal = {-1, 0};
      l.log_odds = 2.0;
      l.observations = 3;
      l.first_version = l.last_version = t.version;
      l.tentative = i == 4;
      t.lines.push_back(l);
    }
    m.tiles.push_back(t);
  }
  return m;
}

TEST(MapFileTest, WriteReadRoundTrip) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("map_file_test_" + std::to_string(::getpid()) + ".lmap")).string();
  const MapFile m = MakeMap();
  ASSERT_TRUE(WriteMapFile(m, path).ok());
  auto r = ReadMapFile(path);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->site, "garage");
  ASSERT_EQ(r->tiles.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(r->tiles[i].key, m.tiles[i].key);
    ASSERT_EQ(r->tiles[i].lines.size(), 5u);
  }
  std::remove(path.c_str());
  EXPECT_FALSE(ReadMapFile(path).ok());
}

TEST(MapFileTest, CorruptionDetected) {
  const std::string bytes = SerializeMapFile(MakeMap());
  ASSERT_TRUE(ParseMapFile(bytes).ok());
  for (size_t i = 0; i < bytes.size(); i += 7) {
    std::string b = bytes;
    b[i] ^= 0x5a;
    EXPECT_FALSE(ParseMapFile(b).ok()) << "byte " << i;
  }
  for (size_t n = 0; n < bytes.size(); n += 5) {
    EXPECT_FALSE(ParseMapFile(bytes.substr(0, n)).ok()) << "prefix " << n;
  }
}

TEST(MapFileTest, GeoJsonExport) {
  const MapFile m = MakeMap();
  const auto published = MapLinesToGeoFeatures(m.tiles);
  EXPECT_EQ(published.size(), 12u);
  const auto all = MapLinesToGeoFeatures(m.tiles, /*include_tentative=*/true);
  ASSERT_EQ(all.size(), 15u);
  EXPECT_EQ(all[0].properties["class"], "white");
  EXPECT_EQ(all[0].properties["observations"], 3);
  EXPECT_NEAR(all[0].properties["confidence"].get<double>(), 0.8808, 1e-3);
  auto parsed = ParseGeoJson(SerializeGeoJson(all));
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->size(), 15u);
  EXPECT_EQ((*parsed)[0].rings[0].size(), 2u);
}

}  // namespace
}  // namespace lessmap
