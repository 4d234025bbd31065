#!/usr/bin/python3
"""The Blender add-on and python/blender_render.py, run in a real Blender (unittest).

* InBlender: addon_checks.py's TestCases in one Blender process, each test and subtest
  reported here as a subtest: registration (menu, operator class names after their
  bl_idname, the Object.cloudbake live settings and their panel), the import operator on
  a baked `--variations 3` run (volume sequence, upright rotation, kappa/scale
  multiplier, FULL precision, half-voxel shift, `density` grid), without sequence
  detection, with pyopenvdb's metadata when cloudrender is not found, on a foreign pyopenvdb grid
  (imported as it is), on a text file named .vdb (refused); live kappa/density scale
  rewriting the material; the scene operator (camera converted to z-up looking at
  look_at with the vertical fov, sun, ShaderNodeMix sky gradient; a camera without
  position framing the imported cloud as cloudrender does; bad files refused naming
  the field); the same render at --scale 0.001 keeps its opacity.
* InstalledZip: the zip from scripts/build-addon.sh installed through Preferences in a
  private user folder, then used by a new Blender session with user preferences.
* RenderScript: blender_render.py with --scene (RGB PNG of the scene's resolution whose
  corner is sky), and refusals with their exit status and no file left behind.

Exit 0 / 1, or 77 (CTest: skipped) without Blender.
"""
import json
import math
import os
import shutil
import subprocess
import sys
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import harness  # noqa: E402

import numpy as np  # noqa: E402
import pyopenvdb as vdb  # noqa: E402

PYTHON_DIR = os.path.normpath(os.path.join(HERE, "..", "..", "python"))
work = None  # the work folder (setUpModule)
spec = {}


def w(*p):
    return os.path.join(work, *p)


def blender(args, env=None):
    return subprocess.run([harness.args.blender, "-b", "--factory-startup"] + args,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          universal_newlines=True, env=env)


def dump(obj, path):
    with open(path, "w") as f:
        json.dump(obj, f)


def frame_camera(lo, hi, fov, width, height):
    """cloudrender's frameCamera() without position and look_at (render/src/camera.cpp),
    written out here on its own: look at the box centre from +z, the x/y extent with a
    10% margin inside both fields of view, the distance from the box's +z face."""
    centre = [0.5 * (a + b) for a, b in zip(lo, hi)]
    ext = [b - a for a, b in zip(lo, hi)]
    tan_half = math.tan(math.radians(fov) / 2)
    dist = max(0.55 * ext[1] / tan_half, 0.55 * ext[0] / (tan_half * width / height))
    return [centre[0], centre[1], hi[2] + dist], centre


