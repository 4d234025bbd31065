"""Templates as Blender data: the numbers of a template file <-> editor values, no bpy.

The editor (editor/) keeps a template as a collection of ellipsoid empties plus a
property group of its parameters. Blender stores those as 32-bit floats, a template file
holds 64-bit numbers (1250.3 or 0.6 are not floats), so an imported template also keeps
its file's numbers (the document, and each ellipsoid's centre and radii) as ID
properties, which are doubles. Exporting takes the file's number wherever the editor's
value is still that number rounded to 32 bits (nothing was changed there), and the
editor's value otherwise, written as the shortest decimal that reads back as the same
32-bit float (a radius typed as 0.7 is exported as 0.7, not 0.699999988). So an import
followed by an export reproduces the file's numbers exactly, and every edit shows.

Coordinates: an ellipsoid's centre and radii are y-up metres in the file and z-up scene
units in Blender; convert.py's yup_to_zup / zup_to_yup and radii_yup_to_zup /
radii_zup_to_yup are the only conversions.
"""
import copy
import struct

# Template parameters the editor exposes: (property name, JSON path, kind).
PARAMETERS = (
    ("template_name", ("name",), "string"),
    ("voxel_size", ("voxel_size",), "float"),
    ("density_scale", ("density_scale",), "float"),
    ("noise_seed", ("noise", "seed"), "int"),
    ("noise_space", ("noise", "space"), "enum"),
    ("noise_scale", ("noise", "scale"), "float"),
    ("noise_feature_size", ("noise", "feature_size"), "float"),
    ("noise_octaves", ("noise", "octaves"), "int"),
    ("threshold_boundary", ("threshold", "boundary"), "float"),
    ("threshold_falloff", ("threshold", "falloff"), "float"),
    ("variation_seed", ("variation", "seed"), "int"),
    ("variation_position", ("variation", "position"), "float"),
    ("variation_radius", ("variation", "radius"), "float"),
    ("variation_connected", ("variation", "connected"), "bool"),
    # Animation: a template without the section is one still grid; the section appears in
    # the export once one of these differs from its default.
    ("animation_frames", ("animation", "frames"), "ints"),
    ("animation_fps", ("animation", "fps"), "float"),
    ("animation_wind", ("animation", "wind"), "floats"),
    ("animation_evolution", ("animation", "evolution"), "float"),
)

# Per-ellipsoid keys the editor keeps as they are in the file (ID properties
# cloudbake_velocity, cloudbake_growth of the ellipsoid's empty; y-up m/s).
ELLIPSOID_MOTION = ("velocity", "growth")


def f32(v):
    """v rounded to a 32-bit float (what a Blender float property holds)."""
    return struct.unpack("<f", struct.pack("<f", float(v)))[0]


def shortest(v):
    """The shortest decimal that reads back as the 32-bit float v (as a Python float)."""
    v = f32(v)
    for digits in range(1, 18):
        s = "%.*g" % (digits, v)
        if f32(float(s)) == v:
            out = float(s)
            return int(out) if out.is_integer() and abs(out) < 2 ** 53 else out
    return v


def same32(file_value, editor_value):
    """True when the editor's 32-bit value is the file's number rounded to 32 bits."""
    return f32(file_value) == f32(editor_value)


def get_path(doc, path, default=None):
    for key in path:
        if not isinstance(doc, dict) or key not in doc:
            return default
        doc = doc[key]
    return doc


def set_path(doc, path, value):
    for key in path[:-1]:
        doc = doc.setdefault(key, {})
    doc[path[-1]] = value


def merge_parameters(original, resolved, values):
    """The template document to export, without its ellipsoids.

    original: the file's document as written (or {} for a new template), resolved: the
    same with the schema's defaults, values: {property name: editor value}. A value the
    editor did not change keeps the file's spelling (or its absence: a default stays
    implicit)."""
    out = copy.deepcopy(original) if original else {}
    out["cloudbake"] = 1
    out.pop("ellipsoids", None)
    for name, path, kind in PARAMETERS:
        if name not in values:
            continue
        value = values[name]
        before = get_path(resolved, path)
        if kind == "float":
            if before is not None and same32(before, value):
                continue
            set_path(out, path, shortest(value))
        elif kind == "floats":
            value = list(value)
            if before is not None and len(before) == len(value) and all(same32(a, b) for a, b in zip(before, value)):
                continue
            set_path(out, path, [shortest(v) for v in value])
        elif kind == "ints":
            value = [int(v) for v in value]
            if before is not None and list(before) == value:
                continue
            set_path(out, path, value)
        elif before != value:
            set_path(out, path, value)
    noise = out.get("noise")
    if isinstance(noise, dict):
        # Each noise space has its own frequency key and cloudbake refuses the other one
        # (docs/FORMATS.md): scale belongs to ellipsoid space, feature_size to world space.
        noise.pop("scale" if noise.get("space") == "world" else "feature_size", None)
    return out


