#include "server/service/auth.h"

#include <chrono>

#include <openssl/evp.h>
#include <openssl/rand.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/match.h"

namespace lessmap::server {
namespace {

std::string Hex(const unsigned char* d, size_t n) {
  static const char* kDigits = "0123456789abcdef";
  std::string out(2 * n, '0');
  for (size_t i = 0; i < n; ++i) {
    out[2 * i] = kDigits[d[i] >> 4];
    out[2 * i + 1] = kDigits[d[i] & 15];
  }
  return out;
}

}  // namespace

std::string Sha256Hex(const std::string& data) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(data.data(), data.size(), md, &len, EVP_sha256(), nullptr);
  return Hex(md, len);
}

absl::StatusOr<NewToken> CreateToken(TileStore* store, const std::string& role,
                                     const std::string& vehicle_id) {
  if (role != "operator" && role != "vehicle") {
    return absl::InvalidArgumentError(
        absl::StrCat("role must be operator or vehicle, got '", role, "'"));
  }
  if (role == "vehicle" && vehicle_id.empty()) {
    return absl::InvalidArgumentError("a vehicle token needs a vehicle id (--vehicle-id)");
  }
  unsigned char secret[32];
  if (RAND_bytes(secret, sizeof(secret)) != 1) {
    return absl::InternalError("no randomness for a token");
  }
  NewToken t;
  t.token = "lmt_" + Hex(secret, sizeof(secret));
  t.record.hash = Sha256Hex(t.token);
  t.record.token_id = t.record.hash.substr(0, 16);
  t.record.role = role;
  t.record.vehicle_id = role == "vehicle" ? vehicle_id : "";
  t.record.created_unix_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                 std::chrono::system_clock::now().time_since_epoch())
                                 .count();
  absl::Status st = store->AddToken(t.record);
  if (!st.ok()) return st;
  return t;
}

absl::StatusOr<Principal> Authenticator::Authenticate(const std::string& authorization) {
  if (authorization.empty()) {
    return absl::UnauthenticatedError("missing 'authorization: Bearer <token>' metadata");
  }
  constexpr absl::string_view kPrefix = "Bearer ";
  if (!absl::StartsWith(authorization, kPrefix) || authorization.size() > 512) {
    return absl::UnauthenticatedError("authorization metadata must be 'Bearer <token>'");
  }
  const std::string hash = Sha256Hex(authorization.substr(kPrefix.size()));
  TokenRecord rec;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = by_hash_.find(hash);
    if (it != by_hash_.end()) rec = it->second;
  }
  if (rec.hash.empty()) {
    auto found = store_->FindTokenByHash(hash);
    if (!found.ok()) return found.status();
    if (!found->has_value()) return absl::UnauthenticatedError("unknown token");
    rec = **found;
    std::lock_guard<std::mutex> lock(mu_);
    by_hash_[hash] = rec;
  }
  if (rec.revoked) return absl::UnauthenticatedError("token revoked");
  return Principal{rec.token_id, rec.role, rec.vehicle_id};
}

absl::Status Authenticator::Revoke(const std::string& token_id) {
  absl::Status st = store_->RevokeToken(token_id);
  if (!st.ok()) return st;
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& [hash, rec] : by_hash_) {
    if (rec.token_id == token_id) rec.revoked = true;
  }
  return absl::OkStatus();
}

}  // namespace lessmap::server
