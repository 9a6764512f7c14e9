// A thin client of the map server's MapService (proto/lessmap/v1/map_service.proto): one
// gRPC channel, the bearer token on every call (`authorization: Bearer <token>`), a deadline
// per call, gRPC status mapped to absl::Status with the same code.
//
// The channel reconnects quickly (100 ms .. 1 s backoff) so a server that comes back is
// reached again within about a second. Thread safety: all methods may be called from any
// thread concurrently (gRPC stubs are thread safe).
#pragma once

#include <chrono>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/statusor.h"
#include "lessmap/v1/map_service.grpc.pb.h"

namespace lessmap::net {

struct MapClientOptions {
  std::string address;  // host:port
  std::string token;    // bearer token (vehicle role)
  int max_message_bytes = 64 << 20;
  // After a call fails with UNAVAILABLE the next call opens a new channel, whose connection
  // attempt starts with that call, instead of failing fast while the old channel waits out
  // its reconnect backoff. Whether a call reaches a restarted server then depends on the
  // server alone, not on wall-clock timing (synchronous sessions, deterministic replay).
  bool fresh_channel_after_unavailable = false;
};

class MapClient {
 public:
  explicit MapClient(MapClientOptions options);

  absl::StatusOr<v1::GetTilesResponse> GetTiles(const v1::GetTilesRequest& request,
                                                std::chrono::milliseconds deadline) const;
  absl::StatusOr<v1::UploadKeyframesResponse> UploadKeyframes(
      const v1::UploadKeyframesRequest& request, std::chrono::milliseconds deadline) const;

  const std::string& address() const { return options_.address; }

 private:
  // The stub to call with (a new channel first when the last call found the server down and
  // options_.fresh_channel_after_unavailable); Done() records a call's outcome.
  std::shared_ptr<v1::MapService::Stub> Stub() const;
  void Done(const absl::Status& status) const;
  void Connect() const;  // mu_ held

  MapClientOptions options_;
  mutable std::mutex mu_;
  mutable std::shared_ptr<v1::MapService::Stub> stub_;
  mutable bool reconnect_ = false;
};

// True for errors worth retrying later (server down, overloaded, timed out).
bool IsRetryable(const absl::Status& status);

}  // namespace lessmap::net
