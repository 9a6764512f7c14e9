#!/usr/bin/env bash
# The test command: installs what is missing, builds, and runs every test with CTest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/deploy/build.sh"
build="${LESSMAP_BUILD_DIR:-$root/build}"
cd "$build"
ctest --output-on-failure -j "${LESSMAP_JOBS:-$(nproc)}" "$@"
