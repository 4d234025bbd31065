#!/usr/bin/env bash
# Configure (once) and build cloudbake in build/ (Release). Idempotent and fast when up to date.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${CLOUDBAKE_BUILD_DIR:-$root/build}"
jobs="${CLOUDBAKE_JOBS:-$(nproc)}"
if [ ! -f "$build/build.ninja" ]; then
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
cmake --build "$build" -j "$jobs"