def setUpModule():
    global work
    harness.args.blender = harness.need_program(harness.args.blender, "blender")
    work = harness.args.work
    if os.path.isdir(work):
        shutil.rmtree(work)
    os.makedirs(work)
    harness.on_success(lambda: shutil.rmtree(work, True))
    # A real --variations bake: cloud_0001.vdb .. cloud_0003.vdb.
    os.makedirs(w("seq"))
    subprocess.check_call([harness.args.cloudbake, harness.args.template, "-o",
                           w("seq", "cloud.vdb"), "--variations", "3", "--voxel-size", "40",
                           "--quiet"])
    # An animation: frames 5-8 of a drifting template at 12.5 fps.
    os.makedirs(w("anim"))
    with open(harness.args.template) as f:
        animated = json.load(f)
    animated["animation"] = {"frames": [1, 48], "fps": 12.5, "wind": [40, 0, 0], "evolution": 0.2}
    dump(animated, w("anim", "animated.json"))
    subprocess.check_call([harness.args.cloudbake, w("anim", "animated.json"), "-o", w("anim", "cloud.vdb"),
                           "--frames", "5-8", "--voxel-size", "40", "--quiet"])
    spec["animation_first"] = w("anim", "cloud_0005.vdb")
    # A foreign grid: pyopenvdb, no cloudbake metadata, voxel 2, translated.
    g = vdb.FloatGrid(0.0)
    g.copyFromArray(np.full((10, 12, 9), 0.5, np.float32), ijk=(3, -20, 5))
    g.name = "density"
    g.gridClass = vdb.GridClass.FOG_VOLUME
    xf = vdb.createLinearTransform(voxelSize=2.0)
    xf.translate((100.0, 200.0, 300.0))
    g.transform = xf
    vdb.write(w("foreign.vdb"), grids=[g])
    lo, hi = g.evalActiveVoxelBoundingBox()
    # Two clouds for the volume bounces: 20^3 voxels of density 1 at 2 m (40 m across) and
    # of density 2 at 20 m (400 m across).
    for name, voxel, value in (("thin_box", 2.0, 1.0), ("thick_box", 20.0, 2.0)):
        b = vdb.FloatGrid(0.0)
        b.copyFromArray(np.full((20, 20, 20), value, np.float32))
        b.name = "density"
        b.gridClass = vdb.GridClass.FOG_VOLUME
        b.transform = vdb.createLinearTransform(voxelSize=voxel)
        vdb.write(w(name + ".vdb"), grids=[b])
        spec[name] = w(name + ".vdb")
    with open(w("not_vdb.vdb"), "w") as f:
        f.write("this is not a VDB file\n")
    camera = {"position": [0, 800, 9000], "look_at": [0, 1200, 0], "up": [0, 1, 0],
              "fov": 25.0, "resolution": [64, 43]}
    sun = {"direction": [0.3, 1.0, 0.4], "color": [1.0, 0.9, 0.8], "strength": 3.0}
    background = {"zenith": [0.1, 0.2, 0.9], "horizon": [0.6, 0.7, 0.8]}
    clouds = [{"template": harness.args.template}]
    dump({"cloudbake": 1, "name": "test", "clouds": clouds, "camera": camera, "sun": sun,
          "background": background}, w("scene.json"))
    dump({"cloudbake": 1, "clouds": clouds, "camera": {"look_at": [0, 0, 0]}},
         w("bad_scene.json"))
    dump({"cloudbake": 1, "clouds": clouds, "camera": {"fov": 200}}, w("bad_fov_scene.json"))
    dump({"cloudbake": 1, "clouds": clouds, "camera": {"fov": 40, "resolution": [80, 40]}},
         w("framed_scene.json"))
    # The framing expected for the first sequence file: its active box grown by a voxel
    # (cloudrender's worldBBox()), through the grid's transform (pyopenvdb).
    first = vdb.read(w("seq", "cloud_0001.vdb"), "density")
    ilo, ihi = first.evalActiveVoxelBoundingBox()
    wlo = first.transform.indexToWorld(tuple(i - 1 for i in ilo))
    whi = first.transform.indexToWorld(tuple(i + 1 for i in ihi))
    position, look_at = frame_camera(wlo, whi, 40.0, 80, 40)
    spec.update({
        "python_dir": PYTHON_DIR, "sequence_first": w("seq", "cloud_0001.vdb"),
        "foreign": w("foreign.vdb"), "foreign_translation": [100.0, 200.0, 300.0],
        "foreign_voxel": 2.0, "foreign_index_min": list(lo), "foreign_index_max": list(hi),
        "not_vdb": w("not_vdb.vdb"), "scene": w("scene.json"),
        "bad_scene": w("bad_scene.json"), "bad_fov_scene": w("bad_fov_scene.json"),
        "framed_scene": w("framed_scene.json"),
        "framed_expected": {"position": position, "look_at": look_at,
                            "scale": max(b - a for a, b in zip(wlo, whi))},
        "scene_camera": camera, "scene_sun": sun, "scene_background": background,
        "results": w("results.json")})
    dump(spec, w("spec.json"))


class InBlender(unittest.TestCase):
    def test_addon_checks(self):
        """addon_checks.py's tests, one subtest each (see its docstrings)."""
        p = blender(["--python-exit-code", "1", "-P", os.path.join(HERE, "addon_checks.py"),
                     "--", w("spec.json")])
        if p.returncode != 0 or not os.path.exists(spec["results"]):
            self.fail("addon_checks.py in Blender: exit %d\n%s\n%s" % (
                p.returncode, p.stdout[-3000:], p.stderr[-3000:]))
        with open(spec["results"]) as f:
            outcomes = json.load(f)
        self.assertGreater(len(outcomes), 20)
        counts = {}
        for r in outcomes:
            counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
        print("\naddon_checks.py in Blender: %s" % ", ".join(
            "%d %s" % (n, k) for k, n in sorted(counts.items())), end=" ")
        for r in outcomes:
            with self.subTest(r["id"]):
                if r["outcome"] == "skip":
                    self.skipTest(r["detail"])
                self.assertEqual(r["outcome"], "ok", r["detail"])


