"""The cloud editor: templates as Blender objects (the thesis's figure 2.9 editor).

A template is a collection whose `cloudbake_template` settings (voxel size, density
scale, noise, threshold, variation) are shown in the 3D view's sidebar (N > cloudbake),
and whose ellipsoids are empties displayed as spheres of radius 1, moved and scaled with
Blender's own tools (the scale is the radii). Blender's quad view (Ctrl+Alt+Q) gives the
side, front and top views and the shaded perspective of the thesis's editor.

Operators (all usable headless from scripts):
    bpy.ops.cloudbake.template_new(name="cloud")
    bpy.ops.cloudbake.ellipsoid_add(center=(x, y, z), radii=(a, b, c))   y-up metres
    bpy.ops.cloudbake.template_import(filepath=...)
    bpy.ops.cloudbake.template_export(filepath=...)
    bpy.ops.cloudbake.bake(filepath=..., voxel_size=0)   0: the template's own
    bpy.ops.cloudbake.variation_next(step=1)   outlines of the next variation
    bpy.ops.cloudbake.make_field(count=12, ...)  linked duplicates placed by the field rules
    bpy.ops.cloudbake.scene_export(filepath=...)  clouds, camera, sun and sky as a scene file
From the interface, bake runs cloudbake in the background (progress in the status bar,
Esc cancels: the process is stopped and leaves no file); from a script it runs to
completion. The baked grid replaces the template's previous one as a volume object
with the add-on's material.

Ellipsoids in the file are axis-aligned: a rotated ellipsoid empty is refused on
export with its name (clear the rotation with Alt+R). Numbers survive an import and
export exactly (template_io.py).

Meshes: every mesh object of the template collection is one of the template's `meshes`
(docs/FORMATS.md, "Meshes"). Export writes each as an OBJ beside the template
(TEMPLATE_meshes/OBJECT.obj: its evaluated geometry, modifiers applied, placed in y-up
metres, with translate [0, 0, 0] and scale 1), after checking that it is closed; a mesh
imported from a template and not edited since keeps its file (copied beside the exported
template under the same relative name) and its translate and scale. Import reads a
template's OBJ or PLY files back as mesh objects.
"""
import hashlib
import struct
import json
import math
import os
import queue
import re
import shutil
import subprocess
import tempfile
import threading

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, IntVectorProperty, PointerProperty, StringProperty)

from . import convert, importer, scene_format, template_io

ADDON = __package__


class TemplateError(ValueError):
    """A template the editor cannot export or bake; the message names the object."""

    def __init__(self, message, objects=()):
        super().__init__(message)
        self.objects = list(objects)


# ----------------------------------------------------------------------------- settings

class CloudbakeTemplateSettings(bpy.types.PropertyGroup):
    is_template: BoolProperty(default=False, options={"HIDDEN"})
    template_name: StringProperty(name="Name", default="cloud")
    voxel_size: FloatProperty(name="Voxel size (m)", default=8.0, min=1e-4, precision=3,
                              description="The template's voxel size in metres")
    preview_voxel_size: FloatProperty(
        name="Preview voxel size (m)", default=24.0, min=1e-4, precision=3,
        description="A coarse voxel size for a bake in seconds")
    density_scale: FloatProperty(name="Density scale", default=1.0, min=0.0, precision=4)
    noise_seed: IntProperty(name="Noise seed", default=0)
    noise_space: EnumProperty(name="Noise space", default="ellipsoid",
                              items=[("ellipsoid", "Ellipsoid", "Noise in each ellipsoid's own space"),
                                     ("world", "World", "Noise in world space")])
    noise_scale: FloatProperty(name="Noise scale", default=1.0, min=0.0, precision=4)
    noise_feature_size: FloatProperty(name="Feature size (m)", default=200.0, min=0.0, precision=3)
    noise_octaves: IntProperty(name="Octaves", default=0, min=0, max=32,
                               description="0: as many as the voxel size resolves")
    threshold_boundary: FloatProperty(name="Boundary", default=0.6, precision=4)
    threshold_falloff: FloatProperty(name="Falloff", default=2.0, precision=4)
    variation_seed: IntProperty(name="Variation seed", default=0)
    variation_position: FloatProperty(name="Position", default=0.0, min=0.0, precision=4)
    variation_radius: FloatProperty(name="Radius", default=0.0, min=0.0, precision=4)
    variation_connected: BoolProperty(
        name="Connected", default=True,
        description="Redraw a variation whose ellipsoids no longer overlap as the template's do "
                    "(off: the thesis's plain eq. 2.50-2.55, which may tear the cloud apart)")
    animation_frames: IntVectorProperty(name="Frames", size=2, default=(1, 48), min=0,
                                        description="First and last frame of the sequence")
    animation_fps: FloatProperty(name="fps", default=24.0, min=1e-3, max=1000.0, precision=3,
                                 description="Frames per second: frame f is at t = (f - first) / fps")
    animation_wind: FloatVectorProperty(name="Wind (m/s, y-up)", size=3, default=(0.0, 0.0, 0.0), precision=3,
                                        description="The cloud and its noise drift with it (the file's y-up axes)")
    animation_evolution: FloatProperty(name="Evolution (rad/s)", default=0.0, min=0.0, precision=4,
                                       description="How fast the noise's gradients turn (flow noise); 0: frozen")


class CloudbakePreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON
    cloudbake_path: StringProperty(
        name="cloudbake", subtype="FILE_PATH", default="",
        description="The cloudbake program (empty: found on PATH, else in the build folder)")

    def draw(self, context):
        self.layout.prop(self, "cloudbake_path")
        self.layout.label(text="Using: %s" % (find_cloudbake() or "not found"))


def find_cloudbake():
    """The add-on preference, else `cloudbake` on PATH, else the repository's build/."""
    prefs = bpy.context.preferences.addons.get(ADDON)
    if prefs and prefs.preferences.cloudbake_path:
        p = bpy.path.abspath(prefs.preferences.cloudbake_path)
        return p if os.path.isfile(p) else None
    found = shutil.which("cloudbake")
    if found:
        return found
    here = os.path.dirname(os.path.abspath(__file__))
    for p in (os.path.join(here, "..", "..", "build", "bake", "cloudbake"),):
        p = os.path.normpath(p)
        if os.path.isfile(p) and os.access(p, os.X_OK):
            return p
    return None


# ----------------------------------------------------------------------------- templates

def active_template(context):
    coll = context.scene.cloudbake_active_template
    if coll is not None and coll.cloudbake_template.is_template:
        return coll
    return None


def _link_collection(context, coll):
    context.scene.collection.children.link(coll)


def new_template(context, name="cloud", doc=None):
    """A template collection (settings from `doc`, resolved, or the schema's defaults),
    made the active template."""
    coll = bpy.data.collections.new(name)
    _link_collection(context, coll)
    t = coll.cloudbake_template
    t.is_template = True
    resolved = scene_format.resolve(doc or {"cloudbake": 1, "name": name, "ellipsoids": []}, "template")
    unheld = []
    for prop, path, kind in template_io.PARAMETERS:
        v = template_io.get_path(resolved, path)
        if v is None:
            continue
        try:
            setattr(t, prop, v)
        except (TypeError, ValueError, OverflowError):
            unheld.append(prop)  # e.g. a seed past 32 bits: the file's value is kept as it is
    coll["cloudbake_unheld"] = unheld
    if doc is None:
        t.template_name = name
    coll["cloudbake_document"] = json.dumps(doc or {})
    context.scene.cloudbake_active_template = coll
    return coll


def _meshes(coll):
    obs = [ob for ob in coll.objects if ob.type == "MESH"]
    return sorted(obs, key=lambda ob: (ob.get("cloudbake_index", 1 << 30), ob.name))


def _mesh_fingerprint(ob):
    """A hash of what export writes of a mesh object (its placement, vertices, faces and
    modifiers), to tell an imported mesh that was not edited."""
    h = hashlib.sha1()
    h.update(struct.pack("<16f", *[v for row in ob.matrix_world for v in row]))
    me = ob.data
    co = [0.0] * (3 * len(me.vertices))
    me.vertices.foreach_get("co", co)
    h.update(struct.pack("<%df" % len(co), *co))
    h.update(struct.pack("<3i", len(me.polygons), len(me.loops), len(ob.modifiers)))
    return h.hexdigest()


def add_mesh(coll, vertices, faces, name="mesh", index=None):
    """A mesh object in the template: vertices in y-up metres (template space), faces
    0-based polygons."""
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(convert.yup_to_zup(v)) for v in vertices], [], [list(f) for f in faces])
    me.update()
    ob = bpy.data.objects.new(name, me)
    existing = [o.get("cloudbake_index", -1) for o in _meshes(coll)]
    ob["cloudbake_index"] = index if index is not None else (max(existing) + 1 if existing else 0)
    coll.objects.link(ob)
    return ob


