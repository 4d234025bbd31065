"""Camera, sun and world from a cloudbake scene file (docs/FORMATS.md, scene format v1).

The file is read by scene_format (schema/scene.schema.json): it is validated against the
schema and every default comes from there, so an absent `camera`, `sun` or `background`
gets the same values as in cloudrender. Nothing here has its own table of defaults.

All positions and directions in the file are in cloudbake's y-up world, metres; they
are converted to Blender's z-up world and multiplied by `scale` (scene units per metre).

* camera: `position`, `look_at`, `up`, `fov` = vertical field of view in degrees (the
  camera gets sensor_fit VERTICAL so the angle is the vertical one, as in cloudrender),
  `resolution` [w, h]. Without `position` the camera frames the imported volume's
  active bounding box from the +z side of the y-up world as cloudrender's frameCamera()
  (render/src/image/camera.cpp) does; without `look_at` it looks at that box's centre.
* sun: `direction` points from the scene towards the sun; a Blender sun shines along its
  local -Z, so its +Z is aimed along the converted direction. `color`, `strength`.
* background: `zenith` and `horizon` colours give cloudrender's sky gradient
  (mixed by the square root of the view direction's up component); `color` gives a
  constant world (and wins over the gradient's defaults). Colours are linear RGB.
"""
import math

import bpy
import numpy as np

from . import convert, grid_info, scene_format


class SceneError(ValueError):
    """A user error in a scene file or a camera flag."""


class VolumeError(SceneError):
    """The volume to frame cannot be read (a bad input file rather than a bad scene)."""


def load_scene_file(path):
    """The scene file at `path`, validated and resolved (every schema default filled)."""
    try:
        return scene_format.load(path, "scene")
    except scene_format.FormatError as e:
        raise SceneError(str(e))


def _defaults(section):
    return scene_format.defaults("scene", section)


# ---- framing (cloudrender's frameCamera) --------------------------------------------

def volume_world_bbox(ob):
    """cloudrender's FogGrid::worldBBox() for a volume object's active grid, in the VDB's
    own world (y-up metres for cloudbake grids), not Blender's.

    The support of the trilinear density: index box of the active voxels (OpenVDB
    stores it in the grid metadata, file_bbox_min/max) grown by one voxel on every side,
    its 8 corners mapped by the grid's index-to-world transform (VolumeGrid.matrix_object
    in Blender). None for an empty grid.
    """
    from mathutils import Vector
    vol = ob.data
    if not vol.grids.is_loaded:
        vol.grids.load()
    if len(vol.grids) == 0:
        raise VolumeError("%s: Blender sees no grids in %s" % (ob.name, vol.filepath))
    grid = vol.grids[vol.grids.active_index]
    path = bpy.path.abspath(vol.filepath)
    try:
        from . import importer  # lazily, as below: importer needs bpy's data at import
        grids, _ = importer.read_grids(path)
    except (OSError, grid_info.VDBFormatError) as e:
        raise VolumeError("%s: cannot read VDB file: %s" % (path, e))
    md = next((g["metadata"] for g in grids if g["name"] == grid.name), {})
    if "file_bbox_min" not in md:
        raise VolumeError("%s: grid '%s' has no active-box metadata (file_bbox_min/max) "
                         "to frame; give the camera a position" % (path, grid.name))
    lo, hi = md["file_bbox_min"], md["file_bbox_max"]
    if any(h < l for l, h in zip(lo, hi)):
        return None  # empty grid
    m = grid.matrix_object
    corners = [m @ Vector((x, y, z)) for x in (lo[0] - 1, hi[0] + 1)
               for y in (lo[1] - 1, hi[1] + 1) for z in (lo[2] - 1, hi[2] + 1)]
    return (tuple(min(c[i] for c in corners) for i in range(3)),
            tuple(max(c[i] for c in corners) for i in range(3)))


