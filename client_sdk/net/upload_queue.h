// The vehicle's upload queue (DESIGN.md sections 12 and 14): keyframe batches for the map
// server, durable on disk until the server acknowledged them.
//
//   Enqueue(): gives the batch an upload id `<vehicle>-<queue instance>-<seq>` and writes it
//     as one file `<dir>/<seq>.upl` (a serialized UploadKeyframesRequest; temporary, fsync,
//     rename) before returning, so a crash or power loss after Enqueue loses nothing.
//   Sender thread: sends the oldest pending file; on an ack (fresh or duplicate) deletes it.
//     Retryable errors (UNAVAILABLE, DEADLINE_EXCEEDED, RESOURCE_EXHAUSTED, ...) back off
//     exponentially (initial .. max) with jitter (uniform in [1 - jitter, 1] of the step).
//     A retry reuses the upload id, so a retry after a lost ack is deduplicated by the
//     server. Permanent errors (INVALID_ARGUMENT, PERMISSION_DENIED, NOT_FOUND, ...) move the
//     file to `<dir>/failed/` and count it: it would never succeed.
//   Bound: at most `max_pending` files. Enqueue beyond drops the OLDEST pending upload (not
//     the one in flight), logs a warning and counts it in stats().dropped: fresh map
//     evidence is worth more than old, and the vehicle never blocks on a full queue.
//   Restart: Open() picks up every pending file with its original upload id.
//   Without the sender thread (start_sender false, Start() never called) SendPending()
//     delivers on the caller's thread and Flush() retries there: a replayed log then lands
//     its uploads at the same points of the drive on every run (FetchMode::kCallerThread's
//     counterpart).
//
// Thread safety: all methods are thread safe.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "common/map/keyframe.h"
#include "lessmap/v1/map_service.pb.h"

namespace lessmap::net {

class MapClient;

struct UploadQueueOptions {
  std::string dir;  // required
  std::string vehicle_id;
  std::string site;
  int32_t level = 0;
  size_t max_pending = 512;
  bool fsync = true;
  std::chrono::milliseconds initial_backoff{200};
  std::chrono::milliseconds max_backoff{30000};
  double jitter = 0.5;  // in [0, 1]
  bool start_sender = true;
};

struct UploadAck {
  int64_t version = 0;
  bool duplicate = false;
};

// Sends one request; the queue's only contact with the network (fakes in tests).
using UploadSender = std::function<absl::StatusOr<UploadAck>(const v1::UploadKeyframesRequest&)>;
// A sender over `client` (not owned; must outlive the queue) with a per-call deadline.
UploadSender MakeServerSender(const MapClient* client,
                              std::chrono::milliseconds deadline = std::chrono::seconds(10));

struct UploadQueueStats {
  int64_t enqueued = 0;
  int64_t acked = 0;       // acknowledged (including duplicates)
  int64_t duplicates = 0;  // acked as already merged (a retry after a lost ack)
  int64_t retries = 0;     // retryable failures
  int64_t dropped = 0;     // oldest uploads dropped by the bound
  int64_t failed = 0;      // permanent errors, moved to failed/
  size_t pending = 0;
  double last_backoff_s = 0.0;
};

class UploadQueue {
 public:
  static absl::StatusOr<std::unique_ptr<UploadQueue>> Open(UploadQueueOptions options,
                                                           UploadSender sender);
  ~UploadQueue();  // stops the sender; pending files stay for the next Open

  // Durable when it returns OK; returns the upload id.
  absl::StatusOr<std::string> Enqueue(const std::vector<MapKeyframe>& keyframes);
  // Starts the sender thread if options.start_sender was false.
  void Start();
  // Without the sender thread: sends the pending uploads in order on this thread until the
  // queue is empty (true) or one attempt fails with a retryable error (false). With the
  // thread running it only wakes the thread and returns whether the queue is empty.
  bool SendPending();
  // Waits until nothing is pending or `timeout` passed; true when empty. Cuts a running
  // backoff short once. Without the sender thread it sends here, retrying after
  // `initial_backoff` until the timeout.
  bool Flush(std::chrono::milliseconds timeout);

  UploadQueueStats stats() const;
  size_t pending() const;
  // Upload ids of the pending files, oldest first.
  std::vector<std::string> PendingIds() const;

 private:
  struct Pending {
    uint64_t seq;
    std::string upload_id;
  };
  UploadQueue(UploadQueueOptions options, UploadSender sender)
      : options_(std::move(options)), sender_(std::move(sender)), rng_(std::random_device{}()) {}
  absl::Status Load();
  std::string PathOf(uint64_t seq) const;
  void Run();
  enum class SendResult { kEmpty, kDone, kRetry };
  // One attempt at the oldest pending upload (kDone: acked or moved to failed/). `lock` (on
  // mu_) held on entry and exit, released during the request.
  SendResult SendHead(std::unique_lock<std::mutex>& lock);

  const UploadQueueOptions options_;
  UploadSender sender_;
  std::string instance_;  // random per Open: ids stay unique if the directory is wiped

  mutable std::mutex mu_;
  std::condition_variable wake_, drained_;
  std::deque<Pending> pending_;
  uint64_t next_seq_ = 1;
  uint64_t in_flight_ = 0;  // seq being sent, 0 = none
  bool stop_ = false;
  bool kick_ = false;
  UploadQueueStats stats_;
  std::mt19937_64 rng_;
  std::thread thread_;
};

}  // namespace lessmap::net
