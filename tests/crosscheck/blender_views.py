"""Inside Blender: render several views of one cloud with python/blender_render.py and
report what the add-on's importer made, all in one Blender process (start-up costs
more than a 160x107 render).

    blender -b --factory-startup --python-exit-code 1 -P blender_views.py -- JOBS.json

JOBS.json: {"python_dir": ".../python", "jobs": [[argv of blender_render.py], ...],
            "import": "cloud.vdb", "report": "report.json"}
The report holds each job's time and, for the import made through the operator
(bpy.ops.import_scene.cloudbake_vdb), the grid names, the world bounding box of the
object, its rotation, and the material's settings.
"""
import json
import sys
import time

import bpy
from mathutils import Vector

spec = json.load(open(sys.argv[sys.argv.index("--") + 1]))
sys.path.insert(0, spec["python_dir"])
import blender_render  # noqa: E402

report = {"jobs": []}
for argv in spec["jobs"]:
    t0 = time.time()
    blender_render.main(argv)
    report["jobs"].append({"argv": argv, "seconds": time.time() - t0})

# The import as a user makes it, through the registered operator.
blender_render.clear_scene()
result = bpy.ops.import_scene.cloudbake_vdb(filepath=spec["import"])
ob = bpy.context.view_layer.objects.active
bpy.context.view_layer.update()
corners = [ob.matrix_world @ Vector(c) for c in ob.bound_box]
vol = ob.data
mat = vol.materials[0]
pv = next(n for n in mat.node_tree.nodes if n.type == "PRINCIPLED_VOLUME")
report["import"] = {
    "result": sorted(result),
    "grids": [g.name for g in vol.grids],
    "grid_types": [g.data_type for g in vol.grids],
    "world_bbox_min": [min(c[i] for c in corners) for i in range(3)],
    "world_bbox_max": [max(c[i] for c in corners) for i in range(3)],
    "object_bbox_min": [min(c[i] for c in ob.bound_box) for i in range(3)],
    "object_bbox_max": [max(c[i] for c in ob.bound_box) for i in range(3)],
    "rotation_euler": list(ob.rotation_euler),
    "location": list(ob.location),
    "precision": vol.render.precision,
    "space": vol.render.space,
    "density": pv.inputs["Density"].default_value,
    "density_attribute": pv.inputs["Density Attribute"].default_value,
    "metadata_reader": ob.get("cloudbake_metadata_reader"),
    "cloudbake_version": ob.get("cloudbake_version"),
}
json.dump(report, open(spec["report"], "w"), indent=1)
