#!/usr/bin/env bash
# README command 2: install what is missing, build, and run the whole test suite
# (unit, integration, Blender and POV-Ray cross-checks) with CTest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/install-deps.sh
scripts/build.sh
ctest --test-dir build --output-on-failure -j "${CLOUDBAKE_TEST_JOBS:-2}" "$@"
