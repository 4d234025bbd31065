#!/usr/bin/env bash
# Makes docs/GUIDE.md's four-way light picture (docs/images/light_four_way.png): the shadow
# demo scene rendered ontogenetic without shadows, with cast shadows, physical, and by
# Blender's Cycles (256 samples, 32 volume bounces, the same κ, sun, sky, g and albedo),
# the Cycles EXR put through cloudrender's exposure and tone curve.
#   scripts/light-pictures.sh [BUILD_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${1:-$root/build}"
scene="$root/examples/shadow_demo.json"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$build/bake/cloudbake" "$scene" -o "$tmp/demo.vdb" -q
"$build/render/cloudrender" "$tmp/demo.vdb" --scene "$scene" --shadows off -o "$tmp/off.png" -q
"$build/render/cloudrender" "$tmp/demo.vdb" --scene "$scene" -o "$tmp/shadows.png" -q
"$build/render/cloudrender" "$tmp/demo.vdb" --scene "$scene" --lighting physical -o "$tmp/physical.png" -q
blender -b --factory-startup -P "$root/python/blender_render.py" -- "$tmp/demo.vdb" "$tmp/cycles.exr" \
    --scene "$scene" --samples 256 --volume-bounces 32 --anisotropy 0.691786 --albedo 0.99 >/dev/null 2>&1
/usr/bin/python3 - "$tmp" "$scene" "$root/docs/images/light_four_way.png" <<'PY'
import json, sys
import numpy as np
import OpenImageIO as oiio
from PIL import Image, ImageDraw
tmp, scene, out = sys.argv[1:]
exposure = json.load(open(scene)).get("shading", {}).get("exposure", 0.0)
px = np.asarray(oiio.ImageBuf(f"{tmp}/cycles.exr").get_pixels(oiio.FLOAT))[..., :3]
# cloudrender's toneMap (render/src/shading.cpp): 2^exposure, a soft shoulder above 0.8, sRGB.
v = np.maximum(px, 0) * 2.0 ** exposure
v = np.where(v <= 0.8, v, 0.8 + 0.2 * (1 - np.exp(-(v - 0.8) / 0.2)))
srgb = np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)
Image.fromarray((np.clip(srgb, 0, 1) * 255 + 0.5).astype(np.uint8)).save(f"{tmp}/cycles.png")
names = ("off", "shadows", "physical", "cycles")
labels = ("ontogenetic, --shadows off", "ontogenetic (cast shadows)", "--lighting physical", "Cycles, 256 spp, 32 bounces")
tiles = [Image.open(f"{tmp}/{n}.png").convert("RGB") for n in names]
w, h = tiles[0].size
sheet = Image.new("RGB", (2 * w, 2 * h), (255, 255, 255))
for i, (t, label) in enumerate(zip(tiles, labels)):
    ImageDraw.Draw(t).text((6, 4), label, fill=(0, 0, 0))
    sheet.paste(t, ((i % 2) * w, (i // 2) * h))
sheet.save(out, optimize=True)
PY
echo "wrote $root/docs/images/light_four_way.png"