def frame_camera(position, look_at, fov, width, height, bbox):
    """cloudrender's frameCamera() (render/src/image/camera.cpp): -> (position, look_at).

    look_at defaults to the box centre (the origin for an empty grid). Without a
    position the camera looks from +z: the box's x/y extent with a 10% margin
    (0.55 = 1.1 / 2) must fit the vertical and the horizontal field of view, the
    distance measured from the box's +z face; an empty grid frames a unit box at its
    centre. A position without look_at and an empty grid looks down -z.
    """
    centre = (0.0, 0.0, 0.0) if bbox is None else \
        tuple(0.5 * (a + b) for a, b in zip(*bbox))
    target = tuple(look_at) if look_at is not None else centre
    if position is not None:
        if look_at is None and bbox is None:
            target = (position[0], position[1], position[2] - 1.0)
        return tuple(position), target
    tan_half = math.tan(math.radians(fov) / 2.0)
    aspect = float(width) / float(height)
    ext = (1.0, 1.0, 1.0) if bbox is None else tuple(b - a for a, b in zip(*bbox))
    dist = max(0.55 * ext[1] / tan_half, 0.55 * ext[0] / (tan_half * aspect))
    if not dist > 0.0:
        dist = 1.0
    z = (centre[2] if bbox is None else bbox[1][2]) + dist
    return (target[0], target[1], z), target


def scene_volume(context):
    """The volume the scene operator frames: the active object if it is a volume, else
    the first cloudbake volume of the scene, else the first volume; None if none."""
    ob = context.view_layer.objects.active
    if ob is not None and ob.type == "VOLUME":
        return ob
    vols = [o for o in context.scene.objects if o.type == "VOLUME"]
    return next((o for o in vols if "cloudbake_version" in o), vols[0] if vols else None)


# ---- Blender objects ----------------------------------------------------------------

def setup_camera(scene, position, look_at, up=None, fov=None, resolution=None, scale=1.0,
                 clip_end=None, yup=True):
    """Make (or reuse) the scene camera; all arguments in cloudbake's y-up metres
    (or, with yup=False, already in Blender's world, for grids imported as they are).
    `up`, `fov` and `resolution` default to the scene schema's camera defaults."""
    d = _defaults("camera")
    up = d["up"] if up is None else up
    fov = d["fov"] if fov is None else fov
    resolution = d["resolution"] if resolution is None else resolution
    to_blender = convert.yup_to_zup if yup else convert.as_is
    cam = scene.camera
    if cam is None or cam.type != "CAMERA":
        data = bpy.data.cameras.new("cloudbake camera")
        cam = bpy.data.objects.new("cloudbake camera", data)
        scene.collection.objects.link(cam)
        scene.camera = cam
    try:
        cam.matrix_world = convert.look_at_matrix(
            to_blender(position, scale), to_blender(look_at, scale), to_blender(up))
    except ValueError as e:
        raise SceneError("camera: %s" % e)
    cam.data.type = "PERSP"
    # cloudrender's --fov is the vertical angle: fit the sensor vertically.
    cam.data.sensor_fit = "VERTICAL"
    cam.data.angle_y = math.radians(fov)
    distance = (to_blender(position, scale) - to_blender(look_at, scale)).length
    cam.data.clip_start = max(1e-3, 1e-4 * distance)
    cam.data.clip_end = clip_end if clip_end else max(1000.0, 100.0 * distance)
    scene.render.resolution_x, scene.render.resolution_y = (int(r) for r in resolution)
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    return cam


def setup_sun(scene, direction=None, color=None, strength=None, yup=True):
    """A sun lamp with light coming from `direction` (towards the sun, y-up); unset
    arguments take the scene schema's sun defaults."""
    d = _defaults("sun")
    direction = d["direction"] if direction is None else direction
    color = d["color"] if color is None else color
    strength = d["strength"] if strength is None else strength
    to_blender = convert.yup_to_zup if yup else convert.as_is
    sun = next((o for o in scene.objects if o.type == "LIGHT" and o.data.type == "SUN"
                and o.get("cloudbake_sun")), None)
    if sun is None:
        data = bpy.data.lights.new("cloudbake sun", "SUN")
        sun = bpy.data.objects.new("cloudbake sun", data)
        sun["cloudbake_sun"] = True
        scene.collection.objects.link(sun)
    try:
        sun.rotation_mode = "QUATERNION"
        sun.rotation_quaternion = convert.sun_rotation(to_blender(direction))
    except ValueError as e:
        raise SceneError("sun: %s" % e)
    sun.data.color = tuple(color)
    sun.data.energy = strength
    return sun


def _mix_socket(sockets, name, kind="RGBA"):
    """ShaderNodeMix has one socket per data type under each name; the RGBA one."""
    return next(s for s in sockets if s.name == name and s.type == kind)


# The sky gradient's horizon softness, in sin(elevation) (cloudrender's kSkyHorizonWidth).
SKY_HORIZON_WIDTH = 0.03


def _sky_root(x):
    return math.sqrt(0.5 * (x + math.sqrt(x * x + SKY_HORIZON_WIDTH * SKY_HORIZON_WIDTH)))