def export_number(file_value, editor_value):
    """One coordinate: the file's number if unchanged (to 32 bits), else the editor's."""
    if file_value is not None and same32(file_value, editor_value):
        return file_value
    return shortest(editor_value)


def export_vector(file_vector, editor_vector):
    if file_vector is not None and len(file_vector) == len(editor_vector) and all(
            same32(a, b) for a, b in zip(file_vector, editor_vector)):
        return [float(a) if not float(a).is_integer() else int(a) for a in file_vector]
    return [shortest(b) for b in editor_vector]


# ----------------------------------------------------------------------------- meshes
# A template's `meshes` (docs/FORMATS.md, "Meshes"): closed OBJ or PLY files beside the
# template. The editor reads them back as mesh objects and writes its mesh objects as OBJ.

class MeshFileError(ValueError):
    pass


def _ply_type(name):
    table = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
             "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I",
             "float": "f", "float32": "f", "double": "d", "float64": "d"}
    if name not in table:
        raise MeshFileError("unknown PLY type %r" % name)
    return table[name]


def _read_ply(data, path):
    end = data.find(b"end_header")
    if end < 0:
        raise MeshFileError("%s: no end_header" % path)
    nl = data.find(b"\n", end)
    header = data[:end].decode("ascii", "replace").splitlines()
    body = data[nl + 1:]
    fmt, elements = None, []
    for line in header[1:]:
        t = line.split()
        if not t or t[0] in ("comment", "obj_info"):
            continue
        if t[0] == "format":
            fmt = t[1]
        elif t[0] == "element":
            elements.append((t[1], int(t[2]), []))
        elif t[0] == "property":
            elements[-1][2].append((t[-1], t[1] == "list", t[2:-1] if t[1] == "list" else t[1:2]))
    if fmt not in ("ascii", "binary_little_endian"):
        raise MeshFileError("%s: PLY format %r, expected ascii or binary_little_endian" % (path, fmt))
    verts, faces = [], []
    if fmt == "ascii":
        tokens = iter(body.decode("ascii", "replace").split())
        read = lambda code: float(next(tokens))  # noqa: E731
    else:
        pos = [0]

        def read(code):
            v = struct.unpack_from("<" + code, body, pos[0])[0]
            pos[0] += struct.calcsize(code)
            return v
    for name, count, props in elements:
        for _ in range(count):
            vals = {}
            for pname, is_list, types in props:
                if is_list:
                    n = int(read(_ply_type(types[0])))
                    vals[pname] = [int(read(_ply_type(types[1]))) for _ in range(n)]
                else:
                    vals[pname] = read(_ply_type(types[0]))
            if name == "vertex":
                verts.append((float(vals["x"]), float(vals["y"]), float(vals["z"])))
            elif name == "face":
                faces.append(vals.get("vertex_indices", vals.get("vertex_index", [])))
    return verts, faces


def read_mesh(path):
    """(vertices, faces) of an OBJ or PLY file as cloudbake reads it (0-based indices, the
    file's own coordinates). Raises MeshFileError or OSError."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:3] == b"ply":
        return _read_ply(data, path)
    verts, faces = [], []
    for no, raw in enumerate(data.decode("utf-8", "replace").splitlines(), 1):
        line = raw.split("#", 1)[0].split()
        if not line:
            continue
        try:
            if line[0] == "v":
                verts.append((float(line[1]), float(line[2]), float(line[3])))
            elif line[0] == "f":
                face = []
                for tok in line[1:]:
                    i = int(tok.split("/")[0])
                    face.append(i - 1 if i > 0 else len(verts) + i)
                faces.append(face)
        except (ValueError, IndexError):
            raise MeshFileError("%s:%d: cannot read %r" % (path, no, raw.strip()))
    return verts, faces


def write_obj(path, vertices, faces, comment=""):
    """An OBJ of y-up vertices and polygons (0-based), numbers as shortest float32 decimals."""
    lines = ["# %s" % comment] if comment else []
    lines += ["v %r %r %r" % tuple(float(shortest(c)) for c in v) for v in vertices]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in faces]
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


def open_edges(faces):
    """The number of edges not shared by exactly two faces (0: a closed mesh)."""
    count = {}
    for face in faces:
        for a, b in zip(face, list(face[1:]) + [face[0]]):
            key = (a, b) if a < b else (b, a)
            count[key] = count.get(key, 0) + 1
    return sum(1 for n in count.values() if n != 2)