def _ellipsoids(coll):
    obs = [ob for ob in coll.objects if ob.type == "EMPTY" and ob.get("cloudbake_ellipsoid")]
    return sorted(obs, key=lambda ob: (ob.get("cloudbake_index", 1 << 30), ob.name))


def add_ellipsoid(coll, center, radii, index=None, exact=True):
    """An ellipsoid empty in the template: centre and radii in y-up metres."""
    ob = bpy.data.objects.new("ellipsoid", None)
    ob.empty_display_type = "SPHERE"
    ob.empty_display_size = 1.0
    ob.location = convert.yup_to_zup(center)
    ob.scale = convert.radii_yup_to_zup(radii)
    ob["cloudbake_ellipsoid"] = True
    existing = [o.get("cloudbake_index", -1) for o in _ellipsoids(coll)]
    ob["cloudbake_index"] = index if index is not None else (max(existing) + 1 if existing else 0)
    if exact:
        ob["cloudbake_center"] = [float(c) for c in center]
        ob["cloudbake_radii"] = [float(r) for r in radii]
    coll.objects.link(ob)
    return ob


def import_template(context, path):
    try:
        with open(path, "rb") as f:
            doc = scene_format.parse(f.read().decode("utf-8"), path)
        scene_format.validate(doc, "template", path)
    except (OSError, UnicodeDecodeError) as e:
        raise TemplateError("%s: cannot read: %s" % (path, e))
    except scene_format.FormatError as e:
        raise TemplateError(str(e))
    coll = new_template(context, doc.get("name") or os.path.splitext(os.path.basename(path))[0], doc)
    for i, e in enumerate(doc.get("ellipsoids", [])):
        ob = add_ellipsoid(coll, e["center"], e["radii"], index=i)
        ob.name = "%s.%d" % (coll.name, i)
        for key in template_io.ELLIPSOID_MOTION:
            if key in e:
                ob["cloudbake_" + key] = [float(v) for v in e[key]]
    folder = os.path.dirname(os.path.abspath(path))
    for i, m in enumerate(doc.get("meshes", [])):
        mesh_path = os.path.join(folder, m["file"])
        try:
            verts, faces = template_io.read_mesh(mesh_path)
        except (OSError, template_io.MeshFileError) as e:
            raise TemplateError("%s: /meshes/%d/file: cannot read mesh %s: %s" % (path, i, mesh_path, e))
        t, k = m.get("translate", [0, 0, 0]), m.get("scale", 1)
        placed = [(t[0] + k * v[0], t[1] + k * v[1], t[2] + k * v[2]) for v in verts]
        ob = add_mesh(coll, placed, faces, name="%s.mesh%d" % (coll.name, i), index=i)
        bpy.context.view_layer.update()
        ob["cloudbake_mesh_entry"] = json.dumps(m)
        ob["cloudbake_mesh_source"] = os.path.abspath(mesh_path)
        ob["cloudbake_mesh_fingerprint"] = _mesh_fingerprint(ob)
    coll["cloudbake_source"] = os.path.abspath(path)
    return coll


def _rotation_free(ob):
    loc, rot, scale = ob.matrix_world.decompose()
    return rot.angle < 1e-6 if hasattr(rot, "angle") else True


def _mesh_entries(coll, folder, stem):
    """The template's `meshes` and the files export writes for them: [(entry, (kind, data))]
    with kind "copy" (an unedited imported mesh: its source file) or "obj" (vertices, faces).
    `folder`/`stem`: where the template goes (mesh files: STEM_meshes/NAME.obj)."""
    out = []
    used = set()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    for ob in _meshes(coll):
        entry = json.loads(ob.get("cloudbake_mesh_entry", "null") or "null")
        source = ob.get("cloudbake_mesh_source")
        if (entry and source and os.path.isfile(source) and ob.get("cloudbake_mesh_fingerprint") == _mesh_fingerprint(ob)
                and not os.path.isabs(entry["file"]) and not os.path.normpath(entry["file"]).startswith("..")):
            out.append((entry, ("copy", source)))
            used.add(entry["file"])
            continue
        ev = ob.evaluated_get(depsgraph)
        me = ev.to_mesh()
        try:
            m = ev.matrix_world
            verts = [tuple(template_io.shortest(c) for c in convert.zup_to_yup(m @ v.co)) for v in me.vertices]
            faces = [list(p.vertices) for p in me.polygons]
        finally:
            ev.to_mesh_clear()
        if not faces:
            raise TemplateError("mesh '%s' has no faces: a template's mesh is a closed surface" % ob.name, [ob])
        bad = template_io.open_edges(faces)
        if bad:
            raise TemplateError("mesh '%s' is not closed: %d edge%s not shared by exactly two faces; a template's "
                                "mesh must be a closed surface (fill the holes, e.g. Edit Mode > Select > All by "
                                "Trait > Non Manifold, then F)" % (ob.name, bad, "" if bad == 1 else "s"), [ob])
        name = bpy.path.clean_name(ob.name)
        rel = "%s_meshes/%s.obj" % (stem, name)
        n = 1
        while rel in used:
            n += 1
            rel = "%s_meshes/%s_%d.obj" % (stem, name, n)
        used.add(rel)
        out.append(({"file": rel}, ("obj", (verts, faces, ob.name))))
    return out


