#!/usr/bin/python3
"""The Blender add-on and python/blender_render.py, run in a real Blender.

* addon_checks.py (one Blender process): the import operator on a baked
  `--variations 3` run (volume sequence, upright rotation, kappa/scale multiplier,
  FULL precision, half-voxel shift, `density` grid), without sequence detection, with
  the pure-Python metadata reader, on a foreign pyopenvdb grid (imported as it is,
  bounding box through its own transform), on a text file named .vdb (refused); the
  scene operator (camera converted to z-up looking at look_at with the vertical fov,
  sun direction, colour, strength, sky gradient; a scene without camera.position
  refused naming the field); the same render at --scale 0.001 keeps its opacity.
* the zip from scripts/build-addon.sh installed through Preferences in a private user
  folder, then used by a new Blender session with user preferences;
* blender_render.py: a render with --scene (RGB PNG of the scene's resolution whose
  corner is sky), and refusals with their exit status and no file left behind:
  missing input (3), a text file as input (3), a malformed --res (2), a missing output
  folder (5).
"""
import argparse
import json
import os
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import pngread  # noqa: E402

import numpy as np  # noqa: E402
import pyopenvdb as vdb  # noqa: E402

failures = []


def check(name, ok, detail=""):
    print("%s %s%s" % ("ok  " if ok else "FAIL", name, "" if ok else "  [%s]" % detail))
    if not ok:
        failures.append(name)