def setup_world(scene, zenith=None, horizon=None, color=None, yup=True):
    """World shader: constant `color`, or a horizon-to-zenith gradient over view z (Blender's
    up; with yup=False, over view y: a grid imported as it is keeps its own y-up world).
    `color` wins over the gradient; unset gradient colours take the schema's."""
    world = scene.world or bpy.data.worlds.new("cloudbake sky")
    scene.world = world
    world.use_nodes = True
    # A smooth sky needs no importance map; building Cycles' default one takes seconds
    # (3.5 s of a 5 s 160x107 render, measured here), longer than the render itself.
    world.cycles.sampling_method = "NONE"
    nodes, links = world.node_tree.nodes, world.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputWorld")
    bg = nodes.new("ShaderNodeBackground")
    links.new(bg.outputs["Background"], out.inputs["Surface"])
    if color is not None:
        bg.inputs["Color"].default_value = tuple(color) + (1.0,)
        return world
    d = _defaults("background")
    zenith = d["zenith"] if zenith is None else zenith
    horizon = d["horizon"] if horizon is None else horizon
    # cloudrender's sky (render/include/cloudbake/render/shading.h, skyRadiance):
    # colour = mix(horizon, zenith, t(s)) with s the view direction's up component and
    #   t(s) = (sqrt(m(s)) - sqrt(m(-1))) / (sqrt(m(1)) - sqrt(m(-1))),
    #   m(s) = (s + sqrt(s^2 + w^2)) / 2,  w = SKY_HORIZON_WIDTH,
    # a smooth horizon. The world's Generated coordinate is the view direction; Blender's
    # up is z.
    w2 = SKY_HORIZON_WIDTH * SKY_HORIZON_WIDTH
    lo, hi = _sky_root(-1.0), _sky_root(1.0)
    coord = nodes.new("ShaderNodeTexCoord")
    sep = nodes.new("ShaderNodeSeparateXYZ")
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.blend_type = "MIX"
    mix.clamp_factor = True
    mix.clamp_result = False
    _mix_socket(mix.inputs, "A").default_value = tuple(horizon) + (1.0,)
    _mix_socket(mix.inputs, "B").default_value = tuple(zenith) + (1.0,)
    links.new(coord.outputs["Generated"], sep.inputs["Vector"])
    z = sep.outputs["Z" if yup else "Y"]

    def math_node(op, a, b=None, c=None):
        node = nodes.new("ShaderNodeMath")
        node.operation = op
        for i, v in enumerate((a, b, c)):
            if v is None:
                continue
            if isinstance(v, (int, float)):
                node.inputs[i].default_value = float(v)
            else:
                links.new(v, node.inputs[i])
        return node.outputs["Value"]

    inner = math_node("SQRT", math_node("MULTIPLY_ADD", z, z, w2))  # sqrt(s^2 + w^2)
    m = math_node("MULTIPLY", math_node("ADD", z, inner), 0.5)
    t = math_node("DIVIDE", math_node("SUBTRACT", math_node("SQRT", m), lo), hi - lo)
    links.new(t, _mix_socket(mix.inputs, "Factor", "VALUE"))
    links.new(_mix_socket(mix.outputs, "Result"), bg.inputs["Color"])
    return world


# ---- render settings ----------------------------------------------------------------

# Cycles volume bounces for a white cloud: light scatters many times inside a cumulus, and a
# path cut short paints it grey. Measured on the three example templates (docs/blender.md):
# the mean luminance inside the cloud is within 0.2 % of its 128-bounce value at 32
# bounces, 0.97-1.00 at 16, 0.32-0.47 at 1 and 0.17-0.26 at Blender's default of 0.
VOLUME_BOUNCES = 32
# Cycles samples of a final render: enough for a clean cloud without a denoiser (Debian's
# Blender has none); the viewport previews with fewer.
RENDER_SAMPLES = 128
PREVIEW_SAMPLES = 32


def _cycles_built_with(feature):
    """Cycles' own build flag `with_<feature>` (bpy.app.build_options does not list them)."""
    try:
        import _cycles
    except ImportError:
        return False
    return bool(getattr(_cycles, "with_" + feature, False))


def has_denoiser():
    """Whether this Blender's Cycles was built with OpenImageDenoise (Debian's 3.4 is not:
    rendering with denoising on then fails with "Build without OpenImageDenoiser")."""
    return _cycles_built_with("openimagedenoise")


