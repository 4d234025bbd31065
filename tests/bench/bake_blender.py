"""Blender peer of tests/bench/bake: geometry nodes Volume Cube with an 8-octave Noise Texture.

usage: blender -b --factory-startup -t THREADS -P bake_blender.py -- NX NY NZ SIZEX SIZEY SIZEZ REPEAT

Builds a volume object whose geometry-nodes modifier is Volume Cube (resolution NX x NY x NZ over
a box of the given size) with Density = Noise Texture (detail 8), and times the depsgraph
evaluation of that object REPEAT times (each run changes the noise scale slightly, so Blender
re-evaluates). Prints `blender_s=<median>` and the individual times.
"""
import statistics
import sys
import time

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
nx, ny, nz = (int(v) for v in argv[0:3])
sx, sy, sz = (float(v) for v in argv[3:6])
repeat = int(argv[6])

for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)

volume = bpy.data.volumes.new("bench")
obj = bpy.data.objects.new("bench", volume)
bpy.context.scene.collection.objects.link(obj)

tree = bpy.data.node_groups.new("volume_cube_noise", "GeometryNodeTree")
out = tree.nodes.new("NodeGroupOutput")
tree.outputs.new("NodeSocketGeometry", "Geometry")
cube = tree.nodes.new("GeometryNodeVolumeCube")
noise = tree.nodes.new("ShaderNodeTexNoise")
noise.inputs["Detail"].default_value = 8.0  # 8 octaves
noise.inputs["Scale"].default_value = 5.0
cube.inputs["Resolution X"].default_value = nx
cube.inputs["Resolution Y"].default_value = ny
cube.inputs["Resolution Z"].default_value = nz
cube.inputs["Min"].default_value = (-sx / 2, -sy / 2, -sz / 2)
cube.inputs["Max"].default_value = (sx / 2, sy / 2, sz / 2)
tree.links.new(noise.outputs["Fac"], cube.inputs["Density"])
tree.links.new(cube.outputs["Volume"], out.inputs["Geometry"])
mod = obj.modifiers.new("bench", "NODES")
mod.node_group = tree

times = []
for r in range(repeat):
    noise.inputs["Scale"].default_value = 5.0 + 0.001 * r  # force a re-evaluation
    t0 = time.perf_counter()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    depsgraph.update()
    evaluated = obj.evaluated_get(depsgraph)
    grids = evaluated.data.grids
    grids.load()
    times.append(time.perf_counter() - t0)
    assert len(grids) == 1 and grids[0].name == "density", [g.name for g in grids]

print("blender_times=" + ",".join(f"{t:.3f}" for t in times))
print(f"blender_s={statistics.median(times):.4f}")