def template_document(coll, folder=None, stem="template", meshes_out=None):
    """The template file's document for `coll` (template_io's exactness rules); the mesh
    files it names are appended to `meshes_out` (see _mesh_entries)."""
    bpy.context.view_layer.update()  # matrix_world of objects just moved by a script
    t = coll.cloudbake_template
    original = json.loads(coll.get("cloudbake_document", "{}") or "{}")
    resolved = scene_format.resolve(original or {"cloudbake": 1, "ellipsoids": []}, "template")
    unheld = set(coll.get("cloudbake_unheld", []))
    values = {prop: (list(getattr(t, prop)) if kind in ("ints", "floats") else getattr(t, prop))
              for prop, _, kind in template_io.PARAMETERS if prop not in unheld}
    doc = template_io.merge_parameters(original, resolved, values)
    doc.pop("meshes", None)
    obs = _ellipsoids(coll)
    mesh_entries = _mesh_entries(coll, folder, stem)
    if not obs and not mesh_entries:
        raise TemplateError("template '%s' has no shapes: add an ellipsoid with cloudbake.ellipsoid_add, or a "
                            "closed mesh object to its collection" % coll.name)
    rotated = [ob for ob in obs if not _rotation_free(ob)]
    if rotated:
        raise TemplateError(
            "ellipsoid '%s' is rotated: the template format's ellipsoids are axis-aligned; "
            "clear its rotation (Alt+R) or scale it along the axes instead" % rotated[0].name, rotated)
    ellipsoids = []
    for ob in obs:
        if ob.parent is None:
            loc, scale = tuple(ob.location), tuple(ob.scale)
        else:
            m_loc, _, m_scale = ob.matrix_world.decompose()
            loc, scale = tuple(m_loc), tuple(m_scale)
        if any(s <= 0 for s in scale):
            raise TemplateError("ellipsoid '%s' has a scale of %s: radii must be positive" % (
                ob.name, ", ".join("%g" % s for s in scale)), [ob])
        # The file's numbers where the object was not moved or scaled (compared in Blender's z-up floats).
        file_center, file_radii = ob.get("cloudbake_center"), ob.get("cloudbake_radii")
        zc = convert.yup_to_zup(file_center) if file_center is not None else None
        zr = convert.radii_yup_to_zup(file_radii) if file_radii is not None else None
        if zc is not None and all(template_io.same32(a, b) for a, b in zip(zc, loc)):
            center = template_io.export_vector(list(file_center), list(file_center))
        else:
            center = [template_io.shortest(v) for v in convert.zup_to_yup(loc)]
        if zr is not None and all(template_io.same32(a, b) for a, b in zip(zr, scale)):
            radii = template_io.export_vector(list(file_radii), list(file_radii))
        else:
            radii = [template_io.shortest(v) for v in convert.radii_zup_to_yup(scale)]
        e = {"center": center, "radii": radii}
        for key in template_io.ELLIPSOID_MOTION:  # as the file had them (Custom Properties edit them)
            if ob.get("cloudbake_" + key) is not None:
                e[key] = template_io.export_vector(list(ob["cloudbake_" + key]), list(ob["cloudbake_" + key]))
        ellipsoids.append(e)
    if ellipsoids or not mesh_entries:
        doc["ellipsoids"] = ellipsoids
    if mesh_entries:
        doc["meshes"] = [e for e, _ in mesh_entries]
    if meshes_out is not None:
        meshes_out.extend(mesh_entries)
    anim = doc.get("animation")
    if anim and "frames" in anim and anim["frames"][0] > anim["frames"][1]:
        raise TemplateError("template '%s': animation frames %d-%d: the first frame is after the last"
                            % (coll.name, anim["frames"][0], anim["frames"][1]))
    return doc


