#!/usr/bin/env bash
# Makes docs/GUIDE.md's anti-aliasing and dithering pictures (docs/images/antialiasing.png,
# docs/images/dithering.png) with the real cloudbake and cloudrender.
#   scripts/antialiasing-pictures.sh [BUILD_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${1:-$root/build}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$build/bake/cloudbake" "$root/examples/cumulus_humilis.json" -o "$tmp/humilis.vdb" --voxel-size 6 -q
# A humilis far away against the sky: its silhouette is a few pixels thick.
view=(--res 320x160 --camera 0,700,16000 --look-at 0,1000,0 --fov 6 --kappa 0.04 -q)
for spp in 1 4 16; do
  "$build/render/cloudrender" "$tmp/humilis.vdb" -o "$tmp/aa$spp.png" "${view[@]}" --samples "$spp"
done
# The sky at 1920x1080 looking a little up: PNG (dithered) and EXR (linear, for the rounded version).
sky=(--res 1920x1080 --camera 0,0,0 --look-at 0,0.12,-1 --fov 40 --samples 1 --shadows off -q)
"$build/render/cloudrender" "$tmp/humilis.vdb" -o "$tmp/sky.png" "${sky[@]}"
"$build/render/cloudrender" "$tmp/humilis.vdb" -o "$tmp/sky.exr" "${sky[@]}"
/usr/bin/python3 - "$tmp" "$root/docs/images" <<'PY'
import sys
import numpy as np
import OpenImageIO as oiio
from PIL import Image, ImageDraw
tmp, out = sys.argv[1], sys.argv[2]
# Anti-aliasing: the same crop at 4x, nearest-neighbour, one ray per pixel / default / 16.
crops = []
for spp in (1, 4, 16):
    im = Image.open(f"{tmp}/aa{spp}.png").convert("RGB")
    w, h = im.size
    c = im.crop((w // 2 - 80, h // 2 - 50, w // 2 + 40, h // 2 + 10)).resize((480, 240), Image.NEAREST)
    ImageDraw.Draw(c).text((8, 8), f"--samples {spp}", fill=(0, 0, 0))
    crops.append(c)
strip = Image.new("RGB", (3 * 480 + 2 * 6, 240), (255, 255, 255))
for i, c in enumerate(crops):
    strip.paste(c, (i * 486, 0))
strip.save(f"{out}/antialiasing.png", optimize=True)
# Dithering: a horizontal band of the sky, contrast stretched x12 around its mean so that
# single codes show; rounded (left half) against cloudrender's dithered PNG (right half).
png = np.asarray(Image.open(f"{tmp}/sky.png").convert("RGB")).astype(np.float64)
buf = oiio.ImageBuf(f"{tmp}/sky.exr")
lin = np.clip(np.asarray(buf.get_pixels(oiio.FLOAT))[..., :3], 0, 1)
code = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * np.power(lin, 1 / 2.4) - 0.055) * 255
rounded = np.round(code)
y0, y1 = 80, 380
def stretch(a):
    a = a[y0:y1, 660:1260]
    m = a.mean(axis=(0, 1))
    return np.clip((a - m) * 12 + 128, 0, 255).astype(np.uint8)
both = np.concatenate([stretch(rounded), np.full((y1 - y0, 6, 3), 255, np.uint8), stretch(png)], axis=1)
im = Image.fromarray(both)
d = ImageDraw.Draw(im)
d.text((8, 8), "rounded to 8 bits", fill=(0, 0, 0))
d.text((614, 8), "cloudrender (blue-noise dithered)", fill=(0, 0, 0))
im.save(f"{out}/dithering.png", optimize=True)
PY
echo "wrote $root/docs/images/antialiasing.png and $root/docs/images/dithering.png"
