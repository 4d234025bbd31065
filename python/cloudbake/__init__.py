"""cloudbake from Python: bake cloud templates and scenes into grids, render them.

The library of the ``cloudbake`` and ``cloudrender`` programs, in-process::

    import cloudbake
    grid = cloudbake.bake("examples/cumulus_humilis.json", voxel_size=20)
    grid.write("out/humilis.vdb")                    # the CLI's bytes
    rgba = cloudbake.render(grid, res=(540, 360))    # H x W x 4 float32, linear, premultiplied
    cloudbake.write_image(rgba, "out/humilis.png")   # the CLI's PNG

Errors are the CLI's: the same message (what it prints after ``cloudbake: ``) as an
``InputError`` (a ``ValueError``), ``LimitError`` or ``OutputError``, with the exit code the
CLI would return as ``exit_code``. See docs/python.md.
"""
import os
import sys

# Nothing heavy is imported here: `import cloudbake` costs a millisecond. The extensions are
# imported when first needed, each with what its executable loads: _cloudbake (load, bake,
# Grid) brings OpenVDB's libraries, as cloudbake does; _cloudrender (render, write_image)
# does not, as cloudrender does not. json, tempfile, re are imported where they are used.
from ._errors import CloudbakeError, InputError, LimitError, OutputError


def _check_extensions():
    # The extensions are imported later, but a package without them (the source tree's
    # python/cloudbake/, on a path before the build's) must fail here, as it did when it
    # imported them at once: callers such as the Blender add-on try the next folder then.
    from importlib.machinery import EXTENSION_SUFFIXES  # loaded with the interpreter
    here = os.listdir(os.path.dirname(os.path.abspath(__file__)))
    for name in ("_cloudbake", "_cloudrender"):
        if not any(name + suffix in here for suffix in EXTENSION_SUFFIXES):
            raise ImportError("cloudbake: the extension %s is not built beside %s (build the project; see docs/python.md)"
                              % (name, __file__), name=__name__ + "." + name)


_check_extensions()

__all__ = ["load", "bake", "render", "write_image", "Grid", "CloudbakeError", "InputError", "LimitError", "OutputError"]


def _baker():
    """The _cloudbake extension, its Grid completed with the Python methods on first import."""
    module = sys.modules.get(__name__ + "._cloudbake")
    if module is None or not hasattr(module.Grid, "to_pyopenvdb"):
        module = _extension("_cloudbake")
        module.Grid.to_pyopenvdb = _to_pyopenvdb
        module.Grid.__repr__ = _repr
        module.Grid.__doc__ = _GRID_DOC
    return module


def _extension(name):
    # Through the import system, not `from . import`: that would ask this package's
    # __getattr__ first, which is what calls here.
    full = __name__ + "." + name
    module = sys.modules.get(full)
    if module is None:
        __import__(full)
        module = sys.modules[full]
    return module


def _renderer():
    return _extension("_cloudrender")


def __getattr__(name):
    # Grid and __version__ without importing anything until they are asked for. An extension
    # that does not import makes them missing attributes (so that hasattr(cloudbake, "Grid")
    # tells a caller, as a failed `import cloudbake` used to, that the module is unusable);
    # bake() and render() raise the ImportError itself.
    loaders = {"Grid": lambda: _baker().Grid, "__version__": lambda: _renderer().__version__,
               "_cloudbake": _baker, "_cloudrender": _renderer}
    if name not in loaders:
        raise AttributeError("module %r has no attribute %r" % (__name__, name))
    try:
        return loaders[name]()
    except ImportError as e:
        raise AttributeError("cloudbake.%s: the extension does not import: %s" % (name, e)) from e


def _is_grid(obj):
    # Without importing _cloudbake: a Grid exists only once it has been imported.
    module = sys.modules.get(__name__ + "._cloudbake")
    return module is not None and isinstance(obj, module.Grid)


def _source(path_or_dict):
    """(text or path, is_text): a dict goes to the parser as JSON text, anything else is a path."""
    if isinstance(path_or_dict, dict):
        import json
        return json.dumps(path_or_dict), True
    if isinstance(path_or_dict, (str, bytes, os.PathLike)):
        return os.fsdecode(path_or_dict), False
    raise TypeError("expected a path or a dict, got %s" % type(path_or_dict).__name__)