def write_json_atomic(path, doc):
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".cloudbake-", suffix=".json", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=2)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def export_template(coll, path):
    folder = os.path.dirname(os.path.abspath(path))
    stem = os.path.splitext(os.path.basename(path))[0]
    files = []
    doc = template_document(coll, folder, stem, files)
    try:
        scene_format.validate(doc, "template", path)
    except scene_format.FormatError as e:
        raise TemplateError("the exported template would not be valid: %s" % e)
    # The mesh files first (each through a temporary file), then the template that names them.
    for entry, (kind, data) in files:
        target = os.path.join(folder, entry["file"])
        os.makedirs(os.path.dirname(target), exist_ok=True)
        if kind == "copy" and os.path.exists(target) and os.path.samefile(data, target):
            continue
        tmp = target + ".cloudbake-tmp"
        try:
            if kind == "copy":
                shutil.copyfile(data, tmp)
            else:
                verts, faces, name = data
                template_io.write_obj(tmp, verts, faces, "mesh '%s' of template '%s', y-up metres (cloudbake editor)"
                                      % (name, coll.name))
            os.replace(tmp, target)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
    write_json_atomic(path, doc)
    return doc


# ----------------------------------------------------------------------------- baking

_POINTER = re.compile(r"/(ellipsoids|meshes)/(\d+)")
_PROGRESS = re.compile(r"progress (\d+)%")


def bake_command(coll, template_path, output, voxel_size):
    exe = find_cloudbake()
    if not exe:
        raise TemplateError("cloudbake not found: set its path in the add-on's preferences "
                            "(Edit > Preferences > Add-ons > cloudbake) or put it on PATH")
    cmd = [exe, template_path, "-o", output]
    if voxel_size > 0:
        cmd += ["--voxel-size", repr(float(voxel_size))]
    return cmd


def objects_named_by_error(coll, message):
    """The ellipsoid and mesh objects a cloudbake error's JSON pointers name (/ellipsoids/N,
    /meshes/N)."""
    kinds = {"ellipsoids": _ellipsoids(coll), "meshes": _meshes(coll)}
    out = []
    for m in _POINTER.finditer(message):
        obs, i = kinds[m.group(1)], int(m.group(2))
        if i < len(obs) and obs[i] not in out:
            out.append(obs[i])
    return out


def select_only(context, obs):
    for o in context.view_layer.objects:
        o.select_set(False)
    for o in obs:
        if o.name in context.view_layer.objects:
            o.select_set(True)
            context.view_layer.objects.active = o


def show_baked(context, coll, output):
    """Import the baked grid as a volume object, replacing the template's previous one."""
    old = coll.get("cloudbake_baked_object")
    if old and old in bpy.data.objects:
        ob_old = bpy.data.objects[old]
        data = ob_old.data
        bpy.data.objects.remove(ob_old, do_unlink=True)
        if data is not None and data.users == 0:
            bpy.data.volumes.remove(data)
    ob = importer.import_vdb(context, output, sequence=False)
    ob.name = "%s (baked)" % coll.name
    coll["cloudbake_baked_object"] = ob.name
    return ob


class _Bake:
    """One cloudbake run on a template written to a temporary file."""

    def __init__(self, coll, output, voxel_size):
        self.folder = tempfile.mkdtemp(prefix="cloudbake-editor-")
        self.template = os.path.join(self.folder, "%s.json" % bpy.path.clean_name(coll.name))
        export_template(coll, self.template)
        self.cmd = bake_command(coll, self.template, output, voxel_size)
        self.output = output
        with open(self.template) as f:
            animated = "animation" in json.load(f)
        if animated:
            # An animated template: the bake previews the scene's current frame, OUT_000F.vdb.
            frame = max(0, bpy.context.scene.frame_current)
            self.cmd += ["--frames", str(frame)]
            base, ext = os.path.splitext(output)
            self.output = "%s_%04d%s" % (base, frame, ext)

    def env(self):
        env = dict(os.environ)
        env["CLOUDBAKE_PROGRESS"] = "lines"
        return env

    def cleanup(self):
        shutil.rmtree(self.folder, ignore_errors=True)


def _error_text(stderr):
    lines = [ln for ln in stderr.splitlines() if ln.strip() and not _PROGRESS.search(ln)]
    return "\n".join(lines[-4:]) or "cloudbake failed"


