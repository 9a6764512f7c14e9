#include "client_sdk/net/map_client.h"

#include <grpcpp/grpcpp.h>

namespace lessmap::net {
namespace {

absl::Status FromGrpc(const grpc::Status& s) {
  if (s.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(s.error_code()), s.error_message());
}

void Prepare(grpc::ClientContext* ctx, const std::string& token, std::chrono::milliseconds d) {
  if (!token.empty()) ctx->AddMetadata("authorization", "Bearer " + token);
  ctx->set_deadline(std::chrono::system_clock::now() + d);
}

}  // namespace

MapClient::MapClient(MapClientOptions options) : options_(std::move(options)) {
  std::lock_guard<std::mutex> lock(mu_);
  Connect();
}

void MapClient::Connect() const {
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 1000);
  // Re-resolution after a failed connection is rate-limited (30 s by default): keep it short
  // so a server that restarts is found again promptly.
  args.SetInt(GRPC_ARG_DNS_MIN_TIME_BETWEEN_RESOLUTIONS_MS, 500);
  // A fresh channel must not take over the old one's connection, and its reconnect backoff,
  // from the process-wide subchannel pool: each call to a stopped server then waited out the
  // backoff (up to 1 s) before failing, and the deterministic fleet's outage round took
  // minutes.
  if (options_.fresh_channel_after_unavailable) args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  args.SetMaxReceiveMessageSize(options_.max_message_bytes);
  args.SetMaxSendMessageSize(options_.max_message_bytes);
  stub_ = v1::MapService::NewStub(
      grpc::CreateCustomChannel(options_.address, grpc::InsecureChannelCredentials(), args));
}

std::shared_ptr<v1::MapService::Stub> MapClient::Stub() const {
  std::lock_guard<std::mutex> lock(mu_);
  if (reconnect_) {
    Connect();
    reconnect_ = false;
  }
  return stub_;
}

void MapClient::Done(const absl::Status& status) const {
  if (!options_.fresh_channel_after_unavailable || status.code() != absl::StatusCode::kUnavailable) return;
  std::lock_guard<std::mutex> lock(mu_);
  reconnect_ = true;
}

absl::StatusOr<v1::GetTilesResponse> MapClient::GetTiles(const v1::GetTilesRequest& request,
                                                         std::chrono::milliseconds deadline) const {
  grpc::ClientContext ctx;
  Prepare(&ctx, options_.token, deadline);
  v1::GetTilesResponse response;
  absl::Status st = FromGrpc(Stub()->GetTiles(&ctx, request, &response));
  Done(st);
  if (!st.ok()) return st;
  return response;
}

absl::StatusOr<v1::UploadKeyframesResponse> MapClient::UploadKeyframes(
    const v1::UploadKeyframesRequest& request, std::chrono::milliseconds deadline) const {
  grpc::ClientContext ctx;
  Prepare(&ctx, options_.token, deadline);
  v1::UploadKeyframesResponse response;
  absl::Status st = FromGrpc(Stub()->UploadKeyframes(&ctx, request, &response));
  Done(st);
  if (!st.ok()) return st;
  return response;
}

bool IsRetryable(const absl::Status& s) {
  switch (s.code()) {
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kDeadlineExceeded:
    case absl::StatusCode::kResourceExhausted:
    case absl::StatusCode::kAborted:
    case absl::StatusCode::kInternal:
    case absl::StatusCode::kUnknown:
    case absl::StatusCode::kCancelled:
      return true;
    default:
      return false;
  }
}

}  // namespace lessmap::net