def has_path_guiding():
    """Whether this Blender's Cycles was built with Open PGL path guiding (CPU only)."""
    return _cycles_built_with("path_guiding")


def is_factory_scene(scene):
    """True when `scene` holds Blender's start-up objects (the cube, the point light and the
    camera, untouched) and otherwise only volumes: the start-up file, perhaps with clouds
    imported. Anything else is the user's scene and is left alone."""
    factory = {"Cube": "MESH", "Light": "LIGHT", "Camera": "CAMERA"}
    seen = set()
    for ob in scene.objects:
        if ob.type == "VOLUME":
            continue
        if factory.get(ob.name) != ob.type:
            return False
        seen.add(ob.name)
    if seen != set(factory):
        return False
    cube, light = scene.objects["Cube"], scene.objects["Light"]
    return (len(cube.data.vertices) == 8 and tuple(cube.location) == (0.0, 0.0, 0.0)
            and tuple(cube.scale) == (1.0, 1.0, 1.0) and len(cube.modifiers) == 0
            and light.data.type == "POINT")


def remove_factory_objects(scene):
    """Remove the start-up cube and point light; call it only for a scene is_factory_scene()
    called untouched (the camera is kept and reused). Returns the names removed."""
    removed = []
    for name in ("Cube", "Light"):
        ob = scene.objects[name]
        data = ob.data
        bpy.data.objects.remove(ob, do_unlink=True)
        if data is not None and data.users == 0:
            (bpy.data.meshes if name == "Cube" else bpy.data.lights).remove(data)
        removed.append(name)
    return removed


def setup_render(scene, samples=None, volume_bounces=None, distance=None):
    """Render settings under which a cloud looks as the docs show it (docs/blender.md):

    * Cycles on the CPU with `volume_bounces` (default VOLUME_BOUNCES) volume bounces, the
      total bounce limit raised to match (it caps the volume bounces), `samples` (default
      RENDER_SAMPLES) without adaptive sampling;
    * the denoiser on only where the build has one (has_denoiser()), path guiding likewise;
    * view transform Standard, look None, exposure 0, gamma 1: the scene's colours are
      linear RGB and reach the image as sRGB, as in cloudrender's PNGs (Filmic washes the
      sky's blue out to grey and darkens the sunlit cloud; measured in docs/blender.md);
    * EEVEE, should the user switch to it: volumetrics over `distance` (the camera's
      distance to the cloud, doubled), with volumetric shadows. EEVEE scatters light once,
      so its clouds stay darker than Cycles'.
    """
    cycles = scene.cycles
    scene.render.engine = "CYCLES"
    cycles.device = "CPU"
    cycles.samples = RENDER_SAMPLES if samples is None else samples
    cycles.preview_samples = min(PREVIEW_SAMPLES, cycles.samples)
    cycles.use_adaptive_sampling = False
    bounces = VOLUME_BOUNCES if volume_bounces is None else volume_bounces
    cycles.volume_bounces = bounces
    cycles.max_bounces = max(cycles.max_bounces, bounces)
    denoise = has_denoiser()
    cycles.use_denoising = denoise
    cycles.use_preview_denoising = denoise
    # Path guiding (Open PGL) lowers the noise of forward-scattering volumes, where built
    # (not in Debian's 3.4).
    guiding = has_path_guiding()
    cycles.use_guiding = guiding
    cycles.use_volume_guiding = guiding
    view = scene.view_settings
    view.view_transform = "Standard"
    view.look = "None"
    view.exposure = 0.0
    view.gamma = 1.0
    eevee = scene.eevee
    eevee.use_volumetric_shadows = True
    eevee.volumetric_tile_size = "4"
    eevee.volumetric_samples = 64
    if distance:
        eevee.volumetric_start = max(0.1, 0.01 * distance)
        eevee.volumetric_end = 2.0 * distance
    return {"engine": scene.render.engine, "samples": cycles.samples, "volume_bounces": bounces,
            "denoising": denoise, "view_transform": view.view_transform}


# ---- the volume's physical shading --------------------------------------------------

def anisotropy_from_u(u):
    """g of the phase function from the thesis's u (Taxén 1999 eq. 3.14-3.15), as
    cloudrender's anisotropyFromU() (render/src/integrators/phase.cpp): 0.692 at u = 0.75."""
    x = 5.0 / 9.0 * u + 125.0 / 729.0 * u ** 3 + math.sqrt(
        64.0 / 27.0 - 325.0 / 243.0 * u * u + 1250.0 / 2187.0 * u ** 4)
    return 5.0 / 9.0 * u - (4.0 / 3.0 - 25.0 / 81.0 * u * u) * (1.0 / x) ** (1.0 / 3.0) + x ** (1.0 / 3.0)