class CLOUDBAKE_OT_template_new(bpy.types.Operator):
    """Make a new cloud template (a collection of ellipsoids with its settings)"""
    bl_idname = "cloudbake.template_new"
    bl_label = "New cloud template"
    bl_options = {"REGISTER", "UNDO"}
    name: StringProperty(name="Name", default="cloud")

    def execute(self, context):
        coll = new_template(context, self.name)
        self.report({"INFO"}, "New template %s" % coll.name)
        return {"FINISHED"}


class CLOUDBAKE_OT_ellipsoid_add(bpy.types.Operator):
    """Add an ellipsoid to the active cloud template (at the 3D cursor from the interface)"""
    bl_idname = "cloudbake.ellipsoid_add"
    bl_label = "Add ellipsoid"
    bl_options = {"REGISTER", "UNDO"}
    center: FloatVectorProperty(name="Centre (m, y-up)", size=3, default=(0.0, 1000.0, 0.0))
    radii: FloatVectorProperty(name="Radii (m)", size=3, default=(300.0, 200.0, 300.0), min=1e-3)

    def invoke(self, context, event):
        self.center = convert.zup_to_yup(tuple(context.scene.cursor.location))
        return self.execute(context)

    def execute(self, context):
        coll = active_template(context)
        if coll is None:
            coll = new_template(context, "cloud")
        ob = add_ellipsoid(coll, tuple(self.center), tuple(self.radii), exact=False)
        select_only(context, [ob])
        return {"FINISHED"}


def _require_template(op, context):
    """The active template, or None after reporting that there is none."""
    coll = active_template(context)
    if coll is None:
        op.report({"ERROR"}, "no active cloud template: make one with cloudbake.template_new")
    return coll


class _JsonFile:
    """A .json file chosen in the file browser from the interface, or given by a script."""
    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def default_name(self, context):
        return ""

    def invoke(self, context, event):
        if not self.filepath:
            self.filepath = self.default_name(context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


class CLOUDBAKE_OT_template_import(_JsonFile, bpy.types.Operator):
    """Read a cloudbake template file as a template collection of ellipsoids"""
    bl_idname = "cloudbake.template_import"
    bl_label = "Import cloud template"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            coll = import_template(context, bpy.path.abspath(self.filepath))
        except TemplateError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, "Imported template %s (%d ellipsoids, %d meshes)" % (coll.name, len(_ellipsoids(coll)), len(_meshes(coll))))
        return {"FINISHED"}


class CLOUDBAKE_OT_template_export(_JsonFile, bpy.types.Operator):
    """Write the active cloud template as a cloudbake template file"""
    bl_idname = "cloudbake.template_export"
    bl_label = "Export cloud template"

    def default_name(self, context):
        coll = active_template(context)
        return bpy.path.clean_name(coll.name if coll else "cloud") + ".json"

    def execute(self, context):
        coll = _require_template(self, context)
        if coll is None:
            return {"CANCELLED"}
        try:
            export_template(coll, bpy.path.abspath(self.filepath))
        except TemplateError as e:
            select_only(context, e.objects)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        except OSError as e:
            self.report({"ERROR"}, "%s: cannot write: %s" % (self.filepath, e.strerror or e))
            return {"CANCELLED"}
        self.report({"INFO"}, "Wrote %s" % self.filepath)
        return {"FINISHED"}


