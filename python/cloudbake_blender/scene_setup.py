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

from . import convert, grid_info, scene_format
# The render settings and the sea, kept under their old names here for the callers.
from .ocean_setup import OCEAN_HORIZON, OCEAN_IMAGE, ocean_slope_image, setup_ocean  # noqa: F401
from .render_setup import (PREVIEW_SAMPLES, RENDER_SAMPLES, VOLUME_BOUNCES, has_denoiser,  # noqa: F401
                           has_path_guiding, is_factory_scene, remove_factory_objects, setup_render,
                           setup_eevee_volumetrics)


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
        if volume is not None:  # EEVEE's volumetrics over the cloud, should the user switch to it
            setup_eevee_volumetrics(scene, volume)
        made.append("Cycles (%d volume bounces, %s)" % (
            scene.cycles.volume_bounces, "denoised" if scene.cycles.use_denoising else "no denoiser"))
        removed = remove_factory_objects(scene) if factory else []
        if removed:
            made.append("start-up %s removed" % " and ".join(n.lower() for n in removed))
    return s, made
