#!/usr/bin/env bash
# Install every Debian package cloudbake needs (build, tests, Blender/POV-Ray checks).
# Idempotent: does nothing when everything is already installed.
set -euo pipefail

# Each is used by something: the build (OpenVDB's headers need Boost; its FindOpenVDB
# needs boost_iostreams, blosc and zlib, also on a minbase system), the tests (vdb_print and
# vdb_tool, oiiotool, the Python modules), the sanitizer and fuzz builds (clang), the
# cross-checks (blender, povray), the tiled bake on a local Slurm cluster (slurm-wlm, munge).
PKGS=(
  build-essential cmake ninja-build
  libopenvdb-dev libboost-dev libboost-iostreams-dev libblosc-dev zlib1g-dev
  libnanovdb-dev libnanovdb-tools libtbb-dev libhwy-dev libbenchmark-dev
  libopenimageio-dev openimageio-tools
  libcli11-dev libkissfft-dev
  libgtest-dev
  libopenvdb-tools python3-openvdb python3-numpy python3-jsonschema python3-openimageio python3-pil
  python3-dev pybind11-dev python3-pytest
  clang libclang-rt-14-dev
  blender povray
  slurm-wlm munge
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
