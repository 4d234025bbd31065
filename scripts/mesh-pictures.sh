#!/usr/bin/env bash
# Makes docs/images/meshes.png: examples/torus.json (a mesh alone) and
# examples/mesh_turrets.json (the same mesh body with three ellipsoid turrets), baked at
# 10 m and rendered by cloudrender from the same camera, side by side.
#   scripts/mesh-pictures.sh [BUILD_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${1:-$root/build}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for name in torus mesh_turrets; do
    "$build/bake/cloudbake" "$root/examples/$name.json" --voxel-size 10 -o "$tmp/$name.vdb" -q
    "$build/render/cloudrender" "$tmp/$name.vdb" --camera 0,3000,3300 --look-at 0,1450,0 --fov 40 --res 640x400 \
        -o "$tmp/$name.png" -q
done
/usr/bin/python3 - "$tmp" "$root/docs/images/meshes.png" <<'PY'
import sys
import numpy as np
import OpenImageIO as oiio
tmp, out = sys.argv[1:]
a, b = (np.asarray(oiio.ImageBuf(f"{tmp}/{n}.png").get_pixels(oiio.UINT8)) for n in ("torus", "mesh_turrets"))
img = np.concatenate([a, np.full((a.shape[0], 4, a.shape[2]), 255, np.uint8), b], axis=1)
buf = oiio.ImageBuf(oiio.ImageSpec(img.shape[1], img.shape[0], img.shape[2], oiio.UINT8))
buf.set_pixels(oiio.ROI(), img)
buf.write(out)
PY
echo "wrote $root/docs/images/meshes.png"
