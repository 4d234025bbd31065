"""A weather map painted on a ground plane, baked into a sky.

The plane (`weather_plane_add`) carries an image whose red channel is the coverage and green
the cloud type, as a scene's `weather.map` (docs/FORMATS.md, "Weather maps"); paint it in the
Image or Texture Paint editor. Its world box is the map's area: the image's top edge (UV
v = 1, Blender's +y) lies at cloudbake's −z, its left edge at −x, as cloudbake reads a map.
The plane lists the template collections of its cloud types, first (green 0) to last (1).

`weather_document` writes the templates, the map (PNG) and a scene beside them;
`cloudbake.weather_bake` bakes it with cloudbake and shows the grid as a volume object.

Operators (usable headless):
    bpy.ops.cloudbake.weather_plane_add(size=30000, resolution=64, templates="humilis,congestus")
    bpy.ops.cloudbake.weather_bake(filepath=..., voxel_size=0)
"""
import os
import struct
import tempfile
import zlib

import bpy
from bpy.props import FloatProperty, IntProperty, StringProperty

from .. import convert, importer, template_io
from .baking import run_cloudbake
from .errors import TemplateError
from .templates import export_template, write_json_atomic

KEY = "cloudbake_weather"


def weather_plane_add(context, size=30000.0, resolution=64, templates=(), seed=0, image=None):
    """A square plane of side `size` (metres) at the origin with a `resolution`² map image
    (clear: coverage 0), or `image` (a bpy image) as its map."""
    h = 0.5 * size
    mesh = bpy.data.meshes.new("cloudbake weather")
    mesh.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    uv = mesh.uv_layers.new(name="UVMap")
    for loop, co in zip(uv.data, ((0, 0), (1, 0), (1, 1), (0, 1))):
        loop.uv = co
    if image is None:
        image = bpy.data.images.new("cloudbake weather map", resolution, resolution, alpha=False, float_buffer=True)
        image.colorspace_settings.name = "Non-Color"  # red and green are data, not colours
        image.pixels[:] = [0.0, 0.0, 0.0, 1.0] * (resolution * resolution)
    mat = bpy.data.materials.new("cloudbake weather map")
    mat.use_nodes = True
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.interpolation = "Closest"  # a pixel is one constant value, as cloudbake reads it
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    if bsdf is not None:
        mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    mesh.materials.append(mat)
    ob = bpy.data.objects.new("cloudbake weather", mesh)
    context.scene.collection.objects.link(ob)
    ob[KEY] = True
    ob["cloudbake_templates"] = ",".join(templates)
    ob["cloudbake_seed"] = int(seed)
    return ob


def weather_planes(scene):
    return [o for o in scene.objects if o.get(KEY)]


def map_image(ob):
    """The plane's map image (the first image texture of its material)."""
    for slot in ob.material_slots:
        if slot.material and slot.material.use_nodes:
            for n in slot.material.node_tree.nodes:
                if n.type == "TEX_IMAGE" and n.image is not None:
                    return n.image
    raise TemplateError("weather plane '%s' has no map image (an image texture in its material)" % ob.name, [ob])


def _save_png(image, path):
    """The image's red, green and blue as an 8-bit PNG at path, values as they are (a map is
    data: no view transform; Blender's rows run from the bottom, a PNG's from the top)."""
    w, h = image.size
    ch = image.channels
    px = list(image.pixels[:])
    rows = []
    for y in range(h - 1, -1, -1):
        row = bytearray(b"\x00")  # filter type 0
        for x in range(w):
            i = (y * w + x) * ch
            for c in range(3):
                v = px[i + min(c, ch - 1)] if ch >= 3 or c == 0 else 0.0
                row.append(max(0, min(255, int(round(v * 255.0)))))
        rows.append(bytes(row))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) +
                chunk(b"IDAT", zlib.compress(b"".join(rows))) + chunk(b"IEND", b""))


def weather_section(context, ob, folder, files):
    """The `weather` section of plane `ob`: its area (the world box, y-up x/z), its map
    written as weather_map.png in `folder`, its templates (file names from `files`)."""
    context.view_layer.update()
    pts = [convert.zup_to_yup(ob.matrix_world @ v.co) for v in ob.data.vertices]
    xs, zs = [p[0] for p in pts], [p[2] for p in pts]
    if max(xs) - min(xs) <= 0 or max(zs) - min(zs) <= 0:
        raise TemplateError("weather plane '%s' has no area seen from above" % ob.name, [ob])
    names = [n.strip() for n in ob.get("cloudbake_templates", "").split(",") if n.strip()]
    if not names:
        raise TemplateError("weather plane '%s' lists no templates (its cloudbake_templates: collection names, "
                            "first for green 0, last for green 1)" % ob.name, [ob])
    for n in names:
        if n not in files:
            raise TemplateError("weather plane '%s' names '%s', which is no cloud template" % (ob.name, n), [ob])
    _save_png(map_image(ob), os.path.join(folder, "weather_map.png"))
    return {"map": "weather_map.png",
            "area": {"min": [template_io.shortest(min(xs)), template_io.shortest(min(zs))],
                     "max": [template_io.shortest(max(xs)), template_io.shortest(max(zs))]},
            "templates": [files[n] for n in names], "seed": int(ob.get("cloudbake_seed", 0))}


