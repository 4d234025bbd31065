"""Inside Blender: checks of the cloudbake add-on, written as a JSON list of results.

    blender -b --factory-startup --python-exit-code 1 -P addon_checks.py -- SPEC.json

SPEC.json: {"python_dir", "sequence_first" (cloud_0001.vdb of a 3-file --variations
bake), "foreign" (a pyopenvdb grid without cloudbake metadata), "foreign_translation",
"foreign_voxel", "foreign_index_min", "foreign_index_max", "not_vdb", "scene",
"bad_scene", "results"}. test_addon.py states what each check means.
"""
import json
import math
import os
import sys

import bpy
from mathutils import Vector

spec = json.load(open(sys.argv[sys.argv.index("--") + 1]))
sys.path.insert(0, spec["python_dir"])
import cloudbake_blender  # noqa: E402

results = []


def check(name, ok, detail=""):
    results.append({"name": name, "ok": bool(ok), "detail": str(detail)})


def close(a, b, tol):
    return all(abs(x - y) <= tol for x, y in zip(a, b))


def active():
    return bpy.context.view_layer.objects.active


def clear():
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob, do_unlink=True)


cloudbake_blender.register()
draw_funcs = [f.__name__ for f in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()]
check("File > Import menu has the cloudbake entries", "_menu_import" in draw_funcs, draw_funcs)

# 1. A baked --variations sequence, imported with kappa 0.02 /m and scale 0.001 (km).
clear()
seq_dir = os.path.dirname(spec["sequence_first"])
r = bpy.ops.import_scene.cloudbake_vdb(filepath=spec["sequence_first"], kappa=0.02,
                                       scale=0.001)
ob = active()
vol = ob.data
check("import operator finishes", r == {"FINISHED"}, r)
grids_after_import = [g.name for g in vol.grids]  # what the grid list panel shows
check("sequence: is_sequence with 3 frames", vol.is_sequence and vol.frame_duration == 3,
      (vol.is_sequence, vol.frame_duration))
frames = []
for f in (1, 2, 3):
    bpy.context.scene.frame_set(f)
    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    frames.append(os.path.basename(ev.data.grids.frame_filepath))
check("sequence: frame f reads cloud_000f.vdb",
      frames == ["cloud_0001.vdb", "cloud_0002.vdb", "cloud_0003.vdb"], frames)
bpy.context.scene.frame_set(1)
check("cloudbake grid rotated +90 deg about X", close(ob.rotation_euler, (math.pi / 2, 0, 0),
                                                    1e-6), tuple(ob.rotation_euler))
check("object scale is the metres-to-units scale", close(ob.scale, (0.001,) * 3, 1e-9),
      tuple(ob.scale))
mat = vol.materials[0]
pv = next((n for n in mat.node_tree.nodes if n.type == "PRINCIPLED_VOLUME"), None)
check("material is a Principled Volume", pv is not None)
check("density multiplier = kappa / scale = 20 per scene unit",
      abs(pv.inputs["Density"].default_value - 20.0) < 1e-4, pv.inputs["Density"].default_value)
check("material reads the density grid", pv.inputs["Density Attribute"].default_value
      == "density")
check("white scattering colour", close(pv.inputs["Color"].default_value, (1, 1, 1, 1), 1e-6))
check("render precision FULL, space WORLD",
      (vol.render.precision, vol.render.space) == ("FULL", "WORLD"),
      (vol.render.precision, vol.render.space))
ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
check("Blender sees a density grid (original after import, evaluated volume)",
      "density" in grids_after_import and "density" in [g.name for g in ev.data.grids],
      (grids_after_import, [g.name for g in ev.data.grids]))
vs = ob["cloudbake_voxel_size"]
# -1/2 voxel on each index axis, rotated to z-up, scaled: (-v/2, +v/2, -v/2) * scale.
check("half-voxel shift: location = scale * R_x(90) (-v/2, -v/2, -v/2)",
      close(ob.location, (-0.5 * vs * 0.001, 0.5 * vs * 0.001, -0.5 * vs * 0.001), 1e-6 * vs * 0.001),
      tuple(ob.location))
check("metadata read with pyopenvdb inside Blender",
      ob.get("cloudbake_metadata_reader") == "pyopenvdb", ob.get("cloudbake_metadata_reader"))

# 2. The same file without sequence detection.
clear()
bpy.ops.import_scene.cloudbake_vdb(filepath=spec["sequence_first"], sequence=False)
check("sequence=False imports one file", not active().data.is_sequence)

# 3. The pure-Python metadata reader gives the same import.
clear()
os.environ["CLOUDBAKE_PURE_VDB_READER"] = "1"
bpy.ops.import_scene.cloudbake_vdb(filepath=spec["sequence_first"], sequence=False)
del os.environ["CLOUDBAKE_PURE_VDB_READER"]
ob = active()
check("pure-Python reader used when asked", ob.get("cloudbake_metadata_reader") == "pure-python",
      ob.get("cloudbake_metadata_reader"))
check("pure-Python reader finds the cloudbake metadata (upright import)",
      ob.get("cloudbake_version") and close(ob.rotation_euler, (math.pi / 2, 0, 0), 1e-6),
      (ob.get("cloudbake_version"), tuple(ob.rotation_euler)))

