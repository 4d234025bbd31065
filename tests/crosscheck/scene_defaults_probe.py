"""Inside Blender: what the add-on sets up from scene files, read back from Blender and
written as JSON for test_scene_format.py (all vectors converted back to cloudbake's
y-up world).

    blender -b --factory-startup --python-exit-code 1 -P scene_defaults_probe.py -- JOB.json

JOB.json: {"python_dir", "vdb" (a baked cloud, imported first so a camera without a
position has something to frame), "scenes": {name: scene file}, "render_out" (a PNG
path for blender_render.py without a scene file), "results"}.
"""
import json
import math
import sys

import bpy
from mathutils import Vector

with open(sys.argv[sys.argv.index("--") + 1]) as _f:
    spec = json.load(_f)
sys.path.insert(0, spec["python_dir"])
import cloudbake_blender  # noqa: E402
import blender_render  # noqa: E402

cloudbake_blender.register()


def yup(v):
    """Blender z-up (x, y, z) -> cloudbake y-up (x, z, -y)."""
    return [v[0], v[2], -v[1]]


def read_back(scene):
    cam = scene.camera
    m = cam.matrix_world.to_3x3()
    sun = next(o for o in scene.objects if o.type == "LIGHT" and o.data.type == "SUN")
    nodes = scene.world.node_tree.nodes
    mix = next((n for n in nodes if n.bl_idname == "ShaderNodeMix"), None)
    bg = next(n for n in nodes if n.type == "BACKGROUND")
    world = {"color": list(bg.inputs["Color"].default_value)[:3]} if mix is None else {
        "horizon": list(next(s for s in mix.inputs if s.name == "A" and s.type == "RGBA")
                        .default_value)[:3],
        "zenith": list(next(s for s in mix.inputs if s.name == "B" and s.type == "RGBA")
                       .default_value)[:3]}
    return {
        "camera": {"position": yup(cam.matrix_world.translation),
                   "forward": yup(m @ Vector((0, 0, -1))),
                   "up": yup(m @ Vector((0, 1, 0))), "right": yup(m @ Vector((1, 0, 0))),
                   "fov": math.degrees(cam.data.angle_y), "sensor_fit": cam.data.sensor_fit,
                   "resolution": [scene.render.resolution_x, scene.render.resolution_y]},
        "sun": {"towards": yup(sun.matrix_world.to_3x3() @ Vector((0, 0, 1))),
                "color": list(sun.data.color), "strength": sun.data.energy},
        "world": world,
    }


results = {}
for name, path in sorted(spec["scenes"].items()):
    blender_render.clear_scene()
    bpy.ops.import_scene.cloudbake_vdb(filepath=spec["vdb"], sequence=False)
    r = bpy.ops.import_scene.cloudbake_scene(filepath=path)
    bpy.context.view_layer.update()
    results[name] = dict(read_back(bpy.context.scene), result=sorted(r))

# blender_render.py without a scene file or camera flags: the schema's defaults too.
blender_render.main([spec["vdb"], spec["render_out"], "--samples", "1", "--threads", "2"])
bpy.context.view_layer.update()
ob = next(o for o in bpy.data.objects if o.type == "VOLUME")
results["blender_render"] = dict(read_back(bpy.context.scene),
                                 density=ob.data.materials[0].node_tree.nodes[
                                     "Principled Volume"].inputs["Density"].default_value,
                                 kappa=ob.cloudbake.kappa)
# The import operator's and the live settings' kappa defaults.
op = bpy.ops.import_scene.cloudbake_vdb.get_rna_type().properties
results["defaults"] = {"operator_kappa": op["kappa"].default,
                       "live_kappa": bpy.types.Object.bl_rna.properties["cloudbake"]
                       .fixed_type.properties["kappa"].default}
with open(spec["results"], "w") as f:
    json.dump(results, f, indent=1)
