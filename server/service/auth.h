// Bearer-token authentication (DESIGN.md section 13). Tokens are random 32-byte secrets
// shown once; the store keeps only their SHA-256. Roles: "operator" (everything) and
// "vehicle" (bound to one vehicle id; map service only).
// Thread safety: Authenticator is safe for concurrent use.
#pragma once

#include <map>
#include <mutex>
#include <string>

#include "absl/status/statusor.h"
#include "server/store/tile_store.h"

namespace lessmap::server {

struct Principal {
  std::string token_id;
  std::string role;  // "operator" or "vehicle"
  std::string vehicle_id;
  bool is_operator() const { return role == "operator"; }
};

std::string Sha256Hex(const std::string& data);

struct NewToken {
  std::string token;  // the secret, "lmt_" + 64 hex digits
  TokenRecord record;
};

// Creates and stores a token. INVALID_ARGUMENT for an unknown role or a vehicle token
// without vehicle id.
absl::StatusOr<NewToken> CreateToken(TileStore* store, const std::string& role,
                                     const std::string& vehicle_id);

class Authenticator {
 public:
  explicit Authenticator(TileStore* store) : store_(store) {}  // not owned

  // `authorization` is the metadata value ("Bearer <token>"), empty when absent.
  // UNAUTHENTICATED for a missing, malformed, unknown or revoked token.
  absl::StatusOr<Principal> Authenticate(const std::string& authorization);
  absl::Status Revoke(const std::string& token_id);

 private:
  TileStore* store_;
  std::mutex mu_;
  std::map<std::string, TokenRecord> by_hash_;  // positive cache
};

}  // namespace lessmap::server
