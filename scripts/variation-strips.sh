#!/usr/bin/env bash
# docs/GUIDE.md's variation strips: six variations (cloudbake --variations 6, seeds 1-6) of each
# example template, rendered by cloudrender from the front (+z) and from the side (+x) with
# one camera per template, so the six can be compared.
#   scripts/variation-strips.sh [OUTDIR]   (default docs/images; needs build/ and oiiotool)
# Writes OUTDIR/variations_<name>.png, one 6x2 mosaic of 128x96 tiles per template.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=$(cd "${1:-$root/docs/images}" && pwd)
bake="$root/build/bake/cloudbake"
render="$root/build/render/cloudrender"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

for name in humilis mediocris congestus; do
  template="$root/examples/cumulus_$name.json"
  "$bake" "$template" -o "$work/$name.vdb" --variations 6 --quiet
  # One camera per view for all six: aimed at the template's box (grown by the variation's
  # half-radius moves), far enough that the box fits a 30-degree field of view.
  read -r front side look <<<"$(/usr/bin/python3 - "$template" <<'PY'
import json, math, sys
t = json.load(open(sys.argv[1]))
lo = [min(e["center"][k] - 1.6 * e["radii"][k] for e in t["ellipsoids"]) for k in range(3)]
hi = [max(e["center"][k] + 1.6 * e["radii"][k] for e in t["ellipsoids"]) for k in range(3)]
c = [(a + b) / 2 for a, b in zip(lo, hi)]
ext = max(hi[0] - lo[0], hi[2] - lo[2], (hi[1] - lo[1]) * 4 / 3)
d = 0.5 * ext / math.tan(math.radians(15)) * 0.75
f = lambda v: ",".join("%.0f" % x for x in v)
print(f([c[0], c[1], c[2] + d]), f([c[0] + d, c[1], c[2]]), f(c))
PY
)"
  tiles=()
  for view in front side; do
    cam=$front; [ "$view" = side ] && cam=$side
    for i in 1 2 3 4 5 6; do
      tile="$work/${name}_${view}_$i.png"
      "$render" "$work/${name}_000$i.vdb" -o "$tile" --res 128x96 --fov 30 --camera "$cam" --look-at "$look" --quiet
      tiles+=("$tile")
    done
  done
  oiiotool "${tiles[@]}" --mosaic:pad=2 6x2 -o "$out/variations_$name.png"
  echo "variation-strips: wrote $out/variations_$name.png"
done
