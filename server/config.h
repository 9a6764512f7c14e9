// lessmap-server configuration: a YAML file (`lessmap-server --config FILE`) overridden by flags.
// Every field has a default; most deployments set only listen and db.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "server/merge/merge_engine.h"

namespace lessmap::server {

struct ServerLimits {
  int max_message_bytes = 16 << 20;     // gRPC receive limit
  int max_keyframes_per_upload = 256;
  int max_lines_per_keyframe = 4096;
  int max_mask_cells = 4 << 20;         // observed-mask cells per keyframe
  double max_coordinate_m = 1e6;        // |x|, |y| in W
  double max_radius_m = 1000.0;         // GetTiles radius
  int max_known_tiles = 20000;
  int max_upload_queue = 512;           // pending uploads before RESOURCE_EXHAUSTED
  double rate_limit_rps = 0.0;          // per token; 0 = unlimited
  double rate_limit_burst = 0.0;        // bucket size; 0 = 2 s of rate
  int max_string_bytes = 256;           // ids and site names
};

struct SiteConfig {
  std::string name;
  double tile_size_m = kDefaultTileSizeM;
};

struct ServerConfig {
  std::string listen = "127.0.0.1:50051";
  std::string db = "lessmap.db";
  double tile_size_m = kDefaultTileSizeM;  // for sites created without one
  std::string sqlite_synchronous = "full";
  std::string tls_cert;  // PEM paths; both empty = plaintext (loopback / behind a proxy)
  std::string tls_key;
  std::vector<SiteConfig> sites;  // created at start when missing
  ServerLimits limits;
  MergeOptions merge;
};

// Reads `path` over the defaults in `config`. Unknown keys, values of the wrong type and values
// out of range are InvalidArgument errors naming the key (typos must not pass).
absl::Status LoadServerConfig(const std::string& path, ServerConfig* config);

}  // namespace lessmap::server
