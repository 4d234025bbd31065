"""Render a VDB with Blender's Cycles, with cloudrender's camera flags.

    blender -b --factory-startup -P python/blender_render.py -- IN.vdb OUT.png [flags]

Flags (the camera flags are cloudrender's, in the VDB's y-up world coordinates, metres):
  --res WxH            image size (default 540x360, or the scene file's camera.resolution)
  --camera X,Y,Z       camera position; without it the camera frames the grid's active
                       bounding box from +z exactly as cloudrender does
  --look-at X,Y,Z      point looked at (default: the active bounding box's centre)
  --up X,Y,Z           up vector (default 0,1,0)
  --fov DEG            vertical field of view (default 30)
  --kappa K            extinction per metre per unit density (default 0.01, or the scene
                       file's shading.kappa)
  --scene FILE         cloudbake scene file: camera, sun, background, shading.kappa
  --samples N          Cycles samples per pixel (default 64)
  --transparent        transparent film: RGBA PNG, alpha = the cloud's opacity
  --threads N          render threads (default 0 = all cores)
  --tile N             Cycles tile size in pixels (default 64)
  --volume-bounces N   Cycles volume bounces (default 1)
  --scale S            scene units per metre for the import (default 1)
  --grid NAME          grid to render (default density, else the first float grid)

It puts python/ on sys.path and registers the add-on itself, so it works with
--factory-startup on a fresh machine. Errors exit 2 (usage), 3 (bad input file),
5 (output), with a message that starts with "blender_render:".
"""
import math
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

PROG = "blender_render"
EXIT_USAGE, EXIT_INPUT, EXIT_OUTPUT = 2, 3, 5

USAGE = ("usage: blender -b --factory-startup -P python/blender_render.py -- IN.vdb OUT.png "
         "[--res WxH] [--camera X,Y,Z] [--look-at X,Y,Z] [--up X,Y,Z] [--fov DEG] "
         "[--kappa K] [--scene FILE] [--samples N] [--transparent] [--threads N] "
         "[--tile N] [--volume-bounces N] [--scale S] [--grid NAME]")

# Defaults shared with cloudrender (render/): fov, resolution, up vector.
DEFAULT_FOV = 30.0
DEFAULT_RES = (540, 360)
# Sun and sky when no scene file gives them: cloudrender's defaults (render/include/
# cloudbake/render/scene.h Sun, shading.h Background), linear RGB.
DEFAULT_SUN = {"direction": (0.3, 1.0, 0.4), "color": (1.0, 0.97, 0.9), "strength": 4.0}
DEFAULT_SKY = {"zenith": (0.16, 0.34, 0.72), "horizon": (0.58, 0.70, 0.88)}


_registered = False


class UserError(Exception):
    def __init__(self, code, message):
        super().__init__(message)
        self.code = code


def _vec3(flag, text):
    parts = text.split(",")
    try:
        v = tuple(float(p) for p in parts)
    except ValueError:
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise UserError(EXIT_USAGE, "%s: found '%s', expected X,Y,Z (three finite numbers)"
                        % (flag, text))
    return v


def _int(flag, text, lo, hi):
    try:
        v = int(text)
    except ValueError:
        raise UserError(EXIT_USAGE, "%s: found '%s', expected an integer" % (flag, text))
    if not lo <= v <= hi:
        raise UserError(EXIT_USAGE, "%s: found %d, expected %d..%d" % (flag, v, lo, hi))
    return v


def _float(flag, text, positive=True):
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not math.isfinite(v) or (positive and v <= 0.0):
        raise UserError(EXIT_USAGE, "%s: found '%s', expected a %snumber"
                        % (flag, text, "positive " if positive else ""))
    return v


def parse_args(argv):
    """argv after '--' -> options dict. Raises UserError."""
    opts = {"res": None, "camera": None, "look_at": None, "up": None, "fov": None,
            "kappa": None, "scene": None, "samples": 64, "transparent": False,
            "threads": 0, "tile": 64, "volume_bounces": 1, "scale": 1.0, "grid": ""}
    positional = []
    it = iter(argv)
    takes = {"--res", "--camera", "--look-at", "--up", "--fov", "--kappa", "--scene",
             "--samples", "--threads", "--tile", "--volume-bounces", "--scale", "--grid"}
    for a in it:
        if a in ("-h", "--help"):
            print(USAGE)
            print(__doc__)
            raise SystemExit(0)
        if a == "--transparent":
            opts["transparent"] = True
            continue
        key, eq, val = a.partition("=")
        if key in takes:
            if not eq:
                val = next(it, None)
                if val is None:
                    raise UserError(EXIT_USAGE, "%s needs a value" % key)
            if key == "--res":
                w, x, h = val.lower().partition("x")
                opts["res"] = (_int("--res", w, 1, 65536), _int("--res", h, 1, 65536)) \
                    if x else None
                if opts["res"] is None:
                    raise UserError(EXIT_USAGE, "--res: found '%s', expected WxH" % val)
            elif key in ("--camera", "--look-at", "--up"):
                opts[key[2:].replace("-", "_")] = _vec3(key, val)
            elif key == "--fov":
                opts["fov"] = _float(key, val)
                if opts["fov"] >= 180.0:
                    raise UserError(EXIT_USAGE, "--fov: found %g, expected (0, 180)" % opts["fov"])
            elif key in ("--kappa", "--scale"):
                opts[key[2:]] = _float(key, val)
            elif key == "--scene":
                opts["scene"] = val
            elif key == "--samples":
                opts["samples"] = _int(key, val, 1, 1 << 20)
            elif key == "--threads":
                opts["threads"] = _int(key, val, 0, 1024)
            elif key == "--tile":
                opts["tile"] = _int(key, val, 8, 8192)
            elif key == "--volume-bounces":
                opts["volume_bounces"] = _int(key, val, 0, 1024)
            elif key == "--grid":
                opts["grid"] = val
            continue
        if a.startswith("-") and a != "-":
            raise UserError(EXIT_USAGE, "unknown option '%s'\n%s" % (a, USAGE))
        positional.append(a)
    if len(positional) != 2:
        raise UserError(EXIT_USAGE, "expected IN.vdb OUT.png, found %d positional "
                        "argument(s)\n%s" % (len(positional), USAGE))
    opts["input"], opts["output"] = positional
    return opts


