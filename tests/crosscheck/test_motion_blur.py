#!/usr/bin/python3
"""Motion blur from the velocity grid in Cycles (the add-on's import) and in cloudrender.

A small cloud (25 m voxels, a few thousand voxels) is baked as frame 1 of an animation at
1 fps drifting with a 400 m/s wind along +x, the screen's horizontal (both renderers frame it
from +z), and as a still one (wind 0: a velocity grid of zeros). Each is rendered 96x64 with a
transparent film, by blender_render.py (Cycles, through the add-on's import) and by
cloudrender, without blur and with a shutter of 1 frame (400 m, a quarter of the cloud).

The measure, robust to Cycles' noise: the alpha image's mean over rows is the cloud's profile
along x, its mean over columns the profile along y; ex and ey are the squared differences of
the two profiles. A blur along x lowers ex and leaves ey: A = (ex_blur / ex) / (ey_blur / ey)
falls well under 1 (cloudrender: about 0.75). Checked:
  - cloudrender's blur runs along the wind (A < 0.85);
  - Cycles' still cloud is not changed by the shutter (A within 0.1 of 1);
  - Cycles can show blur with this measure: the same cloud moved by the object's own
    animation (keyframes, no velocity) gives A < 0.85 (the control: the measure and the set-up
    do see Cycles' motion blur);
  - Cycles' velocity blur runs along the wind as cloudrender's does (A < 0.85 and within 0.15
    of cloudrender's) on a copy of the bake whose velocity grid is dilated: the wind over
    the density's bounding box padded by 12 voxels (300 m, more than the 200 m half-shutter
    smear). Cycles' kernel (volume_shader_motion_blur) reads the velocity at the shading
    point P and looks the density up at P - (t - 1/2) * velocity_scale * v(P): a point
    outside the frame's cloud, where the bake's velocity is inactive (background 0), never
    moves, so the density cannot be carried out of its own footprint. With the velocity
    dilated both renderers blur alike (A about 0.51 each) and the unblurred render is the
    bake's (the velocity only moves lookups);
  - on the bake's own file Cycles blurs as much (A about 0.51, within 0.15 of cloudrender's):
    the bake writes its velocity on a shell beyond the density, one frame's motion wide (400 m,
    16 voxels here), so Cycles' lookups outside the cloud find the wind too. Before that shell,
    with the velocity active only where the density is, Cycles barely blurred (A about 0.92:
    edges thickened within the footprint rather than stretched). Blender 3.4.1 does use the
    grid: at a velocity_scale of 100 this 96x64 render ran for over ten minutes (stopped) where
    it takes 3 s at 1.
About 25 s (eight Blender start-ups).
"""
import json
import os
import shutil
import subprocess
import sys
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import harness  # noqa: E402
# The drifting cloud of cloudrender's own motion-blur test, so both renderers see the same one.
sys.path.insert(0, os.path.join(HERE, "..", "render"))
from motion_blur_test import template  # noqa: E402

import numpy as np  # noqa: E402
import pyopenvdb as vdb  # noqa: E402

RES = "96x64"
# Voxels of wind written round the density's bounding box in the dilated copy: 300 m, more
# than the half-shutter smear of 200 m (400 m/s over half a frame at 1 fps).
DILATE_VOXELS = 12
CYCLES_SAMPLES = "32"
WIND = 400.0

# Keyframes the imported object by the wind (frames 0 and 2 around frame 1), so Cycles'
# object motion blur shows what a shutter of one frame does to this cloud.
OBJECT_MOTION = r'''
import sys, bpy
sys.path.insert(0, {python!r})
import blender_render as br
from cloudbake_blender import scene_setup
orig = scene_setup.setup_render
def keyed(*a, **k):
    r = orig(*a, **k)
    sc = bpy.context.scene
    ob = [o for o in sc.objects if o.type == "VOLUME"][0]
    v = ob.data
    v.velocity_grid = ""
    x = ob.location.x
    ob.location.x = x - {wind!r}; ob.keyframe_insert("location", frame=0)
    ob.location.x = x + {wind!r}; ob.keyframe_insert("location", frame=2)
    sc.frame_set(1)
    return r
scene_setup.setup_render = keyed
br.main(sys.argv[sys.argv.index("--") + 1:])
'''


def w(*p):
    return os.path.join(harness.args.work, *p)


def dilate_velocity(src, dst, wind):
    """`src` with its velocity grid also active, at `wind`, over the density's bounding box
    padded by DILATE_VOXELS: what Cycles needs to carry the density out of its footprint.
    (The wind is the velocity everywhere in this drifting cloud: no evolution.)"""
    grids, meta = vdb.readAll(src)
    density = next(g for g in grids if g.name == "density")
    velocity = next(g for g in grids if g.name == "velocity")
    lo, hi = density.evalActiveVoxelBoundingBox()
    d = DILATE_VOXELS
    velocity.fill(tuple(c - d for c in lo), tuple(c + d for c in hi), tuple(wind), True)
    vdb.write(dst, grids, meta)