def _frames_text(frames):
    if frames is None:
        return ""
    if isinstance(frames, bool):
        raise TypeError("frames: expected an int, 'A-B', (first, last) or a range")
    if isinstance(frames, int):
        return str(frames)
    if isinstance(frames, str):
        return frames
    if isinstance(frames, range) and frames.step == 1 and len(frames) > 0:
        return "%d-%d" % (frames.start, frames.stop - 1)
    if isinstance(frames, (tuple, list)) and len(frames) == 2 and all(isinstance(f, int) for f in frames):
        return "%d-%d" % (frames[0], frames[1])
    raise TypeError("frames: expected an int, 'A-B', (first, last) or a range, got %r" % (frames,))


def load(path_or_dict):
    """The template or scene as cloudbake resolves it: every default filled in.

    ``path_or_dict``: a template or scene file (``"-"`` reads standard input), or a dict of
    the same JSON (serialised and read by the same parser; its errors name no file, only the
    JSON pointer). Returns a dict, what ``cloudbake FILE --print-input`` prints, with the key
    ``"kind"`` added (``"template"`` or ``"scene"``). Raises InputError exactly where the
    CLI exits 2 or 3, with the CLI's message.
    """
    import json
    kind, text = _baker().load(*_source(path_or_dict))
    resolved = json.loads(text)
    resolved["kind"] = kind
    return resolved


def bake(input, voxel_size=None, seed=None, frames=None, threads=0, progress=None, velocity=True, max_voxels=None, lod=1):
    """Bake a template or scene (a path or a dict) into a Grid held in memory.

    ``voxel_size``, ``seed``, ``frames``, ``threads`` are the CLI's ``--voxel-size``,
    ``--seed``, ``--frames`` (an int, ``"A-B"``, ``(first, last)`` or a range) and
    ``--threads`` (0: all cores; the grid is identical for any count); ``velocity=False`` is
    ``--no-velocity``; ``max_voxels`` is ``--max-voxels`` (a bake estimated past it raises
    LimitError before anything is allocated; default: what fits in half of the memory);
    ``lod`` is ``--lod N``: ``write()`` (and ``render()``) then put N levels of detail in the
    file, ``density_level_1`` ..., the bytes ``cloudbake --lod N`` writes (1: the grid alone).
    A sequence (``frames`` given, or the input's ``animation.frames``) returns a list of
    Grids, one per frame; a still bake one Grid.

    ``progress``: called as ``progress(fraction)``, fraction in [0, 1] rising to 1.0, on the
    calling thread (with the GIL) about every 50 ms while the bake runs without the GIL. An
    exception it raises stops the bake and propagates; so does Ctrl-C (KeyboardInterrupt).
    """
    text, is_text = _source(input)
    return _baker().bake(text, is_text, None if voxel_size is None else float(voxel_size),
                           None if seed is None else int(seed), _frames_text(frames), int(threads),
                           not velocity, None if max_voxels is None else int(max_voxels), int(lod), progress)


