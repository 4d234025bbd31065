#!/usr/bin/env bash
# Install every Debian package cloudbake needs (build, tests, Blender/POV-Ray checks).
# Idempotent: does nothing when everything is already installed.
set -euo pipefail

PKGS=(
  build-essential cmake ninja-build pkg-config git
  libopenvdb-dev libboost-dev libboost-iostreams-dev libblosc-dev zlib1g-dev
  libnanovdb-dev libtbb-dev libhwy-dev libbenchmark-dev
  libopenimageio-dev openimageio-tools
  libcli11-dev nlohmann-json3-dev
  libgtest-dev googletest
  libopenvdb-tools python3-openvdb python3-numpy python3-jsonschema python3-pil python3-openimageio
  clang libclang-rt-14-dev
  blender povray
  zip
)

missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing ${missing[*]}" >&2
SUDO=""
[ "$(id -u)" = 0 ] || SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
