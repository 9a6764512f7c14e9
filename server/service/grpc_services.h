// gRPC edge of the map server: MapService and AdminService on the callback API, one thin
// handler per RPC over MapCore, plus health checking and reflection.
// Thread safety: handlers run on gRPC threads; MapCore is thread safe.
#pragma once

#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "absl/status/statusor.h"
#include "server/service/map_core.h"

namespace lessmap::server {

grpc::Status ToGrpcStatus(const absl::Status& status);

// A running server. Destroying it shuts gRPC down (pending calls finish first) and then
// the core's worker.
class RunningServer {
 public:
  virtual ~RunningServer() = default;
  virtual int port() const = 0;
  virtual void Shutdown() = 0;
  virtual void Wait() = 0;
};

// Builds and starts the services for `core` (not owned; must outlive the server) on
// `config.listen` (port 0 picks a free port). TLS when cert and key are set.
absl::StatusOr<std::unique_ptr<RunningServer>> StartGrpcServer(MapCore* core,
                                                               const ServerConfig& config);

}  // namespace lessmap::server