def blender(args, exe):
    return subprocess.run([exe, "-b", "--factory-startup"] + args, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, universal_newlines=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--cloudbake", required=True)
    ap.add_argument("--template", required=True)
    ap.add_argument("--work", required=True)
    a = ap.parse_args()
    python_dir = os.path.join(HERE, "..", "..", "python")
    if os.path.isdir(a.work):
        shutil.rmtree(a.work)
    os.makedirs(a.work)
    w = lambda *p: os.path.join(a.work, *p)  # noqa: E731

    # A real --variations bake: cloud_0001.vdb .. cloud_0003.vdb.
    os.makedirs(w("seq"))
    subprocess.check_call([a.cloudbake, a.template, "-o", w("seq", "cloud.vdb"),
                           "--variations", "3", "--voxel-size", "40", "--quiet"])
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
    with open(w("not_vdb.vdb"), "w") as f:
        f.write("this is not a VDB file\n")
    camera = {"position": [0, 800, 9000], "look_at": [0, 1200, 0], "up": [0, 1, 0],
              "fov": 25.0, "resolution": [64, 43]}
    sun = {"direction": [0.3, 1.0, 0.4], "color": [1.0, 0.9, 0.8], "strength": 3.0}
    background = {"zenith": [0.1, 0.2, 0.9], "horizon": [0.6, 0.7, 0.8]}
    json.dump({"cloudbake": 1, "name": "test", "camera": camera, "sun": sun,
               "background": background}, open(w("scene.json"), "w"))
    json.dump({"cloudbake": 1, "camera": {"look_at": [0, 0, 0]}}, open(w("bad_scene.json"), "w"))

    spec = {"python_dir": python_dir, "sequence_first": w("seq", "cloud_0001.vdb"),
            "foreign": w("foreign.vdb"), "foreign_translation": [100.0, 200.0, 300.0],
            "foreign_voxel": 2.0, "foreign_index_min": list(lo), "foreign_index_max": list(hi),
            "not_vdb": w("not_vdb.vdb"), "scene": w("scene.json"),
            "bad_scene": w("bad_scene.json"), "scene_camera": camera, "scene_sun": sun,
            "scene_background": background, "results": w("results.json")}
    json.dump(spec, open(w("spec.json"), "w"))
    p = blender(["--python-exit-code", "1", "-P", os.path.join(HERE, "addon_checks.py"), "--",
                 w("spec.json")], a.blender)
    if p.returncode != 0 or not os.path.exists(spec["results"]):
        sys.stdout.write(p.stdout[-3000:] + p.stderr[-3000:])
        check("addon_checks.py runs in Blender", False, "exit %d" % p.returncode)
    else:
        for r in json.load(open(spec["results"])):
            check(r["name"], r["ok"], r["detail"])

    # The zip a user installs: scripts/build-addon.sh, Preferences > Install, enable,
    # save; then a new Blender session (user preferences, not factory settings) imports
    # a baked cloud upright with its material. Blender's user folders point into the
    # work folder, so the machine's own preferences are untouched.
    zip_path = w("cloudbake_blender.zip")
    subprocess.check_call([os.path.join(HERE, "..", "..", "scripts", "build-addon.sh"),
                           zip_path], stdout=subprocess.DEVNULL)
    env = dict(os.environ, BLENDER_USER_CONFIG=w("user", "config"),
               BLENDER_USER_SCRIPTS=w("user", "scripts"))
    p = subprocess.run([a.blender, "-b", "--factory-startup", "--python-exit-code", "1",
                        "--python-expr",
                        "import bpy; bpy.ops.preferences.addon_install(filepath=%r); "
                        "bpy.ops.preferences.addon_enable(module='cloudbake_blender'); "
                        "bpy.ops.wm.save_userpref()" % zip_path],
                       env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       universal_newlines=True)
    check("add-on zip installs and enables from Preferences", p.returncode == 0
          and os.path.isfile(w("user", "scripts", "addons", "cloudbake_blender", "__init__.py")),
          p.stdout[-1500:])
    probe = ("import bpy, json, math; "
             "r = bpy.ops.import_scene.cloudbake_vdb(filepath=%r); o = bpy.context.active_object; "
             "n = o.data.materials[0].node_tree.nodes['Principled Volume']; "
             "print('PROBE' + json.dumps([sorted(r), list(o.rotation_euler), "
             "n.inputs['Density'].default_value, [g.name for g in o.data.grids]]))"
             % spec["sequence_first"])
    p = subprocess.run([a.blender, "-b", "--python-exit-code", "1", "--python-expr", probe],
                       env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       universal_newlines=True)
    line = [x for x in p.stdout.splitlines() if x.startswith("PROBE")]
    got = json.loads(line[0][5:]) if line else None
    check("installed add-on imports a baked cloud upright with its material",
          got is not None and got[0] == ["FINISHED"] and abs(got[1][0] - 1.5707963) < 1e-5
          and abs(got[2] - 0.01) < 1e-9 and "density" in got[3], got or p.stdout[-1500:])

    # blender_render.py with a scene file, opaque: RGB at the scene's resolution.
    render = os.path.join(python_dir, "blender_render.py")
    out = w("scene_render.png")
    p = blender(["-P", render, "--", spec["sequence_first"], out, "--scene", w("scene.json"),
                 "--samples", "4", "--threads", "2"], a.blender)
    check("blender_render.py --scene exits 0", p.returncode == 0, p.stderr[-2000:])
    if os.path.exists(out):
        width, height, channels, rows = pngread.read_png(out)
        check("--scene: resolution 64x43 from the scene file, RGB without --transparent",
              (width, height, channels) == (64, 43, 3), (width, height, channels))
        top = rows[0][0:3]
        check("--scene: the top-left corner is sky (blue over red)", top[2] > top[0] + 0.1, top)
    # Refusals: exit status, a message naming the problem, no output and no temp file.
    cases = [
        ("missing input", [w("nope.vdb"), w("r1.png")], 3, "nope.vdb"),
        ("text file as input", [w("not_vdb.vdb"), w("r2.png")], 3, "not_vdb.vdb"),
        ("malformed --res", [spec["sequence_first"], w("r3.png"), "--res", "12"], 2, "--res"),
        ("missing output folder", [spec["sequence_first"], w("no", "dir", "r4.png")], 5,
         "does not exist"),
    ]
    for name, argv, code, needle in cases:
        before = set(os.listdir(a.work))
        p = blender(["-P", render, "--"] + argv, a.blender)
        msg = [line for line in p.stderr.splitlines() if line.startswith("blender_render:")]
        check("blender_render.py refuses %s: exit %d, message names it" % (name, code),
              p.returncode == code and msg and needle in msg[0],
              "exit %d, %s" % (p.returncode, msg or p.stderr[-500:]))
        check("blender_render.py refuses %s: no file left" % name,
              set(os.listdir(a.work)) == before, set(os.listdir(a.work)) - before)
    print("%d failure(s)" % len(failures))
    if not failures:
        shutil.rmtree(a.work)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
