// The SDK's UploadQueue against the real lessmap-server: the server stops mid-run, uploads
// wait on disk, the vehicle restarts, and after the server is back each upload lands exactly
// once (one site version per upload, nothing duplicated), also when acks are lost.
#include <cstdio>
#include <set>

#include "client_sdk/net/map_client.h"
#include "client_sdk/net/upload_queue.h"
#include "tests/integration/sdk_test_util.h"

namespace lessmap::testing {
namespace {

using std::chrono::milliseconds;

class SdkUploadQueueTest : public ::testing::Test {
 protected:
  void SetUp() override {
    srv_.Start(::testing::UnitTest::GetInstance()->current_test_info()->name());
    queue_dir_ = srv_.dir + "/queue";
    client_ = std::make_unique<net::MapClient>(net::MapClientOptions{srv_.address, srv_.car_token});
  }
  net::UploadQueueOptions Options() const {
    net::UploadQueueOptions o;
    o.dir = queue_dir_;
    o.vehicle_id = "car-1";
    o.site = "lot";
    o.initial_backoff = milliseconds(20);
    o.max_backoff = milliseconds(200);
    return o;
  }
  // Upload i: one keyframe seeing a small lot at its own place (distinct content).
  static std::vector<MapKeyframe> Batch(int i) {
    const SyntheticLot lot = SyntheticLot::Make(3.0 * i, 1.0, 2);
    return {LotKeyframe(lot, SE2(3.0 * i + 1.0, 2.0, 0.05), static_cast<uint64_t>(i + 1))};
  }
  int PendingFiles() const {
    int n = 0;
    for (const auto& e : std::filesystem::directory_iterator(queue_dir_)) n += e.path().extension() == ".upl";
    return n;
  }
  int UploadVersions(std::set<std::string>* ids) const {
    int n = 0;
    for (const auto& v : srv_.Versions()) {
      if (v.kind() != "upload") continue;
      ++n;
      ids->insert(v.upload_id());
    }
    return n;
  }

  SdkServer srv_;
  std::string queue_dir_;
  std::unique_ptr<net::MapClient> client_;
};

TEST_F(SdkUploadQueueTest, ServerDownThenRestartEachUploadLandsOnce) {
  constexpr int kUploads = 12;
  std::vector<std::string> ids;
  {
    auto q = net::UploadQueue::Open(Options(), net::MakeServerSender(client_.get(), milliseconds(2000)));
    ASSERT_TRUE(q.ok()) << q.status();
    for (int i = 0; i < 4; ++i) ids.push_back(*(*q)->Enqueue(Batch(i)));
    ASSERT_TRUE((*q)->Flush(milliseconds(20000)));
    // The server goes away mid-run; the vehicle keeps mapping.
    srv_.server->Stop();
    for (int i = 4; i < kUploads; ++i) ids.push_back(*(*q)->Enqueue(Batch(i)));
    EXPECT_FALSE((*q)->Flush(milliseconds(300)));
    EXPECT_GT((*q)->stats().retries, 0);
    EXPECT_EQ((*q)->pending(), static_cast<size_t>(kUploads - 4));
  }  // vehicle shuts down with uploads pending
  EXPECT_EQ(PendingFiles(), kUploads - 4);

  srv_.server->Start();
  // The sender is held back until the reloaded queue is counted, or it may already have sent.
  auto reopened = Options();
  reopened.start_sender = false;
  auto q = net::UploadQueue::Open(reopened, net::MakeServerSender(client_.get(), milliseconds(2000)));
  ASSERT_TRUE(q.ok());
  EXPECT_EQ((*q)->pending(), static_cast<size_t>(kUploads - 4));
  (*q)->Start();
  ASSERT_TRUE((*q)->Flush(milliseconds(30000)));
  EXPECT_EQ(PendingFiles(), 0);

  std::set<std::string> landed;
  EXPECT_EQ(UploadVersions(&landed), kUploads);  // one version per upload: none duplicated
  EXPECT_EQ(landed, std::set<std::string>(ids.begin(), ids.end()));
  EXPECT_EQ(srv_.Stats().uploads(), kUploads);
}

TEST_F(SdkUploadQueueTest, LostAcksAreRetriedWithoutDuplicates) {
  constexpr int kUploads = 6;
  net::UploadSender real = net::MakeServerSender(client_.get(), milliseconds(2000));
  std::mutex mu;
  std::set<std::string> seen;
  // Every upload's first reply is lost after the server merged it.
  net::UploadSender lossy = [&](const v1::UploadKeyframesRequest& r) -> absl::StatusOr<net::UploadAck> {
    auto ack = real(r);
    std::lock_guard<std::mutex> lock(mu);
    if (ack.ok() && seen.insert(r.upload_id()).second) return absl::UnavailableError("ack lost");
    return ack;
  };
  auto q = net::UploadQueue::Open(Options(), lossy);
  ASSERT_TRUE(q.ok());
  for (int i = 0; i < kUploads; ++i) ASSERT_TRUE((*q)->Enqueue(Batch(i)).ok());
  ASSERT_TRUE((*q)->Flush(milliseconds(30000)));
  const net::UploadQueueStats s = (*q)->stats();
  EXPECT_EQ(s.acked, kUploads);
  EXPECT_EQ(s.duplicates, kUploads);
  std::set<std::string> landed;
  EXPECT_EQ(UploadVersions(&landed), kUploads);
  EXPECT_EQ(srv_.Stats().uploads(), kUploads);
}

TEST_F(SdkUploadQueueTest, Throughput) {
  constexpr int kUploads = 40;
  auto opts = Options();
  opts.start_sender = false;
  auto q = net::UploadQueue::Open(opts, net::MakeServerSender(client_.get(), milliseconds(5000)));
  ASSERT_TRUE(q.ok());
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < kUploads; ++i) ASSERT_TRUE((*q)->Enqueue(Batch(i % 8)).ok());
  const auto t1 = std::chrono::steady_clock::now();
  (*q)->Start();
  ASSERT_TRUE((*q)->Flush(milliseconds(60000)));
  const auto t2 = std::chrono::steady_clock::now();
  const double enqueue_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  const double send_s = std::chrono::duration<double>(t2 - t1).count();
  std::printf("upload queue: enqueue (fsync) %.2f ms/upload, delivered %.1f uploads/s (%d uploads)\n",
              enqueue_ms / kUploads, kUploads / send_s, kUploads);
  std::fflush(stdout);
  std::set<std::string> landed;
  EXPECT_EQ(UploadVersions(&landed), kUploads);
}

}  // namespace
}  // namespace lessmap::testing