def apply_shading(volume, shading, kappa_given=False):
    """The scene's physical shading keys on an imported volume's Principled Volume:
    `albedo` as its colour (the single-scattering albedo, white scattering), `anisotropy_u`
    as Anisotropy g (eq. 3.14-3.15), and `kappa` as the cloud's extinction when the file
    gives it (ob.cloudbake.kappa, which rewrites the density multiplier). Returns what was
    set, or None without a Principled Volume."""
    from . import importer
    pv = importer.volume_material_node(volume)
    if pv is None:
        return None
    a = float(shading["albedo"])
    g = anisotropy_from_u(float(shading["anisotropy_u"]))
    mat = volume.data.materials[0]
    if "cloudbake_light_albedo" not in mat:
        # A light material (importer.make_light_material) scatters nothing: its albedo is
        # in the emission, the one the light grids were computed with.
        pv.inputs["Color"].default_value = (a, a, a, 1.0)
    pv.inputs["Anisotropy"].default_value = g
    done = {"albedo": a, "anisotropy": g}
    if kappa_given and hasattr(volume, "cloudbake") and shading["kappa"] > 0.0:
        volume.cloudbake.kappa = shading["kappa"]
        done["kappa"] = shading["kappa"]
    return done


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


def apply_scene(scene, s, scale=1.0, volume=None, overrides=None):
    """Set up camera, sun and world from a resolved scene document `s`.

    `volume`: the volume object whose grid an unset camera position or look_at frames
    (its grid's own world decides y-up or as-is conversion). `overrides`: camera keys
    (position, look_at, up, fov, resolution) that win over the file, as cloudrender's
    flags do. Returns the (position, look_at) used, in the grid's world.
    """
    cam = dict(s["camera"])
    cam.update({k: v for k, v in (overrides or {}).items() if v is not None})
    yup = volume is None or "cloudbake_version" in volume
    position, look_at = cam.get("position"), cam.get("look_at")
    if position is None or look_at is None:
        if volume is None:
            raise SceneError("/camera/position: not given and no volume to frame: import "
                             "the cloud first (the camera frames it as cloudrender does)"
                             if position is None else
                             "/camera/look_at: not given and no volume whose centre to "
                             "look at: import the cloud first")
        position, look_at = frame_camera(position, look_at, cam["fov"],
                                         cam["resolution"][0], cam["resolution"][1],
                                         volume_world_bbox(volume))
    setup_camera(scene, position, look_at, cam["up"], cam["fov"], cam["resolution"],
                 scale, yup=yup)
    setup_sun(scene, yup=yup, **s["sun"])
    if s.get("ocean") is not None:
        setup_ocean(scene, s["ocean"], position, scale, yup=yup)
    bg = s["background"]
    if "color" in bg:
        setup_world(scene, color=bg["color"])
    else:
        setup_world(scene, zenith=bg["zenith"], horizon=bg["horizon"], yup=yup)
    return position, look_at


def setup_from_scene(context, path, scale=1.0, volume=None, render=True):
    """Apply a scene file to context.scene: camera, sun and background (every section is
    set up: absent ones take the schema's defaults, as in cloudrender); the physical
    shading keys on the cloud's material; with `render`, the render settings of
    setup_render(), and the start-up cube and light removed from an untouched start-up
    scene. Returns (the resolved scene, the list of what was set up)."""
    s = load_scene_file(path)
    if volume is None:
        volume = scene_volume(context)
    scene = context.scene
    factory = is_factory_scene(scene)  # before the camera and sun are added
    position, look_at = apply_scene(scene, s, scale, volume)
    made = ["camera", "sun", "world"]
    if volume is not None:
        raw = scene_format.parse(open(path, "rb").read().decode("utf-8"), path)
        if apply_shading(volume, s["shading"], "kappa" in raw.get("shading", {})):
            made.append("volume shading")
    if render:
        distance = math.dist(position, look_at) * scale
        setup_render(scene, distance=distance)
        made.append("Cycles (%d volume bounces, %s)" % (
            scene.cycles.volume_bounces, "denoised" if scene.cycles.use_denoising else "no denoiser"))
        removed = remove_factory_objects(scene) if factory else []
        if removed:
            made.append("start-up %s removed" % " and ".join(n.lower() for n in removed))
    return s, made
