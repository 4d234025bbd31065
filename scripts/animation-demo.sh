#!/bin/sh
# The animation pictures (docs/GUIDE.md): a growing cumulus congestus drifting in the
# wind (examples/cumulus_congestus_growing.json, a time-lapse: one frame per second of cloud
# time), baked as a 48-frame sequence, rendered with one camera, joined into a strip of six
# frames (OpenImageIO's oiiotool) and an animated GIF (Debian's ffmpeg).
#
#   scripts/animation-demo.sh [OUT_DIR]     (default out/animation; needs build/, oiiotool, ffmpeg)
#
# Writes OUT_DIR/cloud_0001.vdb … cloud_0048.vdb, OUT_DIR/frame_0001.png …, and
# docs/images/animation_strip.png and docs/images/animation.gif.
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$here/out/animation}
bake=$here/build/bake/cloudbake
render=$here/build/render/cloudrender
for tool in oiiotool ffmpeg; do
    command -v $tool >/dev/null || { echo "animation-demo.sh: $tool is missing (apt-get install openimageio-tools ffmpeg)" >&2; exit 1; }
done
[ -x "$bake" ] && [ -x "$render" ] || { echo "animation-demo.sh: build first (scripts/build.sh)" >&2; exit 1; }
mkdir -p "$out" "$here/docs/images"

"$bake" "$here/examples/cumulus_congestus_growing.json" -o "$out/cloud.vdb" --frames 1-48 --quiet
"$render" "$out/cloud_####.vdb" -o "$out/frame_####.png" --res 240x160 --quiet

# The strip: frames 1, 10, 19, 28, 37, 46 (every 9 s of cloud time), side by side.
oiiotool "$out/frame_0001.png" "$out/frame_0010.png" "$out/frame_0019.png" "$out/frame_0028.png" \
    "$out/frame_0037.png" "$out/frame_0046.png" --mosaic:pad=2 6x1 -o "$here/docs/images/animation_strip.png"

# The movie: 48 frames at 12 frames per second, one 128-colour palette for the whole clip.
ffmpeg -loglevel error -y -framerate 12 -i "$out/frame_%04d.png" \
    -vf "split[a][b];[a]palettegen=max_colors=128:stats_mode=full[p];[b][p]paletteuse=dither=bayer:bayer_scale=3" \
    -loop 0 "$here/docs/images/animation.gif"
ls -l "$here/docs/images/animation_strip.png" "$here/docs/images/animation.gif"
