"""Grid names, types and metadata of a VDB file, asked of a reader that knows the format.

The add-on parses no VDB bytes itself. It asks, in this order:

* ``cloudrender --info FILE`` — cloudbake's own reader (vdb/ in the repository), which
  prints the file's grids as JSON (docs/FORMATS.md, "cloudrender --info"); it reads
  every file version cloudrender renders (222–225, half grids included) and NanoVDB;
* ``pyopenvdb`` (python3-openvdb) when cloudrender is not found — Debian's Blender runs
  on the system Python 3.11, where it usually imports.

cloudrender is found as $CLOUDBAKE_CLOUDRENDER, else beside the `cloudbake` the add-on
uses (editor.find_cloudbake: the preference, PATH, the repository's build/), else on PATH,
else in the repository's build/render/. No bpy here: tests import this module alone.
"""
import json
import os
import shutil
import subprocess


class VDBFormatError(ValueError):
    """The file is not a VDB file the reader accepts (its message says why)."""


def find_cloudrender(cloudbake=None):
    """The cloudrender to ask, or None."""
    env = os.environ.get("CLOUDBAKE_CLOUDRENDER")
    if env:
        return env if os.path.isfile(env) else None
    candidates = []
    if cloudbake:
        candidates.append(os.path.join(os.path.dirname(cloudbake), "cloudrender"))
        # the build tree: build/bake/cloudbake beside build/render/cloudrender
        candidates.append(os.path.join(os.path.dirname(cloudbake), "..", "render", "cloudrender"))
    found = shutil.which("cloudrender")
    if found:
        candidates.append(found)
    here = os.path.dirname(os.path.abspath(__file__))
    candidates.append(os.path.join(here, "..", "..", "build", "render", "cloudrender"))
    for p in candidates:
        p = os.path.normpath(p)
        if os.path.isfile(p) and os.access(p, os.X_OK):
            return p
    return None


def read_info_cloudrender(path, cloudrender):
    """`cloudrender --info path` as parsed JSON; VDBFormatError with its message."""
    try:
        r = subprocess.run([cloudrender, "--info", path], capture_output=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise VDBFormatError("%s: cannot run %s: %s" % (path, cloudrender, e))
    if r.returncode != 0:
        msg = r.stderr.decode("utf-8", "replace").strip() or "exit status %d" % r.returncode
        raise VDBFormatError(msg)
    return json.loads(r.stdout.decode("utf-8"))


def read_grids_cloudrender(path, cloudrender):
    """[{"name", "type", "metadata"}] as read_grids returns them, from cloudrender."""
    info = read_info_cloudrender(path, cloudrender)
    return [{"name": g["name"], "type": g["type"], "metadata": dict(g["metadata"])}
            for g in info["grids"]]


def read_grids_pyopenvdb(path):
    """The same from pyopenvdb (types are value types there: "float")."""
    import pyopenvdb
    grids = []
    for meta in pyopenvdb.readAllGridMetadata(path):
        md = dict(meta.metadata)
        for k, v in md.items():  # vec3i/vec3d metadata come as tuples; JSON gives lists
            if isinstance(v, tuple):
                md[k] = list(v)
        grids.append({"name": meta.name, "type": meta.valueTypeName, "metadata": md})
    return grids


def read_grids(path, cloudbake=None):
    """(grids, reader): reader is 'cloudrender' or 'pyopenvdb'.

    cloudrender reports the tree type ("Tree_float_5_4_3"), pyopenvdb the value type
    ("float"); callers use `is_float_grid`.
    """
    exe = find_cloudrender(cloudbake)
    if exe:
        return read_grids_cloudrender(path, exe), "cloudrender"
    try:
        import pyopenvdb  # noqa: F401
    except Exception:  # ImportError, or an ABI mismatch with Blender's Python
        raise VDBFormatError("%s: neither cloudrender (set CLOUDBAKE_CLOUDRENDER) nor pyopenvdb "
                             "is available to read the file" % path)
    try:
        return read_grids_pyopenvdb(path), "pyopenvdb"
    except Exception as e:
        raise VDBFormatError("%s: %s" % (path, e))


def is_float_grid(grid):
    t = grid["type"]
    return t in ("float", "half") or t.startswith("Tree_float_") or t.startswith("Tree_half_")


def cloudbake_metadata(grids, grid_name="density"):
    """The cloudbake_* metadata of the grid named grid_name, or {} for foreign grids."""
    for g in grids:
        if g["name"] == grid_name:
            return {k: v for k, v in g["metadata"].items() if k.startswith("cloudbake_")}
    return {}


def density_depth(path, grid_name="density"):
    """The grid's largest value times the thinnest side of its active voxels' box in world
    units (metres for cloudbake's grids): the cloud's optical depth per unit of kappa, at
    most, across its thinnest direction. From pyopenvdb (which reads the values); None when
    pyopenvdb is missing or cannot read the grid (the caller then assumes a thin cloud)."""
    try:
        import pyopenvdb
        grid = pyopenvdb.read(path, grid_name)
        lo, hi = grid.evalActiveVoxelBoundingBox()
        voxel = grid.transform.voxelSize()
        largest = float(grid.evalMinMax()[1])
    except Exception:  # ImportError, an ABI mismatch with Blender's Python, a bad file
        return None
    sides = [(hi[a] - lo[a] + 1) * float(voxel[a]) for a in range(3)]
    if not (largest > 0.0) or min(sides) <= 0.0:
        return 0.0
    return largest * min(sides)
