#include "client_sdk/net/upload_queue.h"

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client_sdk/net/durable_file.h"
#include "client_sdk/net/map_client.h"
#include "client_sdk/net/proto_convert.h"

namespace lessmap::net {
namespace fs = std::filesystem;

UploadSender MakeServerSender(const MapClient* client, std::chrono::milliseconds deadline) {
  return [client, deadline](const v1::UploadKeyframesRequest& r) -> absl::StatusOr<UploadAck> {
    auto resp = client->UploadKeyframes(r, deadline);
    if (!resp.ok()) return resp.status();
    return UploadAck{resp->version(), resp->duplicate()};
  };
}

absl::StatusOr<std::unique_ptr<UploadQueue>> UploadQueue::Open(UploadQueueOptions options,
                                                               UploadSender sender) {
  if (options.dir.empty()) return absl::InvalidArgumentError("upload queue: dir is empty");
  if (options.vehicle_id.empty()) return absl::InvalidArgumentError("upload queue: vehicle_id is empty");
  if (options.site.empty()) return absl::InvalidArgumentError("upload queue: site is empty");
  if (options.max_pending == 0) return absl::InvalidArgumentError("upload queue: max_pending is 0");
  if (!sender) return absl::InvalidArgumentError("upload queue: no sender");
  std::unique_ptr<UploadQueue> q(new UploadQueue(std::move(options), std::move(sender)));
  absl::Status st = q->Load();
  if (!st.ok()) return st;
  q->instance_ = absl::StrFormat("%016x", q->rng_());
  if (q->options_.start_sender) q->Start();
  return q;
}

UploadQueue::~UploadQueue() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

std::string UploadQueue::PathOf(uint64_t seq) const {
  return absl::StrFormat("%s/%020" PRIu64 ".upl", options_.dir, seq);
}

absl::Status UploadQueue::Load() {
  std::error_code ec;
  fs::create_directories(fs::path(options_.dir) / "failed", ec);
  if (ec) return absl::InternalError(absl::StrCat("upload queue: cannot create ", options_.dir, ": ", ec.message()));
  std::vector<std::pair<uint64_t, std::string>> found;
  for (const auto& e : fs::directory_iterator(options_.dir)) {
    const std::string name = e.path().filename().string();
    if (name.find(".tmp.") != std::string::npos) {  // interrupted write: never acknowledged
      fs::remove(e.path(), ec);
      continue;
    }
    uint64_t seq = 0;
    if (e.path().extension() != ".upl" || std::sscanf(name.c_str(), "%" SCNu64, &seq) != 1) continue;
    auto bytes = ReadWholeFile(e.path().string());
    v1::UploadKeyframesRequest r;
    if (!bytes.ok() || !r.ParseFromString(*bytes) || r.upload_id().empty()) {
      std::fprintf(stderr, "lessmap upload queue: unreadable %s moved to failed/\n", name.c_str());
      fs::rename(e.path(), fs::path(options_.dir) / "failed" / name, ec);
      continue;
    }
    found.push_back({seq, r.upload_id()});
  }
  std::sort(found.begin(), found.end());
  for (auto& [seq, id] : found) {
    pending_.push_back({seq, std::move(id)});
    next_seq_ = std::max(next_seq_, seq + 1);
  }
  return absl::OkStatus();
}

void UploadQueue::Start() {
  std::lock_guard<std::mutex> lock(mu_);
  if (thread_.joinable() || stop_) return;
  thread_ = std::thread([this] { Run(); });
}

absl::StatusOr<std::string> UploadQueue::Enqueue(const std::vector<MapKeyframe>& keyframes) {
  if (keyframes.empty()) return absl::InvalidArgumentError("upload queue: no keyframes");
  uint64_t seq;
  {
    std::lock_guard<std::mutex> lock(mu_);
    seq = next_seq_++;
  }
  const std::string id = absl::StrCat(options_.vehicle_id, "-", instance_, "-", seq);
  const v1::UploadKeyframesRequest r =
      MakeUploadRequest(id, options_.vehicle_id, options_.site, options_.level, keyframes);
  absl::Status st = WriteFileAtomic(PathOf(seq), r.SerializeAsString(), options_.fsync);
  if (!st.ok()) return st;
  std::vector<uint64_t> drop;
  {
    std::lock_guard<std::mutex> lock(mu_);
    // Keep the order by seq even if two Enqueue calls race between the lock sections.
    auto pos = std::upper_bound(pending_.begin(), pending_.end(), seq,
                                [](uint64_t s, const Pending& p) { return s < p.seq; });
    pending_.insert(pos, {seq, id});
    ++stats_.enqueued;
    while (pending_.size() > options_.max_pending) {
      auto victim = pending_.begin();
      if (victim->seq == in_flight_) ++victim;
      drop.push_back(victim->seq);
      pending_.erase(victim);
      ++stats_.dropped;
    }
  }
  for (uint64_t s : drop) {
    std::fprintf(stderr, "lessmap upload queue: full (%zu pending), dropped oldest upload %" PRIu64 "\n",
                 options_.max_pending, s);
    RemoveFileDurable(PathOf(s), options_.fsync).IgnoreError();
  }
  wake_.notify_all();
  return id;
}

bool UploadQueue::SendPending() {
  std::unique_lock<std::mutex> lock(mu_);
  if (thread_.joinable()) {
    kick_ = true;
    wake_.notify_all();
    return pending_.empty();
  }
  for (;;) {
    const SendResult r = SendHead(lock);
    if (r != SendResult::kDone) return r == SendResult::kEmpty;
  }
}

bool UploadQueue::Flush(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mu_);
  if (!thread_.joinable()) {
    lock.unlock();
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    bool empty = SendPending();
    while (!empty && std::chrono::steady_clock::now() + options_.initial_backoff < deadline) {
      std::this_thread::sleep_for(options_.initial_backoff);
      empty = SendPending();
    }
    return empty;
  }
  kick_ = true;
  wake_.notify_all();
  return drained_.wait_for(lock, timeout, [&] { return pending_.empty(); });
}

