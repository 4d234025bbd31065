#!/usr/bin/env bash
# Makes docs/images/editor_views.png in the style of the thesis's figure 2.9: a template
# opened in the add-on's editor, seen from the side, the front, the top and in
# perspective (Blender Workbench, the ellipsoid empties drawn as spheres), next to the
# cloud cloudbake bakes from it (cloudrender).
#   scripts/editor-picture.sh [TEMPLATE] [BUILD_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
template="${1:-$root/examples/cumulus_congestus.json}"
build="${2:-$root/build}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cat > "$tmp/views.py" <<'PY'
import math, sys
import bpy
from mathutils import Vector
argv = sys.argv[sys.argv.index("--") + 1:]
python_dir, template, out = argv
sys.path.insert(0, python_dir)
import cloudbake_blender
from cloudbake_blender import editor
cloudbake_blender.register()
for ob in list(bpy.data.objects):
    bpy.data.objects.remove(ob, do_unlink=True)
bpy.ops.cloudbake.template_import(filepath=template)
coll = bpy.context.scene.cloudbake_active_template
obs = editor._ellipsoids(coll)
# Empties do not render: a shaded sphere per ellipsoid for the picture.
for ob in obs:
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=1.0, location=ob.location)
    s = bpy.context.active_object
    s.scale = ob.scale
lo = Vector([min(o.location[k] - o.scale[k] for o in obs) for k in range(3)])
hi = Vector([max(o.location[k] + o.scale[k] for o in obs) for k in range(3)])
c, ext = (lo + hi) / 2, max(hi - lo)
scene = bpy.context.scene
scene.render.engine = "BLENDER_WORKBENCH"
scene.display.shading.light = "STUDIO"
scene.display.shading.color_type = "SINGLE"
scene.display.shading.single_color = (0.85, 0.87, 0.92)
scene.display.shading.show_cavity = True
scene.render.resolution_x, scene.render.resolution_y = 320, 240
scene.render.film_transparent = False
scene.world = bpy.data.worlds.new("w")
scene.world.color = (0.2, 0.22, 0.26)
cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
scene.collection.objects.link(cam)
scene.camera = cam
views = {"side": (Vector((1, 0, 0)), True), "front": (Vector((0, -1, 0)), True),
         "top": (Vector((0, 0, 1)), True), "perspective": (Vector((1, -1.3, 0.8)).normalized(), False)}
for name, (d, ortho) in views.items():
    cam.data.type = "ORTHO" if ortho else "PERSP"
    cam.data.ortho_scale = ext * 1.1 * 320 / 240
    cam.data.lens = 50
    cam.data.clip_start, cam.data.clip_end = ext * 0.01, ext * 20
    cam.location = c + d * ext * (3.0 if not ortho else 4.0)
    up = Vector((0, 1, 0)) if name == "top" else Vector((0, 0, 1))
    cam.rotation_euler = (c - cam.location).to_track_quat("-Z", "Y" if name != "top" else "Y").to_euler()
    if name == "top":
        cam.rotation_euler = (0, 0, 0)
    scene.render.filepath = "%s_%s.png" % (out, name)
    bpy.ops.render.render(write_still=True)
PY
blender -b --factory-startup -P "$tmp/views.py" -- "$root/python" "$template" "$tmp/view" >/dev/null 2>&1
"$build/bake/cloudbake" "$template" -o "$tmp/cloud.vdb" -q
"$build/render/cloudrender" "$tmp/cloud.vdb" -o "$tmp/cloud.png" --res 320x240 -q
/usr/bin/python3 - "$tmp" "$root/docs/images/editor_views.png" <<'PY'
import sys
from PIL import Image, ImageDraw
tmp, out = sys.argv[1], sys.argv[2]
names = ["side", "front", "top", "perspective"]
tiles = [Image.open(f"{tmp}/view_{n}.png").convert("RGB") for n in names] + [Image.open(f"{tmp}/cloud.png").convert("RGB")]
labels = names + ["baked (cloudrender)"]
W, H = 320, 240
sheet = Image.new("RGB", (3 * W + 8, 2 * H + 4), (255, 255, 255))
pos = [(0, 0), (W + 4, 0), (0, H + 4), (W + 4, H + 4), (2 * (W + 4), (H + 4) // 2)]
for t, l, p in zip(tiles, labels, pos):
    d = ImageDraw.Draw(t)
    d.text((6, 6), l, fill=(255, 255, 255))
    sheet.paste(t, p)
sheet.save(out, optimize=True)
PY
echo "wrote $root/docs/images/editor_views.png"
