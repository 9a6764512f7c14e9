#include "server/config.h"

#include <set>

#include <yaml-cpp/yaml.h>

#include "absl/strings/str_cat.h"

namespace lessmap::server {
namespace {

absl::Status CheckKeys(const YAML::Node& node, const std::string& where,
                       const std::set<std::string>& allowed) {
  if (!node.IsMap()) return absl::InvalidArgumentError(absl::StrCat(where, ": expected a map"));
  for (const auto& kv : node) {
    const std::string k = kv.first.as<std::string>();
    if (!allowed.count(k)) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": unknown key '", k, "'"));
    }
  }
  return absl::OkStatus();
}

template <typename T>
void Read(const YAML::Node& n, const char* key, T* out) {
  if (n[key]) *out = n[key].as<T>();
}

// Values that would make the vote meaningless (a line never removed, every line removed).
absl::Status CheckMergeOptions(const MergeOptions& o, const std::string& where) {
  auto bad = [&](const char* what) { return absl::InvalidArgumentError(absl::StrCat(where, ": ", what)); };
  if (!(o.max_vote_log_odds > 0)) return bad("max_vote_log_odds must be > 0");
  if (!(o.miss_log_odds > 0)) return bad("miss_log_odds must be > 0");
  if (!(o.max_log_odds > o.remove_log_odds)) return bad("max_log_odds must be > remove_log_odds");
  if (!(o.publish_log_odds > o.remove_log_odds && o.publish_log_odds <= o.max_log_odds))
    return bad("publish_log_odds must be in (remove_log_odds, max_log_odds]");
  if (!(o.min_observed_fraction > 0 && o.min_observed_fraction <= 1)) return bad("min_observed_fraction must be in (0, 1]");
  if (!(o.min_observed_length_m > 0)) return bad("min_observed_length_m must be > 0");
  if (!(o.registration_min_overlap >= 0 && o.registration_min_overlap <= 1))
    return bad("registration_min_overlap must be in [0, 1]");
  if (!(o.registration_max_chi2 > 0)) return bad("registration_max_chi2 must be > 0");
  if (!(o.geometry_memory_uploads >= 1)) return bad("geometry_memory_uploads must be >= 1");
  return absl::OkStatus();
}

// Every value once read: sizes and limits that must be positive, the sites, the merge.
absl::Status CheckServerValues(const ServerConfig& c, const std::string& path) {
  auto bad = [&](const std::string& what) { return absl::InvalidArgumentError(absl::StrCat(path, ": ", what)); };
  if (c.listen.empty() || c.listen.rfind(':') == std::string::npos) return bad("listen must be HOST:PORT");
  if (c.db.empty()) return bad("db must not be empty");
  if (!(c.tile_size_m > 0 && c.tile_size_m <= 1024)) return bad("tile_size_m must be in (0, 1024]");
  for (const SiteConfig& s : c.sites) {
    if (s.name.empty()) return bad("sites[]: name must not be empty");
    if (!(s.tile_size_m > 0 && s.tile_size_m <= 1024)) return bad("sites[] " + s.name + ": tile_size_m must be in (0, 1024]");
  }
  const ServerLimits& l = c.limits;
  const std::pair<const char*, int> ints[] = {
      {"max_message_bytes", l.max_message_bytes},   {"max_keyframes_per_upload", l.max_keyframes_per_upload},
      {"max_lines_per_keyframe", l.max_lines_per_keyframe}, {"max_mask_cells", l.max_mask_cells},
      {"max_known_tiles", l.max_known_tiles},       {"max_upload_queue", l.max_upload_queue},
      {"max_string_bytes", l.max_string_bytes}};
  for (const auto& [name, v] : ints)
    if (v <= 0) return bad(absl::StrCat("limits: ", name, " must be > 0"));
  if (!(l.max_coordinate_m > 0)) return bad("limits: max_coordinate_m must be > 0");
  if (!(l.max_radius_m > 0)) return bad("limits: max_radius_m must be > 0");
  if (!(l.rate_limit_rps >= 0)) return bad("limits: rate_limit_rps must be >= 0");
  if (!(l.rate_limit_burst >= 0)) return bad("limits: rate_limit_burst must be >= 0");
  return CheckMergeOptions(c.merge, path + ": merge");
}

}  // namespace