class CLOUDBAKE_OT_bake(bpy.types.Operator):
    """Bake the active cloud template with cloudbake and show the result as a volume"""
    bl_idname = "cloudbake.bake"
    bl_label = "Bake cloud"
    filepath: StringProperty(subtype="FILE_PATH", description="The .vdb to write")
    voxel_size: FloatProperty(name="Voxel size (m)", default=0.0, min=0.0,
                              description="0: the template's own voxel size")
    preview: BoolProperty(name="Preview", default=False,
                          description="Bake at the template's preview voxel size")

    _timer = None
    _proc = None
    _bake = None
    _lines = None

    def _setup(self, context):
        coll = active_template(context)
        if coll is None:
            raise TemplateError("no active cloud template: make one with cloudbake.template_new")
        out = bpy.path.abspath(self.filepath) if self.filepath else os.path.join(
            bpy.app.tempdir or tempfile.gettempdir(), bpy.path.clean_name(coll.name) + ".vdb")
        voxel = self.voxel_size if self.voxel_size > 0 else (
            coll.cloudbake_template.preview_voxel_size if self.preview else 0.0)
        return coll, _Bake(coll, out, voxel)

    def _finish(self, context, coll, bake, returncode, stderr):
        bake.cleanup()
        if returncode != 0:
            msg = _error_text(stderr)
            obs = objects_named_by_error(coll, msg)
            if obs:
                select_only(context, obs)
                msg += " (selected: %s)" % ", ".join(o.name for o in obs)
            self.report({"ERROR"}, msg)
            return {"CANCELLED"}
        show_baked(context, coll, bake.output)
        self.report({"INFO"}, "Baked %s" % bake.output)
        return {"FINISHED"}

    def execute(self, context):
        try:
            coll, bake = self._setup(context)
        except TemplateError as e:
            select_only(context, e.objects)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        p = subprocess.run(bake.cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           universal_newlines=True, env=bake.env())
        return self._finish(context, coll, bake, p.returncode, p.stderr)

    def invoke(self, context, event):
        try:
            self._coll, self._bake = self._setup(context)
        except TemplateError as e:
            select_only(context, e.objects)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self._proc = subprocess.Popen(self._bake.cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                      universal_newlines=True, env=self._bake.env())
        self._lines = queue.Queue()
        self._stderr = []

        def pump(stream, q):
            for line in stream:
                q.put(line)
            stream.close()

        threading.Thread(target=pump, args=(self._proc.stderr, self._lines), daemon=True).start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 100)
        context.workspace.status_text_set("cloudbake: baking %s (Esc cancels)" % self._coll.name)
        return {"RUNNING_MODAL"}

    def _end(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == "ESC":
            self._proc.terminate()  # cloudbake removes its temporary output on SIGTERM
            self._proc.wait()
            self._end(context)
            self._bake.cleanup()
            self.report({"WARNING"}, "Bake cancelled: nothing written")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        while not self._lines.empty():
            line = self._lines.get()
            self._stderr.append(line)
            m = _PROGRESS.search(line)
            if m:
                percent = int(m.group(1))
                context.window_manager.progress_update(percent)
                context.workspace.status_text_set("cloudbake: baking %s %d%% (Esc cancels)" % (self._coll.name, percent))
        if self._proc.poll() is None:
            return {"RUNNING_MODAL"}
        self._proc.wait()
        while not self._lines.empty():
            self._stderr.append(self._lines.get())
        self._end(context)
        return self._finish(context, self._coll, self._bake, self._proc.returncode, "".join(self._stderr))


def run_cloudbake(args, cwd=None):
    exe = find_cloudbake()
    if not exe:
        raise TemplateError("cloudbake not found: set its path in the add-on's preferences or put it on PATH")
    p = subprocess.run([exe] + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                       universal_newlines=True, cwd=cwd)
    if p.returncode != 0:
        raise TemplateError(_error_text(p.stderr))
    return p.stdout


def variation_ellipsoids(coll):
    """The template's ellipsoids varied by its variation seed (eq. 2.50-2.55), as cloudbake
    varies them (`cloudbake --print-instances`): [(center, radii)] in y-up metres."""
    folder = tempfile.mkdtemp(prefix="cloudbake-editor-")
    try:
        path = os.path.join(folder, "template.json")
        export_template(coll, path)
        out = json.loads(run_cloudbake([path, "--print-instances"]))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    inst = out["instances"][0]
    return [(e["center"], e["radii"]) for e in inst["ellipsoids"]]


def show_variation(context, coll):
    """Outlines of the varied ellipsoids in the template's child collection "… variation"
    (wire spheres, not part of the template), replacing the previous preview."""
    name = "%s variation" % coll.name
    prev = coll.children.get(name)
    if prev is None:
        prev = bpy.data.collections.new(name)
        coll.children.link(prev)
    for ob in list(prev.objects):
        bpy.data.objects.remove(ob, do_unlink=True)
    for i, (c, r) in enumerate(variation_ellipsoids(coll)):
        ob = bpy.data.objects.new("%s.%d" % (name, i), None)
        ob.empty_display_type = "SPHERE"
        ob.empty_display_size = 1.0
        ob.location = convert.yup_to_zup(c)
        ob.scale = convert.radii_yup_to_zup(r)
        ob.hide_select = True
        ob.hide_render = True
        prev.objects.link(ob)
    return prev


class CLOUDBAKE_OT_variation_next(bpy.types.Operator):
    """Next variation: increase the template's variation seed and outline the varied
    ellipsoids (eq. 2.50-2.55) before any bake"""
    bl_idname = "cloudbake.variation_next"
    bl_label = "Next variation"
    bl_options = {"REGISTER", "UNDO"}
    step: IntProperty(name="Step", default=1, description="How much to add to the seed (-1: previous)")

    def execute(self, context):
        coll = _require_template(self, context)
        if coll is None:
            return {"CANCELLED"}
        t = coll.cloudbake_template
        t.variation_seed = max(0, t.variation_seed + self.step)
        if t.variation_position == 0 and t.variation_radius == 0:
            # The thesis's factors (eq. 2.50-2.55) when the template has none.
            t.variation_position, t.variation_radius = 0.5, 0.1
        try:
            show_variation(context, coll)
        except TemplateError as e:
            select_only(context, e.objects)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, "Variation seed %d" % t.variation_seed)
        return {"FINISHED"}


