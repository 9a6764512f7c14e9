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
#include <string>

#include "absl/status/statusor.h"
#include "lessmap/v1/map_service.grpc.pb.h"

namespace lessmap::net {

struct MapClientOptions {
  std::string address;  // host:port
  std::string token;    // bearer token (vehicle role)
  int max_message_bytes = 64 << 20;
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
  MapClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::MapService::Stub> stub_;
};

// True for errors worth retrying later (server down, overloaded, timed out).
bool IsRetryable(const absl::Status& status);

}  // namespace lessmap::net
