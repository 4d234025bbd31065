"""Run inside Blender (tests/crosscheck/test_scene_render.py): the operator route of a new
user on the start-up scene — File > Import > cloudbake VDB, then cloudbake scene — and a
render with the settings the scene operator made (only the resolution percentage and the
sample count lowered, for time). Writes the PNG and a JSON report of the set-up.

    blender -b --factory-startup -P scene_setup_probe.py -- --vdb V --scene S --out PNG
        --report JSON [--percent P] [--samples N] [--before]
        [--view-transform Filmic|Standard] [--volume-bounces N]

--before renders what the operator used to leave (Blender's Filmic view transform and 0
volume bounces, Cycles without denoiser), for the docs' before/after and as the test's
control.
"""
import argparse
import json
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.normpath(os.path.join(HERE, "..", "..", "python")))
import cloudbake_blender  # noqa: E402

ap = argparse.ArgumentParser()
ap.add_argument("--vdb", required=True)
ap.add_argument("--scene", required=True)
ap.add_argument("--out", required=True)
ap.add_argument("--report", required=True)
ap.add_argument("--percent", type=int, default=100)
ap.add_argument("--samples", type=int, default=0)
ap.add_argument("--before", action="store_true")
ap.add_argument("--view-transform", default="", help="override the operator's (for the docs' measurements)")
ap.add_argument("--volume-bounces", type=int, default=-1, help="override the operator's")
ap.add_argument("--touch", action="store_true", help="move the start-up cube first: a user's scene")
ap.add_argument("--no-render", action="store_true")
a = ap.parse_args(sys.argv[sys.argv.index("--") + 1:])

import blender_render  # noqa: E402

cloudbake_blender.register()
scene = bpy.context.scene
if a.touch:
    scene.objects["Cube"].location = (0.0, 0.0, 2.0)
report = {"start_objects": sorted(o.name for o in scene.objects),
          "defaults": {"addon": [cloudbake_blender.scene_setup.RENDER_SAMPLES, cloudbake_blender.scene_setup.VOLUME_BOUNCES],
                       "blender_render": [blender_render.RENDER_SAMPLES, blender_render.VOLUME_BOUNCES]}}
assert bpy.ops.import_scene.cloudbake_vdb(filepath=os.path.abspath(a.vdb)) == {"FINISHED"}
assert bpy.ops.import_scene.cloudbake_scene(filepath=os.path.abspath(a.scene)) == {"FINISHED"}
ob = next(o for o in scene.objects if o.type == "VOLUME")
pv = cloudbake_blender.importer.volume_material_node(ob)
report.update(
    objects=sorted(o.name for o in scene.objects),
    engine=scene.render.engine,
    volume_bounces=scene.cycles.volume_bounces,
    cloud_bounces=cloudbake_blender.render_setup.volume_bounces_for(cloudbake_blender.render_setup.cloud_optical_depth(ob)),
    max_bounces=scene.cycles.max_bounces,
    samples=scene.cycles.samples,
    denoising=scene.cycles.use_denoising,
    has_denoiser=cloudbake_blender.scene_setup.has_denoiser(),
    view_transform=scene.view_settings.view_transform,
    look=scene.view_settings.look,
    exposure=scene.view_settings.exposure,
    anisotropy=pv.inputs["Anisotropy"].default_value,
    albedo=list(pv.inputs["Color"].default_value)[:3],
    sun_strength=next(o for o in scene.objects if o.get("cloudbake_sun")).data.energy,
    sun_color=list(next(o for o in scene.objects if o.get("cloudbake_sun")).data.color),
    eevee_volumetric_end=scene.eevee.volumetric_end,
    resolution=[scene.render.resolution_x, scene.render.resolution_y],
)
if a.before:
    scene.view_settings.view_transform = "Filmic"
    scene.cycles.volume_bounces = 0
    scene.cycles.use_denoising = False
if a.view_transform:
    scene.view_settings.view_transform = a.view_transform
if a.volume_bounces >= 0:
    scene.cycles.volume_bounces = a.volume_bounces
scene.render.resolution_percentage = a.percent
if a.samples:
    scene.cycles.samples = a.samples
scene.cycles.seed = 0
scene.render.threads_mode = "FIXED"
scene.render.threads = 2
scene.render.image_settings.file_format = "PNG"
scene.render.image_settings.color_mode = "RGB"
scene.render.filepath = os.path.abspath(a.out)
report["render"] = a.no_render or bpy.ops.render.render(write_still=True) == {"FINISHED"}
with open(a.report, "w") as f:
    json.dump(report, f, indent=1)
