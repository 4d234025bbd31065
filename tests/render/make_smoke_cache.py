"""Run inside Blender (headless): simulate a tiny Mantaflow fire+smoke domain with the
OpenVDB cache format, as a real "other tool" input for cloudrender's tests.

    blender -b --factory-startup -P tests/render/make_smoke_cache.py -- OUT_DIR [FRAMES]

Writes OUT_DIR/data/fluid_data_000N.vdb holding density, flame, temperature, shadow (float,
stored as half) and a vector velocity grid. The REPLAY cache is filled by stepping through
the frames (Blender 3.4's bake operators fail headless in a depsgraph update).
"""
import os
import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
out_dir = os.path.abspath(argv[0])
frames = int(argv[1]) if len(argv) > 1 else 3
os.makedirs(out_dir, exist_ok=True)

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.frame_start, scene.frame_end = 1, frames

bpy.ops.mesh.primitive_cube_add(size=2.0, location=(0.0, 0.0, 1.0))
domain = bpy.context.active_object
dmod = domain.modifiers.new("Fluid", "FLUID")
dmod.fluid_type = "DOMAIN"
ds = dmod.domain_settings
ds.domain_type = "GAS"
ds.resolution_max = 24
ds.cache_directory = out_dir
ds.cache_type = "REPLAY"
ds.cache_data_format = "OPENVDB"

bpy.ops.mesh.primitive_uv_sphere_add(radius=0.35, location=(0.0, 0.0, 0.5))
flow = bpy.context.active_object
fmod = flow.modifiers.new("Fluid", "FLUID")
fmod.fluid_type = "FLOW"
fmod.flow_settings.flow_type = "BOTH"  # fire + smoke: density and flame grids
fmod.flow_settings.flow_behavior = "INFLOW"

for f in range(1, frames + 1):
    scene.frame_set(f)
print("make_smoke_cache: wrote", out_dir)
