"""Templates as collections: a template collection <-> a template document (template_io's
exactness rules), its file's import and export, and the operators that make a template,
add an ellipsoid and import or export a template file.

Ellipsoids are empties displayed as spheres of radius 1 (the scale is the radii). Ellipsoids
in the file are axis-aligned: a rotated ellipsoid empty is refused on export with its name
(clear the rotation with Alt+R). Numbers survive an import and export exactly.
"""
import json
import os
import tempfile

import bpy
from bpy.props import FloatVectorProperty, StringProperty

from .. import convert, scene_format, template_io
from .errors import TemplateError, require_template, select_only
from .meshes import _meshes, _mesh_entries, import_meshes, write_mesh_files
from .settings import active_template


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
    import_meshes(coll, doc, path)
    coll["cloudbake_source"] = os.path.abspath(path)
    return coll


def _rotation_free(ob):
    loc, rot, scale = ob.matrix_world.decompose()
    return rot.angle < 1e-6 if hasattr(rot, "angle") else True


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
    # The mesh files first, then the template that names them.
    write_mesh_files(coll, folder, files)
    write_json_atomic(path, doc)
    return doc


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
        coll = require_template(self, context)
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
