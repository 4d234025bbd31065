"""Camera, sun and world from a cloudbake scene file (docs/CONVENTIONS.md, scene format v1).

All positions and directions in the file are in cloudbake's y-up world, metres; they
are converted to Blender's z-up world and multiplied by `scale` (scene units per metre).

* camera: `position`, `look_at`, `up` (default 0,1,0), `fov` = vertical field of view in
  degrees (the camera gets sensor_fit VERTICAL so the angle is the vertical one, as in
  cloudrender), `resolution` [w, h].
* sun: `direction` points from the scene towards the sun; a Blender sun shines along its
  local -Z, so its +Z is aimed along the converted direction. `color`, `strength`.
* background: `zenith` and `horizon` colours give cloudrender's sky gradient
  (mixed by the square root of the view direction's up component); `color` gives a
  constant world. Colours are linear RGB, as in cloudrender.
"""
import json
import math

import bpy

from . import convert


class SceneError(ValueError):
    """A user error in a scene file or a camera flag."""


def _vec(obj, key, where, n=3, default=None):
    if key not in obj:
        if default is None:
            raise SceneError("%s/%s: missing (expected %d numbers)" % (where, key, n))
        return tuple(default)
    v = obj[key]
    if (not isinstance(v, list) or len(v) != n
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                       and math.isfinite(x) for x in v)):
        raise SceneError("%s/%s: found %s, expected %d finite numbers"
                         % (where, key, json.dumps(v), n))
    return tuple(float(x) for x in v)


def _num(obj, key, where, default, lo=None, hi=None):
    if key not in obj:
        return default
    v = obj[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or (lo is not None and v <= lo) or (hi is not None and v >= hi):
        raise SceneError("%s/%s: found %s, expected a number%s" % (
            where, key, json.dumps(v),
            "" if lo is None else " in (%g, %g)" % (lo, hi if hi is not None else math.inf)))
    return float(v)


def load_scene_file(path):
    """Parse and check the parts of a scene file that Blender uses. Returns a dict."""
    try:
        with open(path, "r", encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise SceneError("%s: cannot read: %s" % (path, e.strerror))
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise SceneError("%s:%d:%d: %s" % (path, e.lineno, e.colno, e.msg))
    if not isinstance(data, dict):
        raise SceneError("%s: expected a JSON object at the top level" % path)
    if data.get("cloudbake") != 1:
        raise SceneError("%s: /cloudbake: found %s, expected 1 (format version)"
                         % (path, json.dumps(data.get("cloudbake"))))
    scene = {}
    if "camera" in data:
        c = data["camera"]
        w = path + ": /camera"
        scene["camera"] = {
            "position": _vec(c, "position", w),
            "look_at": _vec(c, "look_at", w),
            "up": _vec(c, "up", w, default=(0.0, 1.0, 0.0)),
            "fov": _num(c, "fov", w, 30.0, lo=0.0, hi=180.0),
        }
        if "resolution" in c:
            r = _vec(c, "resolution", w, n=2)
            if not all(x >= 1 and x == int(x) for x in r):
                raise SceneError("%s/resolution: found %s, expected two positive integers"
                                 % (w, list(r)))
            scene["camera"]["resolution"] = (int(r[0]), int(r[1]))
    if "sun" in data:
        s, w = data["sun"], path + ": /sun"
        scene["sun"] = {
            "direction": _vec(s, "direction", w),
            "color": _vec(s, "color", w, default=(1.0, 1.0, 1.0)),
            "strength": _num(s, "strength", w, 4.0, lo=-1e-300),
        }
    if "background" in data:
        b, w = data["background"], path + ": /background"
        if "color" in b:
            scene["background"] = {"color": _vec(b, "color", w)}
        else:
            scene["background"] = {"zenith": _vec(b, "zenith", w),
                                   "horizon": _vec(b, "horizon", w)}
    if "shading" in data and isinstance(data["shading"], dict) and "kappa" in data["shading"]:
        scene["kappa"] = _num(data["shading"], "kappa", path + ": /shading", 0.01, lo=0.0)
    return scene


def setup_camera(scene, position, look_at, up=(0.0, 1.0, 0.0), fov=30.0,
                 resolution=None, scale=1.0, clip_end=None, yup=True):
    """Make (or reuse) the scene camera; all arguments in cloudbake's y-up metres
    (or, with yup=False, already in Blender's world, for grids imported as they are)."""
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
    if resolution:
        scene.render.resolution_x, scene.render.resolution_y = resolution
        scene.render.resolution_percentage = 100
        scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    return cam


def setup_sun(scene, direction, color=(1.0, 1.0, 1.0), strength=4.0, yup=True):
    """A sun lamp with light coming from `direction` (towards the sun, y-up)."""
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
    sun.data.color = color
    sun.data.energy = strength
    return sun


def setup_world(scene, zenith=None, horizon=None, color=None):
    """World shader: constant `color`, or a horizon-to-zenith gradient over view z."""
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
    # cloudrender's sky (render/src/shading.cpp): t = sqrt(clamp(view direction's up
    # component, 0, 1)), colour = mix(horizon, zenith, t). The world's Generated
    # coordinate is the view direction; Blender's up is z.
    coord = nodes.new("ShaderNodeTexCoord")
    sep = nodes.new("ShaderNodeSeparateXYZ")
    mix = nodes.new("ShaderNodeMixRGB")
    mix.use_clamp = True
    mix.inputs["Color1"].default_value = tuple(horizon) + (1.0,)
    mix.inputs["Color2"].default_value = tuple(zenith) + (1.0,)
    links.new(coord.outputs["Generated"], sep.inputs["Vector"])
    clamp = nodes.new("ShaderNodeClamp")
    links.new(sep.outputs["Z"], clamp.inputs["Value"])
    root = nodes.new("ShaderNodeMath")
    root.operation = "SQRT"
    links.new(clamp.outputs["Result"], root.inputs[0])
    links.new(root.outputs["Value"], mix.inputs["Fac"])
    links.new(mix.outputs["Color"], bg.inputs["Color"])
    return world


def setup_from_scene(context, path, scale=1.0):
    """Apply a scene file's camera, sun and background to context.scene."""
    s = load_scene_file(path)
    scene = context.scene
    made = []
    if "camera" in s:
        c = s["camera"]
        setup_camera(scene, c["position"], c["look_at"], c["up"], c["fov"],
                     c.get("resolution"), scale)
        made.append("camera")
    if "sun" in s:
        setup_sun(scene, **s["sun"])
        made.append("sun")
    if "background" in s:
        setup_world(scene, **s["background"])
        made.append("world")
    return s, made