def profile_energies(path):
    a = np.asarray(harness.read_image(path), dtype=np.float64)[..., 3]
    px, py = a.mean(axis=0), a.mean(axis=1)
    return float((np.diff(px) ** 2).sum()), float((np.diff(py) ** 2).sum())


def anisotropy(still, blurred):
    (ex0, ey0), (ex1, ey1) = profile_energies(still), profile_energies(blurred)
    return (ex1 / ex0) / (ey1 / ey0)


class MotionBlurCrosscheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.blender = harness.need_program(harness.args.blender, "blender")
        shutil.rmtree(harness.args.work, ignore_errors=True)
        os.makedirs(harness.args.work)
        for name, wind in (("drift", (WIND, 0, 0)), ("still", (0, 0, 0))):
            with open(w(name + ".json"), "w") as f:
                json.dump(template(wind), f)
            subprocess.run([harness.args.cloudbake, w(name + ".json"), "-o", w(name + ".vdb"), "-q"], check=True)
        dilate_velocity(w("drift_0001.vdb"), w("dilated_0001.vdb"), (WIND, 0.0, 0.0))
        cls.render_py = os.path.join(harness.args.python_dir, "blender_render.py")
        cls.images = {}

    def cycles(self, name, out, *flags, script=None):
        path = w(out)
        if path in self.images:
            return path
        cmd = [self.blender, "-b", "--factory-startup", "-P", script or self.render_py, "--",
               w(name + "_0001.vdb"), path, "--res", RES, "--samples", CYCLES_SAMPLES, "--transparent",
               "--threads", "2"] + list(flags)
        p = subprocess.run(cmd, capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stdout[-2000:] + p.stderr[-2000:])
        self.assertTrue(os.path.exists(path), p.stdout[-2000:])
        self.images[path] = True
        return path

    def cloudrender(self, name, out, *flags):
        path = w(out)
        subprocess.run([harness.args.cloudrender, w(name + "_0001.vdb"), "-o", path, "--res", RES, "--transparent",
                        "--samples", "16", "-q"] + list(flags), check=True)
        return path

    def test_cloudrender_along_the_wind(self):
        self.assertLess(self.cloudrender_anisotropy(), 0.85)

    def test_cycles_still_cloud_unchanged(self):
        a = anisotropy(self.cycles("still", "cy_still_0.png"), self.cycles("still", "cy_still_1.png", "--shutter", "1"))
        self.assertLess(abs(a - 1.0), 0.1)

    def test_cycles_object_motion_control(self):
        script = w("object_motion.py")
        with open(script, "w") as f:
            f.write(OBJECT_MOTION.format(python=harness.args.python_dir, wind=WIND))
        a = anisotropy(self.cycles("drift", "cy_0.png"), self.cycles("drift", "cy_keyed.png", "--shutter", "1", script=script))
        self.assertLess(a, 0.85)

    def cloudrender_anisotropy(self, name="drift"):
        return anisotropy(self.cloudrender(name, "cr_%s_0.png" % name),
                          self.cloudrender(name, "cr_%s_1.png" % name, "--shutter", "1"))

    def test_cycles_velocity_along_the_wind(self):
        # The velocity active beyond the cloud: Cycles blurs, as much as cloudrender.
        still = self.cycles("dilated", "cy_dilated_0.png")
        self.assertLess(abs(anisotropy(self.cycles("drift", "cy_0.png"), still) - 1.0), 0.02)
        a = anisotropy(still, self.cycles("dilated", "cy_dilated_1.png", "--shutter", "1"))
        self.assertLess(a, 0.85)
        self.assertLess(abs(a - self.cloudrender_anisotropy("dilated")), 0.15)

    def test_cycles_velocity_of_the_bake_along_the_wind(self):
        # The bake's own velocity reaches a shell of one frame's motion beyond the density
        # (16 voxels here, 400 m): Cycles blurs it as much as cloudrender does.
        a = anisotropy(self.cycles("drift", "cy_0.png"), self.cycles("drift", "cy_1.png", "--shutter", "1"))
        print("blur measure A: Cycles %.3f, cloudrender %.3f" % (a, self.cloudrender_anisotropy()), file=sys.stderr)
        self.assertLess(a, 0.85)
        self.assertLess(abs(a - self.cloudrender_anisotropy()), 0.15)

def options(ap):
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--cloudbake", required=True)
    ap.add_argument("--cloudrender", required=True)
    ap.add_argument("--python-dir", required=True)
    ap.add_argument("--work", required=True)


if __name__ == "__main__":
    harness.main(options)