# ----------------------------------------------------------------------------- fields and scenes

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
        coll = _require_template(self, context)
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


class VIEW3D_PT_cloudbake_template(bpy.types.Panel):
    bl_label = "Cloud template"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "cloudbake"

    def draw(self, context):
        layout = self.layout
        layout.prop(context.scene, "cloudbake_active_template", text="Template")
        row = layout.row(align=True)
        row.operator(CLOUDBAKE_OT_template_new.bl_idname, text="New", icon="ADD")
        row.operator(CLOUDBAKE_OT_template_import.bl_idname, text="Import", icon="IMPORT")
        row.operator(CLOUDBAKE_OT_template_export.bl_idname, text="Export", icon="EXPORT")
        coll = active_template(context)
        if coll is None:
            return
        t = coll.cloudbake_template
        layout.operator(CLOUDBAKE_OT_ellipsoid_add.bl_idname, icon="MESH_UVSPHERE")
        col = layout.column()
        for prop in ("template_name", "voxel_size", "preview_voxel_size", "density_scale"):
            col.prop(t, prop)
        box = layout.box()
        box.label(text="Noise")
        for prop in ("noise_seed", "noise_space", "noise_scale", "noise_feature_size", "noise_octaves"):
            box.prop(t, prop)
        box = layout.box()
        box.label(text="Threshold")
        box.prop(t, "threshold_boundary")
        box.prop(t, "threshold_falloff")
        box = layout.box()
        box.label(text="Variation (eq. 2.50-2.55)")
        for prop in ("variation_seed", "variation_position", "variation_radius", "variation_connected"):
            box.prop(t, prop)
        row = box.row(align=True)
        row.operator(CLOUDBAKE_OT_variation_next.bl_idname, text="Previous", icon="TRIA_LEFT").step = -1
        row.operator(CLOUDBAKE_OT_variation_next.bl_idname, text="Next variation", icon="TRIA_RIGHT").step = 1
        box = layout.box()
        box.label(text="Animation (bakes the current frame)")
        for prop in ("animation_frames", "animation_fps", "animation_wind", "animation_evolution"):
            box.prop(t, prop)
        row = layout.row(align=True)
        row.operator(CLOUDBAKE_OT_make_field.bl_idname, icon="OUTLINER_OB_GROUP_INSTANCE")
        row.operator(CLOUDBAKE_OT_scene_export.bl_idname, text="Export scene", icon="EXPORT")
        row = layout.row(align=True)
        op = row.operator(CLOUDBAKE_OT_bake.bl_idname, text="Preview", icon="PLAY")
        op.preview = True
        row.operator(CLOUDBAKE_OT_bake.bl_idname, text="Bake", icon="RENDER_STILL")


_classes = (CloudbakeTemplateSettings, CloudbakePreferences, CLOUDBAKE_OT_template_new,
            CLOUDBAKE_OT_ellipsoid_add, CLOUDBAKE_OT_template_import, CLOUDBAKE_OT_template_export,
            CLOUDBAKE_OT_bake, CLOUDBAKE_OT_variation_next, CLOUDBAKE_OT_make_field,
            CLOUDBAKE_OT_scene_export, VIEW3D_PT_cloudbake_template)


def _is_template(self, coll):
    return coll.cloudbake_template.is_template


def register():
    for c in _classes:
        bpy.utils.register_class(c)
    bpy.types.Collection.cloudbake_template = PointerProperty(type=CloudbakeTemplateSettings)
    bpy.types.Scene.cloudbake_active_template = PointerProperty(
        type=bpy.types.Collection, name="Active cloud template", poll=_is_template)


def unregister():
    del bpy.types.Scene.cloudbake_active_template
    del bpy.types.Collection.cloudbake_template
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