# 4. A foreign grid (no cloudbake metadata) imports as it is.
clear()
bpy.ops.import_scene.cloudbake_vdb(filepath=spec["foreign"])
ob = active()
bpy.context.view_layer.update()
check("foreign grid: no rotation, no shift", close(ob.rotation_euler, (0, 0, 0), 1e-9)
      and close(ob.location, (0, 0, 0), 1e-9), (tuple(ob.rotation_euler), tuple(ob.location)))
corners = [ob.matrix_world @ Vector(c) for c in ob.bound_box]
t, v = spec["foreign_translation"], spec["foreign_voxel"]
lo = [t[i] + v * (math.floor(spec["foreign_index_min"][i] / 8) * 8) for i in range(3)]
hi = [t[i] + v * (math.floor(spec["foreign_index_max"][i] / 8) * 8 + 7) for i in range(3)]
got_lo = [min(c[i] for c in corners) for i in range(3)]
got_hi = [max(c[i] for c in corners) for i in range(3)]
check("foreign grid: world box is the grid's leaf box through its own transform",
      close(got_lo, lo, 1e-4 * v) and close(got_hi, hi, 1e-4 * v), (got_lo, got_hi, lo, hi))

# 5. A file that is not a VDB is refused with its name in the message.
clear()
try:
    bpy.ops.import_scene.cloudbake_vdb(filepath=spec["not_vdb"])
    check("a text file named .vdb is refused", False, "operator finished")
except RuntimeError as e:
    check("a text file named .vdb is refused", spec["not_vdb"] in str(e), e)
check("nothing imported from the refused file", len(bpy.data.objects) == 0,
      [o.name for o in bpy.data.objects])

# 6. Scene operator: camera, sun, world (values in test_addon.py's scene file).
clear()
r = bpy.ops.import_scene.cloudbake_scene(filepath=spec["scene"])
bpy.context.view_layer.update()
scene = bpy.context.scene
cam = scene.camera
check("scene operator finishes with a camera", r == {"FINISHED"} and cam is not None, r)
pos = spec["scene_camera"]["position"]
look = spec["scene_camera"]["look_at"]
check("camera position converted y-up -> z-up (x, -z, y)",
      close(cam.matrix_world.translation, (pos[0], -pos[2], pos[1]), 1e-3),
      tuple(cam.matrix_world.translation))
view = -(cam.matrix_world.to_3x3() @ Vector((0, 0, 1)))
want = (Vector((look[0], -look[2], look[1])) - Vector((pos[0], -pos[2], pos[1]))).normalized()
check("camera looks at look_at", close(view, want, 1e-6), (tuple(view), tuple(want)))
cam_up = cam.matrix_world.to_3x3() @ Vector((0, 1, 0))
check("camera up is Blender's +z side", cam_up.z > 0.9, tuple(cam_up))
check("vertical fov with sensor fit VERTICAL",
      cam.data.sensor_fit == "VERTICAL"
      and abs(math.degrees(cam.data.angle_y) - spec["scene_camera"]["fov"]) < 1e-4,
      (cam.data.sensor_fit, math.degrees(cam.data.angle_y)))
check("resolution from the scene file",
      (scene.render.resolution_x, scene.render.resolution_y)
      == tuple(spec["scene_camera"]["resolution"]),
      (scene.render.resolution_x, scene.render.resolution_y))
sun = next((o for o in scene.objects if o.type == "LIGHT" and o.data.type == "SUN"), None)
d = spec["scene_sun"]["direction"]
towards = Vector((d[0], -d[2], d[1])).normalized()
shine = (sun.matrix_world.to_3x3() @ Vector((0, 0, -1))).normalized() if sun else None
check("sun shines from sun.direction (converted to z-up)",
      sun is not None and close(shine, -towards, 1e-6), (shine, tuple(towards)))
check("sun colour and strength", sun is not None
      and close(sun.data.color, spec["scene_sun"]["color"], 1e-6)
      and abs(sun.data.energy - spec["scene_sun"]["strength"]) < 1e-6)
mix = next((n for n in scene.world.node_tree.nodes if n.type == "MIX_RGB"), None)
check("world gradient from horizon to zenith", mix is not None
      and close(mix.inputs["Color1"].default_value[:3], spec["scene_background"]["horizon"], 1e-6)
      and close(mix.inputs["Color2"].default_value[:3], spec["scene_background"]["zenith"], 1e-6))
try:
    bpy.ops.import_scene.cloudbake_scene(filepath=spec["bad_scene"])
    check("scene without camera.position is refused", False, "operator finished")
except RuntimeError as e:
    check("scene without camera.position is refused, naming the field",
          "/camera/position" in str(e), e)

# 7. Scale: the same render in kilometres (--scale 0.001) has the same opacity, because
#    the multiplier is kappa / scale in WORLD render space (the camera scales too).
import blender_render  # noqa: E402

alpha_sums = []
for scale in ("1", "0.001"):
    out = os.path.join(os.path.dirname(spec["results"]), "scale_%s.png" % scale)
    blender_render.main([spec["sequence_first"], out, "--res", "64x43", "--samples", "8",
                         "--transparent", "--scale", scale, "--fov", "30"])
    img = bpy.data.images.load(out)
    px = img.pixels[:]
    alpha_sums.append(sum(px[3::4]))
    bpy.data.images.remove(img)
check("opacity unchanged at scale 0.001 (kappa / scale)",
      alpha_sums[0] > 10 and abs(alpha_sums[1] / alpha_sums[0] - 1) < 0.02, alpha_sums)

json.dump(results, open(spec["results"], "w"), indent=1)
