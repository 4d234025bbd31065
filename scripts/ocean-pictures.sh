#!/usr/bin/env bash
# Makes the three-renderer sea picture (docs/images/ocean_three_renderers.png): cumulus humilis
# (baked at 20 m) over one sea — cloudrender, POV-Ray 3.7 (cloudrender --export-pov: the tile's
# heights as its normal) and Cycles (the add-on: the tile's slopes as the plane's normal) — in
# the view of the sea cross-check (tests/crosscheck/crosscheck.py, sea_scene: 20 m above a 4 m/s
# sea, 8 degrees down, the sun behind the camera), 360x225, each tile labelled.
#   scripts/ocean-pictures.sh [BUILD_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="${1:-$root/build}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$build/bake/cloudbake" "$root/examples/cumulus_humilis.json" -o "$tmp/cloud.vdb" --voxel-size 20 -q
/usr/bin/python3 - "$tmp" "$root" <<'PY'
import sys
tmp, root = sys.argv[1:]
sys.path.insert(0, root + "/tests/crosscheck")
import crosscheck
crosscheck.SEA_RES = (360, 225)
crosscheck.sea_scene(crosscheck.grid_info(tmp + "/cloud.vdb"), tmp + "/sea.json", 1)
PY
"$build/render/cloudrender" "$tmp/cloud.vdb" --scene "$tmp/sea.json" --shadows off -o "$tmp/cloudrender.png" -q
"$build/render/cloudrender" "$tmp/cloud.vdb" --scene "$tmp/sea.json" --export-pov "$tmp/sea.pov" -q
(cd "$tmp" && povray -D +Isea.pov +Opovray.png +W360 +H225 +A0.1 -V >/dev/null 2>&1)
blender -b --factory-startup -P "$root/python/blender_render.py" -- "$tmp/cloud.vdb" "$tmp/cycles.png" \
    --scene "$tmp/sea.json" --samples 64 >/dev/null 2>&1
/usr/bin/python3 - "$tmp" "$root/docs/images/ocean_three_renderers.png" <<'PY'
import sys
from PIL import Image, ImageDraw
tmp, out = sys.argv[1:]
names = ("cloudrender", "povray", "cycles")
labels = ("cloudrender", "POV-Ray 3.7 (--export-pov)", "Cycles (the add-on), 64 spp")
tiles = [Image.open(f"{tmp}/{n}.png").convert("RGB") for n in names]
w, h = tiles[0].size
sheet = Image.new("RGB", (3 * w + 8, h), (255, 255, 255))
for i, (t, label) in enumerate(zip(tiles, labels)):
    ImageDraw.Draw(t).text((6, 4), label, fill=(0, 0, 0))
    sheet.paste(t, (i * (w + 4), 0))
sheet.save(out, optimize=True)
PY
echo "ocean-pictures: wrote $root/docs/images/ocean_three_renderers.png" >&2
