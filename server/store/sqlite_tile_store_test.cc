#include <filesystem>

#include <gtest/gtest.h>
#include <sqlite3.h>

#include "server/store/tile_store.h"

namespace lessmap::server {
namespace {

class SqliteTileStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = (std::filesystem::temp_directory_path() /
             ("store_test_" + std::to_string(::getpid()) + "_" +
              ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".db"))
                .string();
    std::filesystem::remove(path_);
    auto s = OpenSqliteTileStore(path_);
    ASSERT_TRUE(s.ok()) << s.status();
    store_ = std::move(*s);
  }
  void TearDown() override {
    store_.reset();
    for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path_ + suffix);
  }
  CommitRequest MakeCommit(int64_t base, std::vector<StoredTile> tiles, std::string upload_id) {
    CommitRequest c;
    c.site = "lot";
    c.base_version = base;
    c.version.version = base + 1;
    c.version.kind = "upload";
    c.tiles = std::move(tiles);
    c.next_line_id = 100 + base;
    if (!upload_id.empty()) {
      c.upload = UploadRecord{upload_id, "car-1", "lot", base + 1, 0, "{}", "resp"};
    }
    return c;
  }
  StoredTile MakeTile(int ix, const std::string& bytes) {
    StoredTile t;
    t.key = {"lot", 0, ix, 0};
    t.codec = bytes;
    t.served = bytes;
    t.line_count = 1;
    return t;
  }
  std::string path_;
  std::unique_ptr<TileStore> store_;
};

TEST_F(SqliteTileStoreTest, SitesAndVersionedTiles) {
  EXPECT_TRUE(absl::IsNotFound(store_->GetSite("lot").status()));
  ASSERT_TRUE(store_->CreateSite("lot", 32.0).ok());
  EXPECT_TRUE(absl::IsAlreadyExists(store_->CreateSite("lot", 32.0)));
  ASSERT_TRUE(store_->Commit(MakeCommit(0, {MakeTile(0, "a0"), MakeTile(1, "b0")}, "u1")).ok());
  ASSERT_TRUE(store_->Commit(MakeCommit(1, {MakeTile(0, "a1")}, "u2")).ok());
  // Stale base version: refused, nothing written.
  EXPECT_TRUE(absl::IsAborted(store_->Commit(MakeCommit(1, {MakeTile(0, "zz")}, "u3"))));
  auto site = store_->GetSite("lot");
  ASSERT_TRUE(site.ok());
  EXPECT_EQ(site->version, 2);
  EXPECT_EQ(site->next_line_id, 101u);
  auto cur = store_->CurrentTile({"lot", 0, 0, 0});
  ASSERT_TRUE(cur.ok() && cur->has_value());
  EXPECT_EQ((*cur)->codec, "a1");
  EXPECT_EQ((*cur)->version, 2);
  auto at1 = store_->TileAt({"lot", 0, 0, 0}, 1);
  ASSERT_TRUE(at1.ok() && at1->has_value());
  EXPECT_EQ((*at1)->codec, "a0");
  auto all1 = store_->TilesAt("lot", 1);
  ASSERT_TRUE(all1.ok());
  ASSERT_EQ(all1->size(), 2u);
  auto all2 = store_->TilesAt("lot", 2);
  ASSERT_TRUE(all2.ok());
  EXPECT_EQ((*all2)[0].codec, "a1");
  EXPECT_EQ((*all2)[1].codec, "b0");
  auto versions = store_->ListVersions("lot", 0);
  ASSERT_TRUE(versions.ok());
  ASSERT_EQ(versions->size(), 2u);
  EXPECT_EQ((*versions)[0].version, 2);
  EXPECT_FALSE(store_->FindUpload("u3")->has_value());
  EXPECT_EQ((*store_->FindUpload("u2"))->version, 2);
  EXPECT_EQ(*store_->CountUploads("lot"), 2);
}

TEST_F(SqliteTileStoreTest, DuplicateUploadIdRollsBackWholeCommit) {
  ASSERT_TRUE(store_->CreateSite("lot", 32.0).ok());
  ASSERT_TRUE(store_->Commit(MakeCommit(0, {MakeTile(0, "a0")}, "u1")).ok());
  auto c = MakeCommit(1, {MakeTile(0, "a1"), MakeTile(5, "x")}, "u1");
  EXPECT_FALSE(store_->Commit(c).ok());
  EXPECT_EQ(store_->GetSite("lot")->version, 1);
  EXPECT_EQ((*store_->CurrentTile({"lot", 0, 0, 0}))->codec, "a0");
  EXPECT_FALSE(store_->CurrentTile({"lot", 0, 5, 0})->has_value());
}

TEST_F(SqliteTileStoreTest, TokensAndSchemaVersion) {
  TokenRecord t{"abc", "hash1", "vehicle", "car-1", 5, false};
  ASSERT_TRUE(store_->AddToken(t).ok());
  auto found = store_->FindTokenByHash("hash1");
  ASSERT_TRUE(found.ok() && found->has_value());
  EXPECT_EQ((*found)->vehicle_id, "car-1");
  EXPECT_TRUE(absl::IsNotFound(store_->RevokeToken("nope")));
  ASSERT_TRUE(store_->RevokeToken("abc").ok());
  EXPECT_TRUE((*store_->FindTokenByHash("hash1"))->revoked);
  EXPECT_EQ(store_->ListTokens()->size(), 1u);
  store_.reset();
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path_.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(db, "PRAGMA user_version;", -1, &st, nullptr);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_EQ(sqlite3_column_int(st, 0), 1);
  sqlite3_finalize(st);
  sqlite3_prepare_v2(db, "PRAGMA journal_mode;", -1, &st, nullptr);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)), "wal");
  sqlite3_finalize(st);
  // A newer schema than the server knows is refused.
  sqlite3_exec(db, "PRAGMA user_version=99;", nullptr, nullptr, nullptr);
  sqlite3_close(db);
  EXPECT_FALSE(OpenSqliteTileStore(path_).ok());
}

}  // namespace
}  // namespace lessmap::server