def render(grid_or_path, scene=None, res=None, lighting="ontogenetic", samples=None, threads=0,
           transparent=False, kappa=None, camera=None, look_at=None, fov=None, progress=None,
           shutter=None, fps=None, lod_bias=0.0, no_lod=False, output=None):
    """Render a Grid or a VDB/NanoVDB file as cloudrender does.

    Returns a float32 array of shape (H, W, 4): linear, alpha-premultiplied RGBA, rows from
    the top, the pixels ``cloudrender -o OUT.exr`` writes (before its half-float rounding).
    With ``output`` (a .png or .exr path) the image is written instead, exactly as
    ``cloudrender -o OUTPUT`` writes it (a physically lit PNG tone-mapped as cloudrender does),
    and None is returned: no array, so NumPy is never imported.
    ``scene``: a scene file (camera, sun, background, shading, ocean); ``res``: (W, H);
    ``lighting``: ``"ontogenetic"``, ``"physical"`` or None for the scene's model;
    ``samples``, ``threads``, ``transparent``, ``kappa``, ``camera``, ``look_at`` (x, y, z in
    the grid's world), ``fov`` (degrees): the flags of the same names (None: the scene's, or
    the default); ``shutter``, ``fps``: ``--shutter`` (motion blur over that many frames,
    from the grid's velocity) and ``--fps``; ``lod_bias``, ``no_lod``: ``--lod-bias`` and
    ``--no-lod`` (a grid baked with ``lod`` > 1). A Grid is rendered from the bytes it
    would write (one serialisation, in memory), so its image is that of its file; with a
    shutter they go to a temporary file first (cloudrender reads the velocity from a file).

    ``progress``: called as ``progress(fraction)`` about every 50 ms on the calling thread,
    the fraction of the image's tiles done, ending with 1.0 (the light passes before the
    first tile report nothing; the reference tracer reports nothing). An exception it raises,
    or Ctrl-C, stops the render at its next tile and propagates; nothing is returned.
    """
    if res is not None:
        res = (float(res[0]), float(res[1]))
    if _is_grid(grid_or_path) and shutter:
        # cloudrender reads the velocity of --shutter with OpenVDB from a file: the Grid's bytes
        # go to a temporary one (the cost of a write()), which is then rendered as a path.
        import tempfile
        with tempfile.TemporaryDirectory(prefix="cloudbake-") as folder:
            path = os.path.join(folder, "grid.vdb")
            grid_or_path.write(path)
            return render(path, scene, res, lighting, samples, threads, transparent, kappa, camera, look_at, fov,
                          progress, shutter, fps, lod_bias, no_lod, output)
    source = grid_or_path._serialized() if _is_grid(grid_or_path) else os.fsdecode(grid_or_path)
    return _renderer().render(source, "" if scene is None else os.fsdecode(scene), res, lighting or "",
                             samples, int(threads), bool(transparent), kappa, camera, look_at, fov,
                             None if shutter is None else float(shutter), None if fps is None else float(fps),
                             float(lod_bias), bool(no_lod), "" if output is None else os.fsdecode(output), progress)


def write_image(array, path, transparent=False):
    """Write an (H, W, 4) linear premultiplied RGBA array as cloudrender writes images.

    ``.png``: 8-bit sRGB, dithered exactly as cloudrender's (RGB, or RGBA with straight alpha
    when ``transparent``); ``.exr``: linear half-float RGBA through cloudrender's OpenImageIO
    module. The file appears whole or not at all. (cloudrender tone-maps a physically lit
    image before its PNG; pass such an image through your own tone mapping first.)
    """
    _renderer().write_image(array, os.fsdecode(path), bool(transparent))


def _to_pyopenvdb(self):
    """This grid as a pyopenvdb FloatGrid (metadata included).

    Cost: the grid is written to a temporary .vdb and read back by pyopenvdb (about the time
    of ``write()`` plus OpenVDB's read); pyopenvdb must import (Debian: python3-openvdb).
    """
    import tempfile

    import pyopenvdb
    with tempfile.TemporaryDirectory(prefix="cloudbake-") as folder:
        path = os.path.join(folder, "grid.vdb")
        self.write(path)
        return pyopenvdb.read(path, "density")


def _repr(self):
    return "<cloudbake.Grid %s voxels, voxel %g, bbox %s%s>" % (
        self.active_voxel_count, self.voxel_size, self.active_bbox,
        "" if self.frame is None else ", frame %d" % self.frame)


_GRID_DOC = """A baked density grid in memory (what bake() returns).

Properties: ``voxel_size`` (world units), ``transform`` (4x4, OpenVDB's convention: row
vectors, translation in the last row), ``active_bbox`` (inclusive index box ((i, j, k), (i, j,
k))), ``active_voxel_count``, ``leaf_count``, ``metadata`` (the dict the file will hold:
class, name and cloudbake_* keys), ``frame`` (None for a still grid), ``has_velocity``.

Methods: ``to_numpy(box=None)`` a dense float32 copy over ``box`` (default: the active box),
indexed [x, y, z] (x slowest) like pyopenvdb's ``copyToArray``; ``write(path, half=False)``
``.vdb`` or ``.nvdb`` with exactly the CLI's bytes; ``to_bytes(format="vdb", half=False)``;
``to_pyopenvdb()``.
"""
