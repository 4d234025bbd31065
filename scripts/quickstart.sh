#!/usr/bin/env bash
# README command 1: install what is missing, build, bake an example cloud and render it.
#   scripts/quickstart.sh [TEMPLATE]   (default examples/cumulus_humilis.json)
# Writes out/<name>.vdb and out/<name>.png.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scripts/install-deps.sh
scripts/build.sh >/dev/null
template="${1:-examples/cumulus_humilis.json}"
name=$(basename "$template" .json)
mkdir -p out
build/bake/cloudbake "$template" -o "out/$name.vdb"
build/render/cloudrender "out/$name.vdb" -o "out/$name.png"
echo "quickstart: open out/$name.png (grid: out/$name.vdb)"
