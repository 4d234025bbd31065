"""Render a VDB with Blender's Cycles, with cloudrender's camera flags.

    blender -b --factory-startup -P python/blender_render.py -- IN.vdb OUT.png [flags]

Flags (the camera flags are cloudrender's, in the VDB's y-up world coordinates, metres;
flags win over the scene file, as in cloudrender):
  --res WxH            image size
  --camera X,Y,Z       camera position; without it (and without the scene file's
                       camera.position) the camera frames the grid's active bounding
                       box from +z exactly as cloudrender does
  --look-at X,Y,Z      point looked at (default: the active bounding box's centre)
  --up X,Y,Z           up vector
  --fov DEG            vertical field of view
  --kappa K            extinction per metre per unit density
  --scene FILE         cloudbake scene file: camera, sun, background, shading.kappa
  --samples N          Cycles samples per pixel (default 128)
  --transparent        transparent film: RGBA PNG, alpha = the cloud's opacity
  --threads N          render threads (default 0 = all cores)
  --tile N             Cycles tile size in pixels (default 64)
  --volume-bounces N   Cycles volume bounces (default: as the add-on sets them for the cloud,
                       from its optical depth; at least 32)
  --scale S            scene units per metre for the import (default 1)
  --grid NAME          grid to render (default density, else the first float grid)
  --shutter FRAMES     motion blur over FRAMES frames centred on the frame, from the grid's
                       velocity (default: the scene's camera.shutter, 0 = none)
  --anisotropy G       Principled Volume anisotropy (default: g(shading.anisotropy_u) of
                       the scene, eq. 3.14-3.15, as cloudrender: 0.692 at the default 0.75)
  --albedo A           Principled Volume scattering colour A,A,A (default: the scene's
                       shading.albedo, 0.99)

Resolution, up, fov, kappa, sun and sky not given by a flag or the scene file take the
defaults of schema/scene.schema.json (read through cloudbake_blender.scene_format),
which are cloudrender's: 540x360, up 0,1,0, fov 30, kappa 0.01, ...

It puts python/ on sys.path and registers the add-on itself, so it works with
--factory-startup on a fresh machine. Errors exit 2 (usage), 3 (bad input file),
5 (output), with a message that starts with "blender_render:".
"""
import argparse
import math
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

PROG = "blender_render"
# The add-on's defaults (cloudbake_blender/scene_setup.py), read without importing bpy.
RENDER_SAMPLES, VOLUME_BOUNCES = 128, 32
EXIT_USAGE, EXIT_INPUT, EXIT_OUTPUT = 2, 3, 5

# Flags that take a value. Their values are joined to them ("--camera=-60,1250,0")
# before argparse sees them, so coordinates that start with '-' are not taken for flags.
VALUE_FLAGS = ("--res", "--camera", "--look-at", "--up", "--fov", "--kappa", "--scene",
               "--samples", "--threads", "--tile", "--volume-bounces", "--scale", "--grid",
               "--anisotropy", "--albedo", "--seed", "--shutter")

_registered = False


class UserError(Exception):
    def __init__(self, code, message):
        super().__init__(message)
        self.code = code


def _vec3(text):
    parts = text.split(",")
    try:
        v = tuple(float(p) for p in parts)
    except ValueError:
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise argparse.ArgumentTypeError("found '%s', expected X,Y,Z (three finite numbers)"
                                         % text)
    return v


def _int_in(lo, hi):
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError("found '%s', expected an integer" % text)
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError("found %d, expected %d..%d" % (v, lo, hi))
        return v
    return parse


def _positive(text):
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (math.isfinite(v) and v > 0.0):
        raise argparse.ArgumentTypeError("found '%s', expected a positive number" % text)
    return v


def _fov(text):
    v = _positive(text)
    if v >= 180.0:
        raise argparse.ArgumentTypeError("found %g, expected (0, 180)" % v)
    return v


def _shutter(text):
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (math.isfinite(v) and 0.0 <= v <= 100.0):
        raise argparse.ArgumentTypeError("found '%s', expected the shutter's length in frames, 0 to 100" % text)
    return v


def _res(text):
    w, x, h = text.lower().partition("x")
    if not x:
        raise argparse.ArgumentTypeError("found '%s', expected WxH" % text)
    side = _int_in(1, 65536)
    return side(w), side(h)


