"""The scene's `ocean` in Blender: one plane to the horizon with cloudrender's own tile of
sea slopes as its normal (ocean_synth.py) and a water material, as cloudrender and the
POV-Ray export show it.
"""
import math

import bpy
import numpy as np

from . import convert

# The sea: one plane to the horizon whose normal is cloudrender's own tile of slopes
# (ocean_synth.py reproduces render/src/ocean/ocean.cpp's synthesis), repeated every patch_size
# metres, so Blender shows the very crests cloudrender and the POV-Ray export show.
OCEAN_HORIZON = 200000.0
OCEAN_IMAGE = "cloudbake ocean slopes"


def ocean_slope_image(ocean):
    """A float image of cloudrender's slope tile: R = dh/dx, G = dh/dz (y-up metres), row j and
    column i the sample at (x, z) = (i, j) * L / N; Blender's row 0 is the image's bottom, so
    texture v = z / L. Packed into the .blend (as OpenEXR), so a saved file keeps it.
    Returns (image, patch size L in metres)."""
    from . import ocean_synth
    h, sx, sz, L = ocean_synth.synthesize(ocean)
    n = sx.shape[0]
    img = bpy.data.images.get(OCEAN_IMAGE)
    if img is not None and (img.size[0] != n or img.size[1] != n):
        bpy.data.images.remove(img)
        img = None
    if img is None:
        img = bpy.data.images.new(OCEAN_IMAGE, n, n, alpha=False, float_buffer=True, is_data=True)
    px = np.zeros((n, n, 4), dtype=np.float32)
    px[..., 0] = sx
    px[..., 1] = sz
    px[..., 2] = h
    px[..., 3] = 1.0
    # The colour space first: changing it reloads a generated image's buffer (to black).
    img.colorspace_settings.name = "Non-Color"
    img.file_format = "OPEN_EXR"
    img.pixels.foreach_set(px.ravel())
    img.update()
    img.pack()
    img["cloudbake_patch_size"] = L
    return img, L


def _water_material(ocean, slopes=None, patch=1.0, scale=1.0, yup=True):
    """cloudrender's water (ocean.h): L = F * L_reflected + (1 - F) * color, F water's Fresnel
    (IOR 1.33: F0 = 0.02), a sharp mirror and the deep-water colour as the water's own light;
    with `slopes`, the normal n = normalize(-dh/dx, 1, -dh/dz) (y-up) looked up bilinearly at
    the world point, the tile repeating every `patch` metres, sample (i, j) at (i, j) * L / N
    as in cloudrender (texel centres at (i + 1/2) / N)."""
    mat = bpy.data.materials.get("cloudbake water") or bpy.data.materials.new("cloudbake water")
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    mix = nt.nodes.new("ShaderNodeMixShader")
    fres = nt.nodes.new("ShaderNodeFresnel")
    fres.inputs["IOR"].default_value = 1.33
    emit = nt.nodes.new("ShaderNodeEmission")
    emit.inputs["Color"].default_value = tuple(ocean["color"]) + (1.0,)
    emit.inputs["Strength"].default_value = 1.0
    gloss = nt.nodes.new("ShaderNodeBsdfGlossy")
    gloss.distribution = "SHARP"
    gloss.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    nt.links.new(fres.outputs["Fac"], mix.inputs["Fac"])
    nt.links.new(emit.outputs["Emission"], mix.inputs[1])
    nt.links.new(gloss.outputs["BSDF"], mix.inputs[2])
    nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])
    if slopes is None:
        return mat

    def math_node(op, a, b=None):
        m = nt.nodes.new("ShaderNodeMath")
        m.operation = op
        for k, v in enumerate((a, b)):
            if v is None:
                continue
            if isinstance(v, (int, float)):
                m.inputs[k].default_value = float(v)
            else:
                nt.links.new(v, m.inputs[k])
        return m.outputs["Value"]

    n = slopes.size[0]
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(geo.outputs["Position"], sep.inputs["Vector"])
    # World (scene units) -> y-up metres x, z: z-up X = x, Y = -z; a grid imported as it is
    # keeps the y-up world (Z = z).
    inv = 1.0 / (patch * scale)
    u = math_node("MULTIPLY_ADD", sep.outputs["X"], inv)
    u.node.inputs[2].default_value = 0.5 / n
    v = math_node("MULTIPLY_ADD", sep.outputs["Y"] if yup else sep.outputs["Z"], -inv if yup else inv)
    v.node.inputs[2].default_value = 0.5 / n
    uv = nt.nodes.new("ShaderNodeCombineXYZ")
    nt.links.new(u, uv.inputs["X"])
    nt.links.new(v, uv.inputs["Y"])
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = slopes
    tex.interpolation = "Linear"
    tex.extension = "REPEAT"
    nt.links.new(uv.outputs["Vector"], tex.inputs["Vector"])
    rgb = nt.nodes.new("ShaderNodeSeparateRGB")
    nt.links.new(tex.outputs["Color"], rgb.inputs["Image"])
    nrm = nt.nodes.new("ShaderNodeCombineXYZ")
    # y-up normal (-sx, 1, -sz) -> z-up (-sx, sz, 1); as it is: (-sx, 1, -sz).
    nt.links.new(math_node("MULTIPLY", rgb.outputs["R"], -1.0), nrm.inputs["X"])
    if yup:
        nt.links.new(rgb.outputs["G"], nrm.inputs["Y"])
        nrm.inputs["Z"].default_value = 1.0
    else:
        nrm.inputs["Y"].default_value = 1.0
        nt.links.new(math_node("MULTIPLY", rgb.outputs["G"], -1.0), nrm.inputs["Z"])
    norm = nt.nodes.new("ShaderNodeVectorMath")
    norm.operation = "NORMALIZE"
    nt.links.new(nrm.outputs["Vector"], norm.inputs[0])
    for node in (fres, gloss):
        nt.links.new(norm.outputs["Vector"], node.inputs["Normal"])
    return mat