def check_output(path):
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".png", ".exr"):
        raise UserError(EXIT_USAGE, "%s: output must end in .png or .exr" % path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UserError(EXIT_OUTPUT, "%s: output folder %s does not exist" % (path, folder))
    if not os.access(folder, os.W_OK):
        raise UserError(EXIT_OUTPUT, "%s: output folder %s is not writable" % (path, folder))
    if os.path.abspath(path) == os.path.abspath(folder):
        raise UserError(EXIT_OUTPUT, "%s: is a folder" % path)


def active_world_bbox(ob):
    """cloudrender's FogGrid::worldBBox() for the imported grid, in the VDB's world.

    The support of the trilinear density: index box of the active voxels (OpenVDB
    stores it in the grid metadata, file_bbox_min/max) grown by one voxel on every side,
    its 8 corners mapped by the grid's index-to-world transform (VolumeGrid.matrix_object
    in Blender). None for an empty grid.
    """
    from cloudbake_blender import vdb_meta
    from mathutils import Vector
    vol = ob.data
    grid = vol.grids[vol.grids.active_index]
    grids, _ = vdb_meta.read_header(vol.filepath)
    md = next((g["metadata"] for g in grids if g["name"] == grid.name), {})
    if "file_bbox_min" not in md:
        raise UserError(EXIT_INPUT, "%s: grid '%s' has no active-box metadata "
                        "(file_bbox_min/max); give --camera" % (vol.filepath, grid.name))
    lo, hi = md["file_bbox_min"], md["file_bbox_max"]
    if any(h < l for l, h in zip(lo, hi)):
        return None  # empty grid
    m = grid.matrix_object
    corners = [m @ Vector((x, y, z)) for x in (lo[0] - 1, hi[0] + 1)
               for y in (lo[1] - 1, hi[1] + 1) for z in (lo[2] - 1, hi[2] + 1)]
    return (tuple(min(c[i] for c in corners) for i in range(3)),
            tuple(max(c[i] for c in corners) for i in range(3)))


def default_camera(bbox, fov_deg, aspect, look_at=None):
    """cloudrender's frameCamera() (render/src/camera.cpp) without --camera.

    Look at the box centre (or --look-at) from +z; the box's x/y extent with a 10%
    margin (0.55 = 1.1 / 2) must fit the vertical and the horizontal field of view; the
    distance is measured from the box's +z face. An empty grid frames a unit box.
    """
    if bbox is None:
        centre, ext, front_z = (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), None
    else:
        lo, hi = bbox
        centre = tuple(0.5 * (a + b) for a, b in zip(lo, hi))
        ext = tuple(b - a for a, b in zip(lo, hi))
        front_z = hi[2]
    target = tuple(look_at) if look_at is not None else centre
    tan_half = math.tan(math.radians(fov_deg) / 2.0)
    dist = max(0.55 * ext[1] / tan_half, 0.55 * ext[0] / (tan_half * aspect))
    if not dist > 0.0:
        dist = 1.0
    z = (centre[2] if front_z is None else front_z) + dist
    return (target[0], target[1], z), target


def clear_scene():
    """Empty the factory scene (cube, camera, lamp) and everything a previous job made."""
    import bpy
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob, do_unlink=True)
    for coll in (bpy.data.volumes, bpy.data.materials, bpy.data.cameras, bpy.data.lights,
                 bpy.data.meshes):
        for block in list(coll):
            coll.remove(block)