class _Parser(argparse.ArgumentParser):
    """argparse that raises UserError(EXIT_USAGE) instead of exiting."""

    def error(self, message):
        if message.startswith("argument "):
            message = message[len("argument "):]
        raise UserError(EXIT_USAGE, "%s\n%s" % (message, self.format_usage().rstrip()))


def make_parser():
    ap = _Parser(prog="blender -b --factory-startup -P python/blender_render.py --",
                 description="Render a VDB with Blender's Cycles, with cloudrender's "
                             "camera flags (y-up world, metres).",
                 epilog="Unset camera, sun, sky and kappa come from --scene, else from "
                        "schema/scene.schema.json (cloudrender's defaults). Exit status: "
                        "2 usage, 3 bad input, 5 output.")
    ap.add_argument("input", metavar="IN.vdb")
    ap.add_argument("output", metavar="OUT.png", help="a .png or .exr file")
    ap.add_argument("--res", type=_res, metavar="WxH", help="image size")
    ap.add_argument("--camera", type=_vec3, metavar="X,Y,Z",
                    help="camera position (default: frame the active box from +z)")
    ap.add_argument("--look-at", type=_vec3, metavar="X,Y,Z",
                    help="point looked at (default: the active box's centre)")
    ap.add_argument("--up", type=_vec3, metavar="X,Y,Z", help="camera up vector")
    ap.add_argument("--fov", type=_fov, metavar="DEG", help="vertical field of view")
    ap.add_argument("--kappa", type=_positive, metavar="K",
                    help="extinction per metre per unit density")
    ap.add_argument("--scene", metavar="FILE",
                    help="cloudbake scene file: camera, sun, background, shading.kappa")
    ap.add_argument("--samples", type=_int_in(1, 1 << 20), default=RENDER_SAMPLES, metavar="N",
                    help="Cycles samples per pixel (default %d)" % RENDER_SAMPLES)
    ap.add_argument("--transparent", action="store_true",
                    help="transparent film: RGBA PNG, alpha = the cloud's opacity")
    ap.add_argument("--threads", type=_int_in(0, 1024), default=0, metavar="N",
                    help="render threads (default 0 = all cores)")
    ap.add_argument("--tile", type=_int_in(8, 8192), default=64, metavar="N",
                    help="Cycles tile size (default 64)")
    ap.add_argument("--volume-bounces", type=_int_in(0, 1024), default=None, metavar="N",
                    help="Cycles volume bounces (default: from the cloud's optical depth, at least %d)"
                    % VOLUME_BOUNCES)
    ap.add_argument("--scale", type=_positive, default=1.0, metavar="S",
                    help="scene units per metre for the import (default 1)")
    ap.add_argument("--anisotropy", type=float, default=None, metavar="G",
                    help="Principled Volume anisotropy in (-1, 1) (default: g of the scene's "
                         "shading.anisotropy_u, eq. 3.14-3.15: 0.692 at the default 0.75)")
    ap.add_argument("--albedo", type=float, default=None, metavar="A",
                    help="Principled Volume colour A,A,A: the scattering albedo (default: the "
                         "scene's shading.albedo, 0.99)")
    ap.add_argument("--seed", type=_int_in(0, (1 << 31) - 1), default=0, metavar="N",
                    help="Cycles sampling seed (default 0; two seeds measure the noise)")
    ap.add_argument("--engine", choices=("cycles", "eevee"), default="cycles",
                    help="cycles (default) or eevee: EEVEE with volumetrics over the cloud's depth "
                         "range, for a file of cloudrender --export-light (its light as emission)")
    ap.add_argument("--shutter", type=_shutter, default=None, metavar="FRAMES",
                    help="motion blur over a shutter of FRAMES frames centred on the frame, from the "
                         "grid's velocity, as cloudrender --shutter (default: the scene's "
                         "camera.shutter, 0 = none)")
    ap.add_argument("--grid", default="", metavar="NAME",
                    help="grid to render (default density, else the first float grid)")
    return ap


def _join_values(argv):
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in VALUE_FLAGS and i + 1 < len(argv):
            out.append("%s=%s" % (a, argv[i + 1]))
            i += 2
        else:
            out.append(a)
            i += 1
    return out


def parse_args(argv):
    """argv after '--' -> options dict. Raises UserError; --help prints and exits 0."""
    return vars(make_parser().parse_args(_join_values(list(argv))))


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


