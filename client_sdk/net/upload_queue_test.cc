#include "client_sdk/net/upload_queue.h"

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <map>
#include <set>
#include <thread>

#include <gtest/gtest.h>

namespace lessmap::net {
namespace {

using std::chrono::milliseconds;

std::string TempDir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() /
                 ("lessmap_upload_queue_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  return d.string();
}

std::vector<MapKeyframe> Batch(uint64_t id) {
  MapKeyframe kf;
  kf.id = id;
  kf.world_from_keyframe = SE2(1.0 * id, 2.0, 0.1);
  KeyframeLine l;
  l.line.p0 = {0.0, 0.0};
  l.line.p1 = {0.0, 5.0};
  l.line.normal = {-1.0, 0.0};
  l.log_odds = 2.0;
  kf.lines.push_back(l);
  kf.observed = ObservedMask::Covering({-1.0, -1.0}, {1.0, 6.0}, 0.5);
  kf.observed.Set(1, 1, true);
  return {kf};
}

// A fake server: deduplicates by upload id like lessmap-server, can be "down", and can lose
// the first ack of every upload (merged, but the reply never arrives).
struct FakeServer {
  std::mutex mu;
  std::map<std::string, int64_t> merged;  // upload id -> version
  std::vector<v1::UploadKeyframesRequest> received;
  std::atomic<bool> down{false};
  std::atomic<bool> lose_first_ack{false};
  std::atomic<bool> reject{false};
  std::atomic<int> calls{0};