def render(opts):
    """Import, set up camera/sun/world, render and write opts['output'] atomically."""
    import bpy
    import cloudbake_blender
    from cloudbake_blender import importer, scene_setup

    global _registered
    if not _registered:
        # Enable the add-on from python/ itself, so --factory-startup is enough.
        try:
            cloudbake_blender.register()
        except ValueError:  # already registered (installed and enabled by the user)
            pass
        _registered = True
    check_output(opts["output"])
    scene_file = {}
    if opts["scene"]:
        try:
            scene_file = scene_setup.load_scene_file(opts["scene"])
        except scene_setup.SceneError as e:
            raise UserError(EXIT_USAGE, str(e))
    kappa = opts["kappa"] or scene_file.get("kappa") or importer.DEFAULT_KAPPA
    file_cam = scene_file.get("camera", {})
    res = opts["res"] or file_cam.get("resolution") or DEFAULT_RES
    fov = opts["fov"] or file_cam.get("fov") or DEFAULT_FOV
    scale = opts["scale"]

    clear_scene()
    scene = bpy.context.scene
    # The add-on's importer (the function behind bpy.ops.import_scene.cloudbake_vdb).
    if not os.path.isfile(opts["input"]):
        raise UserError(EXIT_INPUT, "%s: no such file" % opts["input"])
    try:
        ob = importer.import_vdb(bpy.context, os.path.abspath(opts["input"]), kappa=kappa,
                                 scale=scale, sequence=False, grid_name=opts["grid"],
                                 # Put every grid where OpenVDB (and cloudrender) say
                                 # its voxels are, not only cloudbake's.
                                 half_voxel="ON")
    except importer.ImportFailed as e:
        raise UserError(EXIT_INPUT, str(e))

    # Camera: flags, else the scene file's, else cloudrender's default framing.
    if opts["camera"] is not None:
        position = opts["camera"]
        # cloudrender: --camera without --look-at looks at the active box's centre.
        look_at = opts["look_at"]
        if look_at is None:
            bbox = active_world_bbox(ob)
            look_at = (tuple(0.5 * (a + b) for a, b in zip(*bbox)) if bbox else
                       tuple(p - d for p, d in zip(position, (0.0, 0.0, 1.0))))
    elif file_cam:
        position, look_at = file_cam["position"], opts["look_at"] or file_cam["look_at"]
    else:
        position, look_at = default_camera(active_world_bbox(ob), fov, res[0] / res[1],
                                           opts["look_at"])
    up = opts["up"] or file_cam.get("up") or (0.0, 1.0, 0.0)
    # The flags are in the VDB's world, which reaches Blender through the object's own
    # rotation: y-up -> z-up for cloudbake grids, none for grids imported as they are.
    yup = "cloudbake_version" in ob
    try:
        scene_setup.setup_camera(scene, position, look_at, up, fov, res, scale, yup=yup)
        sun = scene_file.get("sun", DEFAULT_SUN)
        scene_setup.setup_sun(scene, yup=yup, **sun)
        scene_setup.setup_world(scene, **scene_file.get("background", DEFAULT_SKY))
    except scene_setup.SceneError as e:
        raise UserError(EXIT_USAGE, str(e))

    # Cycles on the CPU, without denoiser: the raw estimate, the same on every machine
    # whatever OIDN build it has. Fixed seed, no adaptive sampling.
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = opts["samples"]
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.volume_bounces = opts["volume_bounces"]
    scene.cycles.tile_size = opts["tile"]
    scene.cycles.seed = 0
    if opts["threads"]:
        scene.render.threads_mode = "FIXED"
        scene.render.threads = opts["threads"]
    scene.render.film_transparent = opts["transparent"]
    # sRGB output without Filmic's tone curve, like cloudrender's PNGs.
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    ext = os.path.splitext(opts["output"])[1].lower()
    settings = scene.render.image_settings
    if ext == ".exr":
        settings.file_format, settings.color_depth = "OPEN_EXR", "16"
    else:
        settings.file_format, settings.color_depth = "PNG", "8"
    settings.color_mode = "RGBA" if opts["transparent"] else "RGB"

    t0 = time.time()
    bpy.ops.render.render()
    elapsed = time.time() - t0
    # Write next to the target, then rename: the output appears whole or not at all.
    folder = os.path.dirname(os.path.abspath(opts["output"]))
    fd, tmp = tempfile.mkstemp(prefix=".blender_render.", suffix=ext, dir=folder)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual permissions
    try:
        bpy.data.images["Render Result"].save_render(tmp)
        if os.path.getsize(tmp) == 0:
            raise OSError("nothing written")
        os.replace(tmp, opts["output"])
    except (OSError, RuntimeError) as e:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise UserError(EXIT_OUTPUT, "%s: cannot write: %s" % (opts["output"], e))
    return {"output": opts["output"], "seconds": elapsed, "object": ob.name,
            "width": res[0], "height": res[1], "grids": [g.name for g in ob.data.grids]}


def main(argv):
    try:
        opts = parse_args(argv)
        info = render(opts)
    except UserError as e:
        sys.stderr.write("%s: %s\n" % (PROG, e))
        sys.stderr.flush()
        # Blender ignores a -P script's failure unless --python-exit-code is given, so
        # leave with the status ourselves.
        os._exit(e.code)
    print("%s: wrote %s (%dx%d) in %.2f s" % (PROG, info["output"], info["width"],
                                                 info["height"], info["seconds"]))
    return info


def script_args():
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []


if __name__ == "__main__":
    main(script_args())