class InstalledZip(unittest.TestCase):
    """The zip a user installs: scripts/build-addon.sh, Preferences > Install, enable,
    save; then a new Blender session (user preferences, not factory settings) imports
    a baked cloud upright with its material. Blender's user folders point into the work
    folder, so the machine's own preferences are untouched."""

    def test_install_and_use(self):
        zip_path = w("cloudbake_blender.zip")
        subprocess.check_call([os.path.join(HERE, "..", "..", "scripts", "build-addon.sh"),
                               zip_path], stdout=subprocess.DEVNULL)
        env = dict(os.environ, BLENDER_USER_CONFIG=w("user", "config"),
                   BLENDER_USER_SCRIPTS=w("user", "scripts"))
        p = subprocess.run([harness.args.blender, "-b", "--factory-startup",
                            "--python-exit-code", "1", "--python-expr",
                            "import bpy; bpy.ops.preferences.addon_install(filepath=%r); "
                            "bpy.ops.preferences.addon_enable(module='cloudbake_blender'); "
                            "bpy.ops.wm.save_userpref()" % zip_path],
                           env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           universal_newlines=True)
        installed = w("user", "scripts", "addons", "cloudbake_blender")
        self.assertEqual(p.returncode, 0, p.stdout[-1500:])
        for f in ("__init__.py", "scene_format.py", "scene.schema.json",
                  "template.schema.json", "editor/__init__.py", "editor/templates.py"):
            with self.subTest(installed=f):
                self.assertTrue(os.path.isfile(os.path.join(installed, f)))
        # The installed copy reads its own schema (not the repository's) and imports.
        probe = ("import bpy, json; "
                 "r = bpy.ops.import_scene.cloudbake_vdb(filepath=%r); "
                 "o = bpy.context.active_object; "
                 "n = o.data.materials[0].node_tree.nodes['Principled Volume']; "
                 "from cloudbake_blender import scene_format as f; "
                 "print('PROBE' + json.dumps([sorted(r), list(o.rotation_euler), "
                 "n.inputs['Density'].default_value, [g.name for g in o.data.grids], "
                 "f.schema_path('scene')]))" % spec["sequence_first"])
        p = subprocess.run([harness.args.blender, "-b", "--python-exit-code", "1",
                            "--python-expr", probe], env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, universal_newlines=True)
        line = [x for x in p.stdout.splitlines() if x.startswith("PROBE")]
        self.assertTrue(line, p.stdout[-1500:])
        result, rotation, density, grids, schema = json.loads(line[0][5:])
        self.assertEqual(result, ["FINISHED"])
        self.assertAlmostEqual(rotation[0], math.pi / 2, delta=1e-5)
        self.assertAlmostEqual(density, 0.01, delta=1e-9)
        self.assertIn("density", grids)
        self.assertEqual(os.path.dirname(schema), installed)


class RenderScript(unittest.TestCase):
    render = os.path.join(PYTHON_DIR, "blender_render.py")

    def test_scene_render(self):
        """--scene, opaque: RGB at the scene's resolution, sky in the top-left corner."""
        out = w("scene_render.png")
        p = blender(["-P", self.render, "--", spec["sequence_first"], out, "--scene",
                     w("scene.json"), "--samples", "4", "--threads", "2"])
        self.assertEqual(p.returncode, 0, p.stderr[-2000:])
        px = harness.read_image(out)
        self.assertEqual(px.shape, (43, 64, 3), "resolution 64x43 from the scene file, RGB")
        top = px[0, 0]
        self.assertGreater(top[2], top[0] + 0.1, "the top-left corner is sky (blue > red)")

    def test_refusals(self):
        """Exit status, a message naming the problem, no output and no temp file."""
        cases = [
            ("missing input", [w("nope.vdb"), w("r1.png")], 3, "nope.vdb"),
            ("text file as input", [w("not_vdb.vdb"), w("r2.png")], 3, "not_vdb.vdb"),
            ("malformed --res", [spec["sequence_first"], w("r3.png"), "--res", "12"], 2,
             "--res"),
            ("unknown flag", [spec["sequence_first"], w("r5.png"), "--frobnicate"], 2,
             "--frobnicate"),
            ("one positional", [spec["sequence_first"]], 2, "OUT.png"),
            ("bad scene file", [spec["sequence_first"], w("r6.png"), "--scene",
                                w("bad_fov_scene.json")], 2, "/camera/fov"),
            ("missing output folder", [spec["sequence_first"], w("no", "dir", "r4.png")], 5,
             "does not exist"),
        ]
        for name, argv, code, needle in cases:
            with self.subTest(name):
                before = set(os.listdir(work))
                p = blender(["-P", self.render, "--"] + argv)
                msg = [x for x in p.stderr.splitlines() if x.startswith("blender_render:")]
                self.assertEqual(p.returncode, code, p.stderr[-800:])
                self.assertTrue(msg and needle in msg[0], msg or p.stderr[-500:])
                self.assertEqual(set(os.listdir(work)) - before, set(), "files left")

    def test_negative_coordinates(self):
        """Flag values that start with '-' are values, not flags (argparse)."""
        out = w("negative.png")
        p = blender(["-P", self.render, "--", spec["sequence_first"], out, "--res", "32x20",
                     "--samples", "1", "--camera", "-3000,1200,-8000", "--look-at",
                     "-60,1250,0"])
        self.assertEqual(p.returncode, 0, p.stderr[-1000:])
        self.assertTrue(os.path.isfile(out))


def options(ap):
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--cloudbake", required=True)
    ap.add_argument("--template", required=True)
    ap.add_argument("--work", required=True)


if __name__ == "__main__":
    harness.main(options)