UploadQueueStats UploadQueue::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  UploadQueueStats s = stats_;
  s.pending = pending_.size();
  return s;
}

size_t UploadQueue::pending() const {
  std::lock_guard<std::mutex> lock(mu_);
  return pending_.size();
}

std::vector<std::string> UploadQueue::PendingIds() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<std::string> ids;
  for (const Pending& p : pending_) ids.push_back(p.upload_id);
  return ids;
}

UploadQueue::SendResult UploadQueue::SendHead(std::unique_lock<std::mutex>& lock) {
  if (pending_.empty()) return SendResult::kEmpty;
  const Pending head = pending_.front();
  in_flight_ = head.seq;
  lock.unlock();

  absl::StatusOr<UploadAck> ack = absl::DataLossError("unreadable");
  v1::UploadKeyframesRequest r;
  auto bytes = ReadWholeFile(PathOf(head.seq));
  if (bytes.ok() && r.ParseFromString(*bytes)) ack = sender_(r);
  const bool retry = !ack.ok() && bytes.ok() && IsRetryable(ack.status());
  if (ack.ok()) {
    RemoveFileDurable(PathOf(head.seq), options_.fsync).IgnoreError();
  } else if (!retry) {
    std::fprintf(stderr, "lessmap upload queue: upload %s rejected (%s), moved to failed/\n",
                 head.upload_id.c_str(), ack.status().ToString().c_str());
    std::error_code ec;
    fs::rename(PathOf(head.seq), fs::path(options_.dir) / "failed" / fs::path(PathOf(head.seq)).filename(), ec);
  }

  lock.lock();
  in_flight_ = 0;
  if (retry) {
    ++stats_.retries;
    return SendResult::kRetry;
  }
  auto it = std::find_if(pending_.begin(), pending_.end(), [&](const Pending& p) { return p.seq == head.seq; });
  if (it != pending_.end()) pending_.erase(it);
  if (ack.ok()) {
    ++stats_.acked;
    stats_.duplicates += ack->duplicate;
  } else {
    ++stats_.failed;
  }
  if (pending_.empty()) drained_.notify_all();
  return SendResult::kDone;
}

void UploadQueue::Run() {
  using Ms = std::chrono::duration<double, std::milli>;
  double backoff_ms = static_cast<double>(options_.initial_backoff.count());
  std::unique_lock<std::mutex> lock(mu_);
  while (!stop_) {
    wake_.wait(lock, [&] { return stop_ || !pending_.empty(); });
    if (stop_) break;
    if (SendHead(lock) != SendResult::kRetry) {
      backoff_ms = static_cast<double>(options_.initial_backoff.count());
      continue;
    }
    std::uniform_real_distribution<double> u(1.0 - std::clamp(options_.jitter, 0.0, 1.0), 1.0);
    const double wait_ms = backoff_ms * u(rng_);
    stats_.last_backoff_s = wait_ms / 1000.0;
    backoff_ms = std::min(2.0 * backoff_ms, static_cast<double>(options_.max_backoff.count()));
    kick_ = false;
    wake_.wait_for(lock, Ms(wait_ms), [&] { return stop_ || kick_; });
    kick_ = false;
  }
}

}  // namespace lessmap::net
