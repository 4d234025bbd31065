"""Fields and scenes: instances of a template placed by the scene format's field rules
(make_field), and the Blender scene written as a cloudbake scene file (scene_document:
clouds, camera, sun and sky in y-up metres), with their operators."""
import json
import math
import os
import shutil
import tempfile

import bpy
from bpy.props import FloatProperty, FloatVectorProperty, IntProperty

from .. import convert, scene_format, template_io
from .baking import run_cloudbake
from .errors import TemplateError, require_template, select_only
from .templates import _JsonFile, export_template, write_json_atomic


def make_field(context, coll, count, area_min, area_max, min_spacing, altitude, scale_range, seed):
    """Instances of the template placed by the scene format's field rules (cloudbake places
    them: `--print-instances` of a scene with that field), as linked duplicates (collection
    instances) the user can move. Each keeps its own variation seed (cloudbake_seed), which
    the scene export writes."""
    folder = tempfile.mkdtemp(prefix="cloudbake-editor-")
    try:
        tpath = os.path.join(folder, "template.json")
        export_template(coll, tpath)
        scene = {"cloudbake": 1, "fields": [{
            "template": "template.json", "count": int(count),
            "area": {"min": [float(area_min[0]), float(area_min[1])], "max": [float(area_max[0]), float(area_max[1])]},
            "altitude": float(altitude), "min_spacing": float(min_spacing),
            "scale": [float(scale_range[0]), float(scale_range[1])], "seed": int(seed)}]}
        spath = os.path.join(folder, "scene.json")
        with open(spath, "w") as f:
            json.dump(scene, f)
        out = json.loads(run_cloudbake([spath, "--print-instances"]))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    field = bpy.data.collections.new("%s field" % coll.name)
    context.scene.collection.children.link(field)
    made = []
    for i, inst in enumerate(out["instances"]):
        ob = bpy.data.objects.new("%s.%03d" % (coll.name, i), None)
        ob.instance_type = "COLLECTION"
        ob.instance_collection = coll
        ob.location = convert.yup_to_zup(inst["translate"])
        ob.rotation_euler = (0.0, 0.0, math.radians(inst["rotate_y"]))  # about y-up +y = Blender +z
        ob.scale = (inst["scale"],) * 3
        # Variation seed of this instance: the field's seed and its place in the field (the
        # scene format's seed range; cloudbake's own field seeds are 64-bit).
        ob["cloudbake_seed"] = int(seed) * 10000 + i
        field.objects.link(ob)
        made.append(ob)
    return field, made


def _camera_fov_y(cam, scene):
    """The vertical field of view of a Blender camera (degrees), for its sensor fit."""
    d = cam.data
    w = scene.render.resolution_x * scene.render.pixel_aspect_x
    h = scene.render.resolution_y * scene.render.pixel_aspect_y
    if d.sensor_fit == "VERTICAL":
        return math.degrees(2 * math.atan(d.sensor_height / (2 * d.lens)))
    if d.sensor_fit == "HORIZONTAL" or w >= h:
        fov_x = 2 * math.atan(d.sensor_width / (2 * d.lens))
        return math.degrees(2 * math.atan(math.tan(fov_x / 2) * h / w))
    return math.degrees(2 * math.atan(d.sensor_width / (2 * d.lens)))


def _world_background(scene):
    """cloudrender's background from the world the scene set-up made: the gradient's
    horizon and zenith (ShaderNodeMix A and B), else the Background node's colour."""
    world = scene.world
    if world is None or not world.use_nodes:
        return None
    nodes = world.node_tree.nodes
    mix = next((n for n in nodes if n.bl_idname == "ShaderNodeMix" and getattr(n, "data_type", "") == "RGBA"), None)
    if mix is not None:
        a = next(s for s in mix.inputs if s.name == "A" and s.type == "RGBA").default_value
        b = next(s for s in mix.inputs if s.name == "B" and s.type == "RGBA").default_value
        return {"horizon": [template_io.shortest(v) for v in a[:3]], "zenith": [template_io.shortest(v) for v in b[:3]]}
    bg = next((n for n in nodes if n.bl_idname == "ShaderNodeBackground"), None)
    if bg is not None:
        return {"color": [template_io.shortest(v) for v in bg.inputs["Color"].default_value[:3]]}
    return None