def setup_ocean(scene, ocean, camera_position, scale=1.0, yup=True):
    """The scene's `ocean` (docs/FORMATS.md, "The ocean") as cloudrender renders it: the plane
    y = `altitude` to the horizon (OCEAN_HORIZON metres around the camera), whose normal is
    cloudrender's synthesized slope tile (the same `wind_speed`, `wind_direction`, `seed`,
    `patch_size` and `resolution` give the same crests; ocean_synth.py), water as
    _water_material(). Returns the plane. Cloud shadows and aerial perspective are not
    reproduced (the water's colour is its own light, as in the POV-Ray export)."""
    to_blender = convert.yup_to_zup if yup else convert.as_is
    centre = to_blender((camera_position[0], ocean["altitude"], camera_position[2]), scale)
    slopes, patch = (None, 1.0)
    if float(ocean["wind_speed"]) > 0:
        slopes, patch = ocean_slope_image(ocean)
    mat = _water_material(ocean, slopes, patch, scale, yup)
    name = "cloudbake ocean"
    half = OCEAN_HORIZON * scale
    me = bpy.data.meshes.get(name) or bpy.data.meshes.new(name)
    me.clear_geometry()
    me.from_pydata([(-half, -half, 0), (half, -half, 0), (half, half, 0), (-half, half, 0)], [], [(0, 1, 2, 3)])
    ob = bpy.data.objects.get(name) or bpy.data.objects.new(name, me)
    if ob.name not in scene.collection.objects:
        scene.collection.objects.link(ob)
    for m in list(ob.modifiers):
        ob.modifiers.remove(m)
    ob.data.materials.clear()
    ob.data.materials.append(mat)
    ob.location = centre
    # A grid imported as it is keeps its own y-up world: the sea's normal is +y there.
    ob.rotation_euler = (0.0, 0.0, 0.0) if yup else (-0.5 * math.pi, 0.0, 0.0)
    ob["cloudbake_ocean_seed"] = int(ocean["seed"])
    return ob
