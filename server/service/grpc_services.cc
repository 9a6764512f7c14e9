#include "server/service/grpc_services.h"

#include <fstream>
#include <sstream>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include "absl/strings/str_cat.h"
#include "lessmap/v1/admin_service.grpc.pb.h"
#include "lessmap/v1/map_service.grpc.pb.h"

namespace lessmap::server {
namespace {

std::string AuthorizationOf(grpc::CallbackServerContext* ctx) {
  const auto& md = ctx->client_metadata();
  auto it = md.find("authorization");
  if (it == md.end()) return "";
  return std::string(it->second.data(), it->second.size());
}

grpc::ServerUnaryReactor* Done(grpc::CallbackServerContext* ctx, const absl::Status& st) {
  auto* reactor = ctx->DefaultReactor();
  reactor->Finish(ToGrpcStatus(st));
  return reactor;
}

class MapServiceImpl final : public v1::MapService::CallbackService {
 public:
  explicit MapServiceImpl(MapCore* core) : core_(core) {}

  grpc::ServerUnaryReactor* GetTiles(grpc::CallbackServerContext* ctx,
                                     const v1::GetTilesRequest* req,
                                     v1::GetTilesResponse* resp) override {
    auto who = core_->Authorize(AuthorizationOf(ctx), /*admin=*/false);
    if (!who.ok()) return Done(ctx, who.status());
    return Done(ctx, core_->GetTiles(*req, resp));
  }

  grpc::ServerUnaryReactor* UploadKeyframes(grpc::CallbackServerContext* ctx,
                                            const v1::UploadKeyframesRequest* req,
                                            v1::UploadKeyframesResponse* resp) override {
    auto who = core_->Authorize(AuthorizationOf(ctx), /*admin=*/false);
    if (!who.ok()) return Done(ctx, who.status());
    auto* reactor = ctx->DefaultReactor();
    // The merge runs on the core's worker; the call completes once it is committed.
    absl::Status st = core_->EnqueueUpload(
        *who, *req, [reactor, resp](absl::Status s, const v1::UploadKeyframesResponse& r) {
          if (s.ok()) *resp = r;
          reactor->Finish(ToGrpcStatus(s));
        });
    if (!st.ok()) reactor->Finish(ToGrpcStatus(st));
    return reactor;
  }

 private:
  MapCore* core_;
};

class AdminServiceImpl final : public v1::AdminService::CallbackService {
 public:
  explicit AdminServiceImpl(MapCore* core) : core_(core) {}

#define LESSMAP_ADMIN_RPC(Name, Call)                                                  \
  grpc::ServerUnaryReactor* Name(grpc::CallbackServerContext* ctx,                    \
                                 const v1::Name##Request* req, v1::Name##Response* resp) \
      override {                                                                       \
    (void)req;                                                                         \
    (void)resp;                                                                        \
    auto who = core_->Authorize(AuthorizationOf(ctx), /*admin=*/true);                 \
    if (!who.ok()) return Done(ctx, who.status());                                     \
    return Done(ctx, Call);                                                            \
  }
  LESSMAP_ADMIN_RPC(CreateSite, core_->CreateSite(*req))
  LESSMAP_ADMIN_RPC(ListVersions, core_->ListVersions(*req, resp))
  LESSMAP_ADMIN_RPC(GetTile, core_->GetTile(*req, resp))
  LESSMAP_ADMIN_RPC(Diff, core_->Diff(*req, resp))
  LESSMAP_ADMIN_RPC(GetStats, core_->GetStats(*req, resp))
  LESSMAP_ADMIN_RPC(ExportGeoJson, core_->ExportGeoJson(*req, resp))
  LESSMAP_ADMIN_RPC(CreateToken, core_->CreateToken(*req, resp))
  LESSMAP_ADMIN_RPC(RevokeToken, core_->RevokeToken(*req))
  LESSMAP_ADMIN_RPC(ListTokens, core_->ListTokens(resp))
#undef LESSMAP_ADMIN_RPC

  grpc::ServerUnaryReactor* Rollback(grpc::CallbackServerContext* ctx,
                                     const v1::RollbackRequest* req,
                                     v1::RollbackResponse* resp) override {
    auto who = core_->Authorize(AuthorizationOf(ctx), /*admin=*/true);
    if (!who.ok()) return Done(ctx, who.status());
    auto* reactor = ctx->DefaultReactor();
    absl::Status st =
        core_->EnqueueRollback(*req, [reactor, resp](absl::Status s, const v1::RollbackResponse& r) {
          if (s.ok()) *resp = r;
          reactor->Finish(ToGrpcStatus(s));
        });
    if (!st.ok()) reactor->Finish(ToGrpcStatus(st));
    return reactor;
  }

 private:
  MapCore* core_;
};

absl::StatusOr<std::string> ReadFile(const std::string& path) {
  std::ifstream f(path);
  if (!f) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

class GrpcServer final : public RunningServer {
 public:
  GrpcServer(MapCore* core) : map_(core), admin_(core) {}
  ~GrpcServer() override { Shutdown(); }
  int port() const override { return port_; }
  void Shutdown() override {
    if (server_ && !shut_) {
      shut_ = true;
      server_->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(500));
    }
  }
  void Wait() override {
    if (server_) server_->Wait();
  }

  MapServiceImpl map_;
  AdminServiceImpl admin_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  bool shut_ = false;
};

}  // namespace

grpc::Status ToGrpcStatus(const absl::Status& s) {
  if (s.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(s.code()), std::string(s.message()));
}

absl::StatusOr<std::unique_ptr<RunningServer>> StartGrpcServer(MapCore* core,
                                                               const ServerConfig& config) {
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  std::shared_ptr<grpc::ServerCredentials> creds = grpc::InsecureServerCredentials();
  if (!config.tls_cert.empty() || !config.tls_key.empty()) {
    auto cert = ReadFile(config.tls_cert);
    if (!cert.ok()) return cert.status();
    auto key = ReadFile(config.tls_key);
    if (!key.ok()) return key.status();
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({*key, *cert});
    creds = grpc::SslServerCredentials(ssl);
  }
  auto server = std::make_unique<GrpcServer>(core);
  grpc::ServerBuilder builder;
  builder.AddListeningPort(config.listen, creds, &server->port_);
  builder.SetMaxReceiveMessageSize(config.limits.max_message_bytes);
  builder.SetMaxSendMessageSize(std::max(config.limits.max_message_bytes, 64 << 20));
  builder.RegisterService(&server->map_);
  builder.RegisterService(&server->admin_);
  server->server_ = builder.BuildAndStart();
  if (!server->server_ || server->port_ == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", config.listen));
  }
  return std::unique_ptr<RunningServer>(std::move(server));
}

}  // namespace lessmap::server