def clear_scene():
    """Empty the factory scene (cube, camera, lamp) and everything a previous job made."""
    import bpy
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob, do_unlink=True)
    for coll in (bpy.data.volumes, bpy.data.materials, bpy.data.cameras, bpy.data.lights,
                 bpy.data.meshes):
        for block in list(coll):
            coll.remove(block)


def load_scene(path):
    """The resolved scene document: the file's (validated) or, without a file, the
    schema's defaults alone."""
    from cloudbake_blender import scene_format
    if not path:
        return scene_format.defaults("scene")
    try:
        return scene_format.load(path, "scene")
    except scene_format.FormatError as e:
        raise UserError(EXIT_USAGE, str(e))


def setup_eevee(scene, ob, samples):
    """EEVEE with the add-on's volumetrics over the cloud's depth range
    (render_setup.setup_eevee_volumetrics) and min(samples, 64) TAA samples."""
    from cloudbake_blender import render_setup
    scene.render.engine = "BLENDER_EEVEE"
    render_setup.setup_eevee_volumetrics(scene, ob)
    scene.eevee.taa_render_samples = min(samples, 64)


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
    doc = load_scene(opts["scene"])
    kappa = opts["kappa"] or doc["shading"]["kappa"]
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

    # Camera: flags over the scene file over the schema's defaults; an unset position
    # or look-at is framed from the grid's active box as cloudrender's frameCamera().
    # The flags are in the VDB's world, which reaches Blender through the object's own
    # rotation: y-up -> z-up for cloudbake grids, none for grids imported as they are.
    overrides = {"position": opts["camera"], "look_at": opts["look_at"], "up": opts["up"],
                 "fov": opts["fov"], "resolution": opts["res"]}
    try:
        scene_setup.apply_scene(scene, doc, scale, ob, overrides)
    except scene_setup.VolumeError as e:
        raise UserError(EXIT_INPUT, str(e))
    except scene_setup.SceneError as e:
        raise UserError(EXIT_USAGE, str(e))
    res = (scene.render.resolution_x, scene.render.resolution_y)
    if opts["anisotropy"] is not None and not -1.0 < opts["anisotropy"] < 1.0:
        raise UserError(EXIT_USAGE, "--anisotropy: found %g, expected (-1, 1)" % opts["anisotropy"])
    if opts["albedo"] is not None and not 0.0 <= opts["albedo"] <= 1.0:
        raise UserError(EXIT_USAGE, "--albedo: found %g, expected [0, 1]" % opts["albedo"])
    # The scene's physical shading (albedo, g from anisotropy_u), as the scene operator sets
    # it; --anisotropy and --albedo win.
    scene_setup.apply_shading(ob, doc["shading"])
    pv = importer.volume_material_node(ob)
    if pv is not None:
        if opts["anisotropy"] is not None:
            pv.inputs["Anisotropy"].default_value = opts["anisotropy"]
        if opts["albedo"] is not None:
            a = opts["albedo"]
            pv.inputs["Color"].default_value = (a, a, a, 1.0)

    # The add-on's render settings (Cycles, volume bounces, Standard view transform), then
    # what a reproducible headless render needs: no denoiser (the raw estimate, the same on
    # every machine whatever OIDN build it has), a fixed seed.
    scene_setup.setup_render(scene, samples=opts["samples"], volume_bounces=opts["volume_bounces"])
    scene.cycles.use_denoising = False
    scene.cycles.tile_size = opts["tile"]
    scene.cycles.seed = opts["seed"]
    if opts["threads"]:
        scene.render.threads_mode = "FIXED"
        scene.render.threads = opts["threads"]
    if opts["engine"] == "eevee":
        setup_eevee(scene, ob, opts["samples"])
    # Motion blur as cloudrender's: none unless --shutter or the scene's camera.shutter asks
    # (the import turns it on for a grid with velocity, at Blender's shutter of 0.5 frames).
    shutter = opts["shutter"] if opts["shutter"] is not None else float(doc["camera"].get("shutter", 0.0))
    scene.render.use_motion_blur = shutter > 0.0
    if shutter > 0.0:
        scene.render.motion_blur_shutter = shutter
        scene.cycles.motion_blur_position = "CENTER"
    scene.render.film_transparent = opts["transparent"]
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
