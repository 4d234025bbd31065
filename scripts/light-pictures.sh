#!/usr/bin/env bash
# Makes docs/GUIDE.md's light pictures, the Cycles EXRs put through cloudrender's exposure and tone
# curve:
#  - four-way (docs/images/light_four_way.png): the shadow demo scene rendered ontogenetic
#    without shadows, with cast shadows, physical, and by Blender's Cycles (256 samples, 32
#    volume bounces, the same κ, sun, sky, g and albedo);
#  - congestus (docs/images/light_congestus_reference.png): a congestus at κ 0.05, albedo 1,
#    g 0.69 (scripts/light-congestus.json, 320x214) ontogenetic, physical, --lighting
#    reference at 256 spp and Cycles at 128 samples and 128 volume bounces (about 2 CPU minutes).
#   scripts/light-pictures.sh [BUILD_DIR] [four-way|congestus|all]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${1:-$root/build}"
which="${2:-all}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# cloudrender's toneMap (render/src/shading.cpp) on an EXR: 2^exposure, a soft shoulder above
# 0.8, sRGB.   tonemap IN.exr OUT.png EXPOSURE
tonemap() {
    /usr/bin/python3 - "$@" <<'PY'
import sys
import numpy as np
import OpenImageIO as oiio
from PIL import Image
src, out, exposure = sys.argv[1], sys.argv[2], float(sys.argv[3])
px = np.asarray(oiio.ImageBuf(src).get_pixels(oiio.FLOAT))[..., :3]
v = np.maximum(px, 0) * 2.0 ** exposure
v = np.where(v <= 0.8, v, 0.8 + 0.2 * (1 - np.exp(-(v - 0.8) / 0.2)))
srgb = np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)
Image.fromarray((np.clip(srgb, 0, 1) * 255 + 0.5).astype(np.uint8)).save(out)
PY
}

# A row of labelled PNGs.   row OUT.png FILE LABEL [FILE LABEL ...]
row() {
    /usr/bin/python3 - "$@" <<'PY'
import sys
from PIL import Image, ImageDraw
out, rest = sys.argv[1], sys.argv[2:]
tiles = []
for f, label in zip(rest[::2], rest[1::2]):
    t = Image.open(f).convert("RGB")
    ImageDraw.Draw(t).text((6, 4), label, fill=(0, 0, 0))
    tiles.append(t)
w, h = tiles[0].size
sheet = Image.new("RGB", (len(tiles) * w, h), (255, 255, 255))
for i, t in enumerate(tiles):
    sheet.paste(t, (i * w, 0))
sheet.save(out, optimize=True)
PY
}

congestus() {
    local scene="$root/scripts/light-congestus.json" out="$root/docs/images/light_congestus_reference.png"
    "$build/bake/cloudbake" "$scene" -o "$tmp/cg.vdb" --voxel-size 40 -q
    "$build/render/cloudrender" "$tmp/cg.vdb" --scene "$scene" --lighting ontogenetic -o "$tmp/cg_onto.png" -q
    "$build/render/cloudrender" "$tmp/cg.vdb" --scene "$scene" --lighting physical -o "$tmp/cg_phys.png" -q
    "$build/render/cloudrender" "$tmp/cg.vdb" --scene "$scene" --lighting reference --spp 256 -o "$tmp/cg_ref.png" -q
    blender -b --factory-startup -P "$root/python/blender_render.py" -- "$tmp/cg.vdb" "$tmp/cg_cycles.exr" \
        --scene "$scene" --samples 128 --volume-bounces 128 --anisotropy 0.691786 --albedo 1 >/dev/null 2>&1
    tonemap "$tmp/cg_cycles.exr" "$tmp/cg_cycles.png" 0
    row "$out" "$tmp/cg_onto.png" "ontogenetic" "$tmp/cg_phys.png" "--lighting physical" \
        "$tmp/cg_ref.png" "--lighting reference, 256 spp" "$tmp/cg_cycles.png" "Cycles, 128 spp, 128 bounces"
    echo "wrote $out"
}

if [ "$which" = congestus ] || [ "$which" = all ]; then congestus; fi
[ "$which" = four-way ] || [ "$which" = all ] || exit 0
scene="$root/examples/shadow_demo.json"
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
