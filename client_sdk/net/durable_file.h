// Crash-safe small files for the tile cache and the upload queue: write to a temporary in the
// same directory, fsync it, rename over the target, fsync the directory. A reader sees the
// old file or the new one, never a torn one. Thread safety: pure functions (callers serialize
// writers of the same path).
#pragma once

#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace lessmap::net {

// `sync` = false skips the fsyncs (tests, tmpfs); the rename is still atomic.
absl::Status WriteFileAtomic(const std::string& path, std::string_view bytes, bool sync = true);
absl::StatusOr<std::string> ReadWholeFile(const std::string& path);
// Removes `path` (missing is fine) and fsyncs its directory when `sync`.
absl::Status RemoveFileDurable(const std::string& path, bool sync = true);

}  // namespace lessmap::net
