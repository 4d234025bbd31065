"""A template's meshes: every mesh object of the template collection is one of the
template's `meshes` (docs/FORMATS.md, "Meshes").

Export writes each as an OBJ beside the template (TEMPLATE_meshes/OBJECT.obj: its evaluated
geometry, modifiers applied, placed in y-up metres, with translate [0, 0, 0] and scale 1),
after checking that it is closed; a mesh imported from a template and not edited since
keeps its file (copied beside the exported template under the same relative name) and its
translate and scale. Import reads a template's OBJ or PLY files back as mesh objects.
"""
import hashlib
import json
import os
import shutil
import struct

import bpy

from .. import convert, template_io
from .errors import TemplateError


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


def import_meshes(coll, doc, path):
    """The mesh objects of the template file `path` (document `doc`), placed by each entry's
    translate and scale; each remembers its entry, its file and a fingerprint, so export
    keeps the file of a mesh that was not edited."""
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


def write_mesh_files(coll, folder, files):
    """The mesh files `files` (from _mesh_entries) under `folder`, each through a temporary
    file, so a failed export leaves no half-written mesh."""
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