absl::Status LoadServerConfig(const std::string& path, ServerConfig* c) {
  try {
    const YAML::Node root = YAML::LoadFile(path);
    if (root.IsNull()) return absl::OkStatus();
    absl::Status st = CheckKeys(root, path,
                                {"listen", "db", "tile_size_m", "sqlite_synchronous", "tls",
                                 "sites", "limits", "merge"});
    if (!st.ok()) return st;
    Read(root, "listen", &c->listen);
    Read(root, "db", &c->db);
    Read(root, "tile_size_m", &c->tile_size_m);
    Read(root, "sqlite_synchronous", &c->sqlite_synchronous);
    if (const YAML::Node tls = root["tls"]) {
      if (!(st = CheckKeys(tls, path + ": tls", {"cert", "key"})).ok()) return st;
      Read(tls, "cert", &c->tls_cert);
      Read(tls, "key", &c->tls_key);
    }
    if (const YAML::Node sites = root["sites"]) {
      for (const auto& s : sites) {
        if (!(st = CheckKeys(s, path + ": sites[]", {"name", "tile_size_m"})).ok()) return st;
        SiteConfig sc;
        sc.tile_size_m = c->tile_size_m;
        Read(s, "name", &sc.name);
        Read(s, "tile_size_m", &sc.tile_size_m);
        c->sites.push_back(sc);
      }
    }
    if (const YAML::Node l = root["limits"]) {
      if (!(st = CheckKeys(l, path + ": limits",
                           {"max_message_bytes", "max_keyframes_per_upload",
                            "max_lines_per_keyframe", "max_mask_cells", "max_coordinate_m",
                            "max_radius_m", "max_known_tiles", "max_upload_queue",
                            "rate_limit_rps", "rate_limit_burst", "max_string_bytes"}))
               .ok()) {
        return st;
      }
      ServerLimits& x = c->limits;
      Read(l, "max_message_bytes", &x.max_message_bytes);
      Read(l, "max_keyframes_per_upload", &x.max_keyframes_per_upload);
      Read(l, "max_lines_per_keyframe", &x.max_lines_per_keyframe);
      Read(l, "max_mask_cells", &x.max_mask_cells);
      Read(l, "max_coordinate_m", &x.max_coordinate_m);
      Read(l, "max_radius_m", &x.max_radius_m);
      Read(l, "max_known_tiles", &x.max_known_tiles);
      Read(l, "max_upload_queue", &x.max_upload_queue);
      Read(l, "rate_limit_rps", &x.rate_limit_rps);
      Read(l, "rate_limit_burst", &x.rate_limit_burst);
      Read(l, "max_string_bytes", &x.max_string_bytes);
    }
    if (const YAML::Node m = root["merge"]) {
      if (!(st = CheckKeys(m, path + ": merge",
                           {"max_vote_log_odds", "max_log_odds", "publish_log_odds",
                            "miss_log_odds", "remove_log_odds", "min_observed_fraction",
                            "min_observed_length_m", "register_keyframes", "registration_min_overlap",
                            "registration_max_chi2", "geometry_memory_uploads"}))
               .ok()) {
        return st;
      }
      MergeOptions& o = c->merge;
      Read(m, "max_vote_log_odds", &o.max_vote_log_odds);
      Read(m, "max_log_odds", &o.max_log_odds);
      Read(m, "publish_log_odds", &o.publish_log_odds);
      Read(m, "miss_log_odds", &o.miss_log_odds);
      Read(m, "remove_log_odds", &o.remove_log_odds);
      Read(m, "min_observed_fraction", &o.min_observed_fraction);
      Read(m, "min_observed_length_m", &o.min_observed_length_m);
      Read(m, "register_keyframes", &o.register_keyframes);
      Read(m, "registration_min_overlap", &o.registration_min_overlap);
      Read(m, "registration_max_chi2", &o.registration_max_chi2);
      Read(m, "geometry_memory_uploads", &o.geometry_memory_uploads);
    }
  } catch (const YAML::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", e.what()));
  }
  return CheckServerValues(*c, path);
}

}  // namespace lessmap::server