def scene_document(context, folder):
    """A scene file for the Blender scene: every collection instance of a template (or, with
    none, each template at its place) as a cloud, the templates written beside it, and the
    camera, sun and world converted back to y-up metres."""
    scene = context.scene
    context.view_layer.update()
    templates = [c for c in bpy.data.collections if c.cloudbake_template.is_template]
    if not templates:
        raise TemplateError("no cloud template in the scene: make one with cloudbake.template_new")
    files = {}
    for c in templates:
        name = bpy.path.clean_name(c.name) + ".json"
        export_template(c, os.path.join(folder, name))
        files[c.name] = name
    clouds = []
    instances = [o for o in scene.objects if o.instance_type == "COLLECTION" and o.instance_collection is not None
                 and o.instance_collection.cloudbake_template.is_template]
    for ob in instances:
        loc, rot, scale = ob.matrix_world.decompose()
        if max(scale) - min(scale) > 1e-6 * max(scale):
            raise TemplateError("cloud '%s' is scaled unevenly (%s): a scene's clouds have one scale" % (
                ob.name, ", ".join("%g" % v for v in scale)), [ob])
        e = rot.to_euler("XYZ")
        if abs(e.x) > 1e-6 or abs(e.y) > 1e-6:
            raise TemplateError("cloud '%s' is tilted: a scene's clouds turn about the vertical only" % ob.name, [ob])
        cloud = {"template": files[ob.instance_collection.name],
                 "translate": [template_io.shortest(v) for v in convert.zup_to_yup(loc)],
                 "scale": template_io.shortest(scale[0]),
                 "rotate_y": template_io.shortest(math.degrees(e.z) % 360.0)}
        if "cloudbake_seed" in ob:
            cloud["seed"] = int(ob["cloudbake_seed"])
        clouds.append(cloud)
    if not instances:
        clouds = [{"template": files[c.name]} for c in templates]
    doc = {"cloudbake": 1, "clouds": clouds}
    cam = scene.camera
    if cam is not None and cam.type == "CAMERA":
        m = cam.matrix_world
        pos = m.translation
        forward = -m.col[2].xyz.normalized()
        up = m.col[1].xyz.normalized()
        target = pos + forward * 1000.0  # any point in front of the camera

        doc["camera"] = {
            "position": [template_io.shortest(v) for v in convert.zup_to_yup(pos)],
            "look_at": [template_io.shortest(v) for v in convert.zup_to_yup(target)],
            "up": [template_io.shortest(v) for v in convert.zup_to_yup(up)],
            "fov": template_io.shortest(_camera_fov_y(cam, scene)),
            "resolution": [int(scene.render.resolution_x * scene.render.resolution_percentage / 100),
                           int(scene.render.resolution_y * scene.render.resolution_percentage / 100)]}
    sun = next((o for o in scene.objects if o.type == "LIGHT" and o.data.type == "SUN"), None)
    if sun is not None:
        towards = sun.matrix_world.col[2].xyz.normalized()  # a sun lamp shines along its -Z
        doc["sun"] = {"direction": [template_io.shortest(v) for v in convert.zup_to_yup(towards)],
                      "color": [template_io.shortest(v) for v in sun.data.color],
                      "strength": template_io.shortest(sun.data.energy)}
    bg = _world_background(scene)
    if bg:
        doc["background"] = bg
    return doc


class CLOUDBAKE_OT_make_field(bpy.types.Operator):
    """Place instances of the active template by the scene format's field rules, as linked
    duplicates you can move"""
    bl_idname = "cloudbake.make_field"
    bl_label = "Make field"
    bl_options = {"REGISTER", "UNDO"}
    count: IntProperty(name="Count", default=12, min=1, max=10000)
    area_min: FloatVectorProperty(name="Area min (x, z m)", size=2, default=(-6000.0, -6000.0))
    area_max: FloatVectorProperty(name="Area max (x, z m)", size=2, default=(6000.0, 6000.0))
    min_spacing: FloatProperty(name="Min spacing (m)", default=2000.0, min=0.0)
    altitude: FloatProperty(name="Altitude (m)", default=0.0)
    scale_range: FloatVectorProperty(name="Scale range", size=2, default=(0.75, 1.25), min=1e-6)
    seed: IntProperty(name="Seed", default=1, min=0)

    def execute(self, context):
        coll = require_template(self, context)
        if coll is None:
            return {"CANCELLED"}
        try:
            field, made = make_field(context, coll, self.count, self.area_min, self.area_max, self.min_spacing,
                                     self.altitude, self.scale_range, self.seed)
        except TemplateError as e:
            select_only(context, e.objects)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, "Placed %d clouds in %s" % (len(made), field.name))
        return {"FINISHED"}


class CLOUDBAKE_OT_scene_export(_JsonFile, bpy.types.Operator):
    """Write a cloudbake scene file: the template instances as clouds (their templates beside
    it), and the camera, sun and sky converted to the VDB's y-up metres"""
    bl_idname = "cloudbake.scene_export"
    bl_label = "Export cloudbake scene"

    def default_name(self, context):
        return "scene.json"

    def execute(self, context):
        path = bpy.path.abspath(self.filepath)
        try:
            doc = scene_document(context, os.path.dirname(os.path.abspath(path)))
            scene_format.validate(doc, "scene", path)
            write_json_atomic(path, doc)
        except TemplateError as e:
            select_only(context, e.objects)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        except scene_format.FormatError as e:
            self.report({"ERROR"}, "the exported scene would not be valid: %s" % e)
            return {"CANCELLED"}
        except OSError as e:
            self.report({"ERROR"}, "%s: cannot write: %s" % (path, e.strerror or e))
            return {"CANCELLED"}
        self.report({"INFO"}, "Wrote %s (%d clouds)" % (path, len(doc["clouds"])))
        return {"FINISHED"}