def weather_document(context, ob, folder, voxel_size=0.0):
    """A scene file's document for plane `ob`, its templates and map written in `folder`."""
    files = {}
    for c in bpy.data.collections:
        if c.cloudbake_template.is_template:
            name = bpy.path.clean_name(c.name) + ".json"
            export_template(c, os.path.join(folder, name))
            files[c.name] = name
    doc = {"cloudbake": 1, "weather": weather_section(context, ob, folder, files)}
    if voxel_size > 0:
        doc["voxel_size"] = float(voxel_size)
    return doc


def bake_weather(context, ob, output, voxel_size=0.0):
    """Bake plane `ob`'s sky into `output` and show it as a volume object (returned), in
    place of the plane's previous one."""
    with tempfile.TemporaryDirectory(prefix="cloudbake_weather_") as folder:
        scene = os.path.join(folder, "weather.json")
        write_json_atomic(scene, weather_document(context, ob, folder, voxel_size))
        run_cloudbake([scene, "-o", os.path.abspath(output), "--quiet"], cwd=folder)
    old = ob.get("cloudbake_baked_object")
    if old and old in bpy.data.objects:
        bpy.data.objects.remove(bpy.data.objects[old], do_unlink=True)
    grid = importer.import_vdb(context, os.path.abspath(output), sequence=False)
    grid.name = "%s (baked)" % ob.name
    ob["cloudbake_baked_object"] = grid.name
    return grid


class CLOUDBAKE_OT_weather_plane_add(bpy.types.Operator):
    """Add a ground plane with a weather map to paint (red: coverage, green: cloud type)"""
    bl_idname = "cloudbake.weather_plane_add"
    bl_label = "Add Weather Map Plane"
    bl_options = {"REGISTER", "UNDO"}

    size: FloatProperty(name="Size", default=30000.0, min=1.0, description="side of the area, metres")
    resolution: IntProperty(name="Resolution", default=64, min=1, max=4096, description="map pixels per side")
    templates: StringProperty(name="Templates", default="",
                              description="template collections, comma separated: green 0 first, green 1 last")
    seed: IntProperty(name="Seed", default=0)

    def execute(self, context):
        names = [n.strip() for n in self.templates.split(",") if n.strip()]
        weather_plane_add(context, self.size, self.resolution, names, self.seed)
        return {"FINISHED"}


class CLOUDBAKE_OT_weather_bake(bpy.types.Operator):
    """Bake the sky the active weather plane's map draws"""
    bl_idname = "cloudbake.weather_bake"
    bl_label = "Bake Weather Map"

    filepath: StringProperty(subtype="FILE_PATH", default="//weather.vdb")
    voxel_size: FloatProperty(name="Voxel size", default=0.0, min=0.0, description="0: the templates' smallest")

    def execute(self, context):
        ob = context.active_object if context.active_object and context.active_object.get(KEY) else None
        planes = weather_planes(context.scene)
        ob = ob or (planes[0] if planes else None)
        if ob is None:
            self.report({"ERROR"}, "no weather plane in the scene: add one with cloudbake.weather_plane_add")
            return {"CANCELLED"}
        try:
            bake_weather(context, ob, bpy.path.abspath(self.filepath), self.voxel_size)
        except TemplateError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class VIEW3D_PT_cloudbake_weather(bpy.types.Panel):
    """The sidebar's weather map: add a plane, paint its map, bake the sky it draws."""
    bl_label = "Weather map"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "cloudbake"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.operator(CLOUDBAKE_OT_weather_plane_add.bl_idname, icon="MESH_PLANE")
        planes = weather_planes(context.scene)
        if not planes:
            layout.label(text="Red: coverage, green: cloud type")
            return
        ob = context.active_object if context.active_object in planes else planes[0]
        col = layout.column(align=True)
        col.label(text="Plane: %s" % ob.name, icon="IMAGE_DATA")
        try:
            image = map_image(ob)
            col.label(text="Map: %s, %d x %d" % (image.name, image.size[0], image.size[1]))
        except TemplateError as e:
            col.label(text=str(e), icon="ERROR")
        # Texture Paint on the active plane paints the map; red is coverage, green the type.
        if context.active_object is ob:
            mode = "OBJECT" if ob.mode == "TEXTURE_PAINT" else "TEXTURE_PAINT"
            layout.operator("object.mode_set", text="Paint the map" if mode == "TEXTURE_PAINT" else "Stop painting",
                            icon="BRUSH_DATA").mode = mode
        layout.operator(CLOUDBAKE_OT_weather_bake.bl_idname, icon="RENDER_STILL")


classes = (CLOUDBAKE_OT_weather_plane_add, CLOUDBAKE_OT_weather_bake, VIEW3D_PT_cloudbake_weather)