  UploadSender Sender() {
    return [this](const v1::UploadKeyframesRequest& r) -> absl::StatusOr<UploadAck> {
      ++calls;
      if (down) return absl::UnavailableError("connection refused");
      if (reject) return absl::InvalidArgumentError("keyframes[0].x is not finite");
      std::lock_guard<std::mutex> lock(mu);
      received.push_back(r);
      auto it = merged.find(r.upload_id());
      if (it != merged.end()) return UploadAck{it->second, true};
      const int64_t v = static_cast<int64_t>(merged.size()) + 1;
      merged[r.upload_id()] = v;
      if (lose_first_ack) return absl::UnavailableError("ack lost");
      return UploadAck{v, false};
    };
  }
};

UploadQueueOptions Options(const std::string& dir) {
  UploadQueueOptions o;
  o.dir = dir;
  o.vehicle_id = "car-1";
  o.site = "lot";
  o.fsync = false;
  o.initial_backoff = milliseconds(5);
  o.max_backoff = milliseconds(40);
  return o;
}

TEST(UploadQueue, DeliversEveryUploadOnceInOrder) {
  const std::string dir = TempDir("order");
  FakeServer server;
  auto q = UploadQueue::Open(Options(dir), server.Sender());
  ASSERT_TRUE(q.ok()) << q.status();
  std::vector<std::string> ids;
  for (uint64_t i = 1; i <= 20; ++i) {
    auto id = (*q)->Enqueue(Batch(i));
    ASSERT_TRUE(id.ok());
    ids.push_back(*id);
  }
  EXPECT_EQ(std::set<std::string>(ids.begin(), ids.end()).size(), 20u);  // unique ids
  ASSERT_TRUE((*q)->Flush(milliseconds(5000)));
  ASSERT_EQ(server.received.size(), 20u);
  for (size_t i = 0; i < ids.size(); ++i) {
    EXPECT_EQ(server.received[i].upload_id(), ids[i]);
    EXPECT_EQ(server.received[i].vehicle_id(), "car-1");
    ASSERT_EQ(server.received[i].keyframes_size(), 1);
    EXPECT_EQ(server.received[i].keyframes(0).id(), i + 1);
    EXPECT_EQ(server.received[i].keyframes(0).observed().width(), 4u);
  }
  EXPECT_EQ((*q)->stats().acked, 20);
  EXPECT_EQ((*q)->stats().duplicates, 0);
  // Acked uploads leave no files.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.path().extension() == ".upl";
  EXPECT_EQ(files, 0);
  std::filesystem::remove_all(dir);
}

TEST(UploadQueue, RetriesWithBackoffAndALostAckIsNotDuplicated) {
  const std::string dir = TempDir("lostack");
  FakeServer server;
  server.lose_first_ack = true;
  auto q = UploadQueue::Open(Options(dir), server.Sender());
  ASSERT_TRUE(q.ok());
  for (uint64_t i = 1; i <= 5; ++i) ASSERT_TRUE((*q)->Enqueue(Batch(i)).ok());
  ASSERT_TRUE((*q)->Flush(milliseconds(5000)));
  const UploadQueueStats s = (*q)->stats();
  EXPECT_EQ(server.merged.size(), 5u);  // merged once each
  EXPECT_EQ(s.acked, 5);
  EXPECT_EQ(s.duplicates, 5);  // every retry was recognised as already merged
  EXPECT_EQ(s.retries, 5);
  std::filesystem::remove_all(dir);
}

TEST(UploadQueue, WithoutTheSenderThreadSendPendingDeliversOnTheCallersThread) {
  const std::string dir = TempDir("caller");
  FakeServer server;
  std::set<std::thread::id> threads;
  const UploadSender inner = server.Sender();
  UploadQueueOptions opts = Options(dir);
  opts.start_sender = false;
  auto q = UploadQueue::Open(opts, [&](const v1::UploadKeyframesRequest& r) {
    threads.insert(std::this_thread::get_id());
    return inner(r);
  });
  ASSERT_TRUE(q.ok());
  std::vector<std::string> ids;
  for (uint64_t i = 1; i <= 3; ++i) ids.push_back(*(*q)->Enqueue(Batch(i)));
  EXPECT_EQ(server.calls, 0);  // nothing is sent behind the caller's back
  server.down = true;
  EXPECT_FALSE((*q)->SendPending());  // one attempt, retryable: stops there
  EXPECT_EQ(server.calls, 1);
  EXPECT_EQ((*q)->stats().retries, 1);
  EXPECT_EQ((*q)->pending(), 3u);
  server.down = false;
  EXPECT_TRUE((*q)->SendPending());  // all of them, in order, before it returns
  ASSERT_EQ(server.received.size(), 3u);
  for (size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(server.received[i].upload_id(), ids[i]);
  EXPECT_EQ((*q)->stats().acked, 3);
  EXPECT_EQ(threads, std::set<std::thread::id>{std::this_thread::get_id()});
  // Flush without the thread retries here until the server answers.
  ASSERT_TRUE((*q)->Enqueue(Batch(4)).ok());
  server.down = true;
  EXPECT_FALSE((*q)->Flush(milliseconds(30)));
  EXPECT_EQ((*q)->pending(), 1u);
  server.down = false;
  EXPECT_TRUE((*q)->Flush(milliseconds(1000)));
  EXPECT_EQ(server.merged.size(), 4u);
  std::filesystem::remove_all(dir);
}

TEST(UploadQueue, BackoffGrowsWhileTheServerIsDown) {
  const std::string dir = TempDir("backoff");
  FakeServer server;
  server.down = true;
  auto opts = Options(dir);
  opts.initial_backoff = milliseconds(10);
  opts.max_backoff = milliseconds(80);
  opts.jitter = 0.0;
  auto q = UploadQueue::Open(opts, server.Sender());
  ASSERT_TRUE(q.ok());
  ASSERT_TRUE((*q)->Enqueue(Batch(1)).ok());
  // Waits of 10, 20, 40, 80, 80, ... ms: about 6 attempts in 300 ms, not 30 as at a fixed 10 ms.
  std::this_thread::sleep_for(milliseconds(300));
  const int calls = server.calls.load();
  EXPECT_GE(calls, 3);
  EXPECT_LE(calls, 8);
  // The step is capped at max_backoff once reached (after the 4th failure).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  while (server.calls.load() < 6 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(milliseconds(5));
  EXPECT_DOUBLE_EQ((*q)->stats().last_backoff_s, 0.08);
  EXPECT_EQ((*q)->pending(), 1u);
  server.down = false;
  ASSERT_TRUE((*q)->Flush(milliseconds(2000)));
  EXPECT_EQ(server.merged.size(), 1u);
  std::filesystem::remove_all(dir);
}

TEST(UploadQueue, PendingUploadsSurviveRestartWithTheirIds) {
  const std::string dir = TempDir("restart");
  FakeServer server;
  std::vector<std::string> ids;
  {
    auto opts = Options(dir);
    opts.start_sender = false;  // as if the vehicle lost power before sending
    auto q = UploadQueue::Open(opts, server.Sender());
    ASSERT_TRUE(q.ok());
    for (uint64_t i = 1; i <= 4; ++i) ids.push_back(*(*q)->Enqueue(Batch(i)));
  }
  // Reopen with the sender held back: a started sender may deliver everything before the
  // pending list is read.
  auto reopened = Options(dir);
  reopened.start_sender = false;
  auto q = UploadQueue::Open(reopened, server.Sender());
  ASSERT_TRUE(q.ok());
  EXPECT_EQ((*q)->PendingIds(), ids);
  (*q)->Start();
  ASSERT_TRUE((*q)->Flush(milliseconds(5000)));
  ASSERT_EQ(server.received.size(), 4u);
  for (size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(server.received[i].upload_id(), ids[i]);
  // New uploads after the restart continue the sequence without reusing an id.
  auto id = (*q)->Enqueue(Batch(9));
  ASSERT_TRUE(id.ok());
  EXPECT_EQ(std::count(ids.begin(), ids.end(), *id), 0);
  // The sender is running: let it deliver and stop it before the directory goes (removing it
  // under a sending queue raced with the sender deleting the acked file).
  ASSERT_TRUE((*q)->Flush(milliseconds(5000)));
  q->reset();
  std::filesystem::remove_all(dir);
}

TEST(UploadQueue, BoundDropsTheOldestAndCountsIt) {
  const std::string dir = TempDir("bound");
  FakeServer server;
  auto opts = Options(dir);
  opts.max_pending = 3;
  opts.start_sender = false;
  auto q = UploadQueue::Open(opts, server.Sender());
  ASSERT_TRUE(q.ok());
  std::vector<std::string> ids;
  for (uint64_t i = 1; i <= 5; ++i) ids.push_back(*(*q)->Enqueue(Batch(i)));
  EXPECT_EQ((*q)->pending(), 3u);
  EXPECT_EQ((*q)->stats().dropped, 2);
  EXPECT_EQ((*q)->PendingIds(), std::vector<std::string>(ids.begin() + 2, ids.end()));
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.path().extension() == ".upl";
  EXPECT_EQ(files, 3);
  (*q)->Start();
  ASSERT_TRUE((*q)->Flush(milliseconds(5000)));
  ASSERT_EQ(server.received.size(), 3u);
  EXPECT_EQ(server.received[0].upload_id(), ids[2]);
  std::filesystem::remove_all(dir);
}

TEST(UploadQueue, PermanentErrorsMoveToFailed) {
  const std::string dir = TempDir("failed");
  FakeServer server;
  server.reject = true;
  auto q = UploadQueue::Open(Options(dir), server.Sender());
  ASSERT_TRUE(q.ok());
  ASSERT_TRUE((*q)->Enqueue(Batch(1)).ok());
  ASSERT_TRUE((*q)->Flush(milliseconds(2000)));
  EXPECT_EQ((*q)->stats().failed, 1);
  EXPECT_EQ(server.calls.load(), 1);  // not retried
  int failed = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/failed")) failed += e.path().extension() == ".upl";
  EXPECT_EQ(failed, 1);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace lessmap::net
