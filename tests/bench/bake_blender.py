"""Blender peer of tests/bench/bake: geometry nodes Volume Cube with an 8-octave Noise Texture.

usage: blender -b --factory-startup -t THREADS -P bake_blender.py -- NX NY NZ MINX MINY MINZ MAXX MAXY MAXZ SCALE OCTAVES REPEAT

Builds a volume object whose geometry-nodes modifier is Volume Cube (resolution NX x NY x NZ over
the world box MIN..MAX, the box cloudbake bakes) with Density = Noise Texture at Scale SCALE
(cycles per world unit: 1 / the template's feature_size, the same noise frequency cloudbake
evaluates) and OCTAVES octaves (Blender's Detail d sums d + 1 octaves, so Detail = OCTAVES - 1),
and times the depsgraph evaluation of that object REPEAT times (each run changes the noise scale
by one part in 10^5, so Blender re-evaluates). Prints `blender_s=<median>` and the times.
"""
import statistics
import sys
import time

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
nx, ny, nz = (int(v) for v in argv[0:3])
lo = tuple(float(v) for v in argv[3:6])
hi = tuple(float(v) for v in argv[6:9])
scale = float(argv[9])
octaves = int(argv[10])
repeat = int(argv[11])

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
noise.inputs["Detail"].default_value = float(octaves - 1)  # Detail d: d + 1 octaves
noise.inputs["Scale"].default_value = scale
cube.inputs["Resolution X"].default_value = nx
cube.inputs["Resolution Y"].default_value = ny
cube.inputs["Resolution Z"].default_value = nz
cube.inputs["Min"].default_value = lo
cube.inputs["Max"].default_value = hi
tree.links.new(noise.outputs["Fac"], cube.inputs["Density"])
tree.links.new(cube.outputs["Volume"], out.inputs["Geometry"])
mod = obj.modifiers.new("bench", "NODES")
mod.node_group = tree

times = []
for r in range(repeat):
    noise.inputs["Scale"].default_value = scale * (1.0 + 1e-5 * (r + 1))  # force a re-evaluation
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
