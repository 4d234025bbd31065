"""Inside Blender: a weather map painted on the editor's ground plane and baked.
    blender -b --factory-startup --python-exit-code 1 -P editor_weather_checks.py -- JOB.json
JOB.json (written by test_editor_weather.py): {"python_dir", "cloudbake", "template", "work"}.
Paints the plane's top half (Blender +y, cloudbake −z) with coverage 0.5 and leaves the rest
clear, bakes through cloudbake.weather_bake, and writes {"vdb", "area"} to work/weather.json.
"""
import json
import os
import sys

import bpy

with open(sys.argv[sys.argv.index("--") + 1]) as _f:
    job = json.load(_f)
sys.path.insert(0, job["python_dir"])
os.environ["PATH"] = os.path.dirname(job["cloudbake"]) + os.pathsep + os.environ.get("PATH", "")
import cloudbake_blender  # noqa: E402
from cloudbake_blender import editor  # noqa: E402

cloudbake_blender.register()
# The sidebar panel that offers the plane, the painting and the bake is registered.
assert hasattr(bpy.types, "VIEW3D_PT_cloudbake_weather"), "no weather map panel"
for ob in list(bpy.data.objects):
    bpy.data.objects.remove(ob, do_unlink=True)

coll = editor.import_template(bpy.context, job["template"])
N = 16
assert bpy.ops.cloudbake.weather_plane_add(size=20000.0, resolution=N, templates=coll.name, seed=3) == {"FINISHED"}
plane = editor.weather.weather_planes(bpy.context.scene)[0]
image = editor.weather.map_image(plane)
px = []
for row in range(N):  # Blender's rows run from the bottom (v = 0, −y) up
    for col in range(N):
        red = 0.5 if row >= N // 2 else 0.0
        px += [red, 0.0, 0.0, 1.0]
image.pixels[:] = px
out = os.path.join(job["work"], "weather.vdb")
assert bpy.ops.cloudbake.weather_bake(filepath=out, voxel_size=60.0) == {"FINISHED"}, "the bake failed"
baked = [o for o in bpy.data.objects if o.type == "VOLUME"]
assert len(baked) == 1, "expected the baked sky as one volume object, found %d" % len(baked)
# Baking again replaces the grid's object instead of adding one.
assert bpy.ops.cloudbake.weather_bake(filepath=out, voxel_size=60.0) == {"FINISHED"}
assert len([o for o in bpy.data.objects if o.type == "VOLUME"]) == 1, "a second bake left the first grid"
with open(os.path.join(job["work"], "weather.json"), "w") as f:
    json.dump({"vdb": out, "area": [-10000.0, -10000.0, 10000.0, 10000.0]}, f)
