#!/usr/bin/python3
"""A new user's Blender set-up renders white clouds on a blue sky.

examples/field_humilis.json baked at a coarse voxel size, then in a real headless Blender
started from the factory start-up file (cube, light, camera): the import operator, the
scene operator, a render with the operator's settings (scene_setup_probe.py; only the
resolution percentage and the samples lowered, for time). Checked:
  - a start-up scene the user has changed keeps its cube and light;
  - the set-up: Cycles, the volume bounces the cloud needs (at least 32; the total limit raised to match), denoising
    only if the build has a denoiser (Debian's Blender has none, and rendering with it on
    fails there), Standard view transform, the start-up cube and light gone and the
    camera kept, the scene's albedo, g(anisotropy_u), sun strength and colour applied;
  - the render succeeds;
  - the sunlit cloud is not darker than the sky around it: over cloudrender's opaque
    pixels (alpha > 0.9, the same camera) the mean luminance of the upper half of the
    cloud is at least that of the sky pixels (alpha < 0.01) in the cloud's box, grown;
  - the sky keeps its colours: Blender's sky pixels within 0.03 (8-bit sRGB / 255, mean
    absolute difference per channel) of cloudrender's;
  - the control: the operator's old leftovers (Filmic, 0 volume bounces) fail both.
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

import numpy as np  # noqa: E402

ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
SCENE = os.path.join(ROOT, "examples", "field_humilis.json")
PERCENT = 25  # of the scene's 540x360
SAMPLES = 32


def w(*p):
    return os.path.join(harness.args.work, *p)


def luminance(px):
    return 0.2126 * px[..., 0] + 0.7152 * px[..., 1] + 0.0722 * px[..., 2]


def blender_render(name, before=False, extra=()):
    cmd = [harness.args.blender, "-b", "--factory-startup", "-P", os.path.join(HERE, "scene_setup_probe.py"), "--",
           "--vdb", w("field.vdb"), "--scene", SCENE, "--out", w(name + ".png"), "--report", w(name + ".json"),
           "--percent", str(PERCENT), "--samples", str(SAMPLES)] + (["--before"] if before else []) + list(extra)
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, universal_newlines=True)
    if r.returncode != 0 or not os.path.isfile(w(name + ".json")):
        raise AssertionError("Blender failed (exit %d):\n%s" % (r.returncode, r.stdout[-3000:]))
    with open(w(name + ".json")) as f:
        return json.load(f), r.stdout


def measure(png, alpha, sky_reference):
    """(sunlit cloud luminance, sky-around luminance, sky colour difference) of a render."""
    img = harness.read_image(png)[..., :3]
    cloud = alpha > 0.9
    ys, xs = np.nonzero(cloud)
    # The sunlit part: the upper half of the cloud's rows (the sun is high; bases are shaded).
    upper = cloud & (np.arange(img.shape[0])[:, None] <= np.median(ys))
    grow = 8
    box = np.zeros_like(cloud)
    box[max(0, ys.min() - grow):ys.max() + grow + 1, max(0, xs.min() - grow):xs.max() + grow + 1] = True
    sky = box & (alpha < 0.01)
    L = luminance(img)
    sky_diff = float(np.abs(img[alpha < 0.01] - sky_reference[alpha < 0.01]).mean())
    return float(L[upper].mean()), float(L[sky].mean()), sky_diff


class SceneSetupRenders(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        harness.args.blender = harness.need_program(harness.args.blender, "blender")
        if os.path.isdir(harness.args.work):
            shutil.rmtree(harness.args.work)
        os.makedirs(harness.args.work)
        harness.on_success(lambda: shutil.rmtree(harness.args.work, True))
        subprocess.check_call([harness.args.cloudbake, SCENE, "-o", w("field.vdb"), "--voxel-size", "40", "--quiet"])
        res = "%dx%d" % (540 * PERCENT // 100, 360 * PERCENT // 100)
        for name, extra in (("alpha", ["--transparent"]), ("sky", [])):
            subprocess.check_call([harness.args.cloudrender, w("field.vdb"), "--scene", SCENE, "--res", res,
                                   "-o", w("cloudrender_%s.png" % name), "--quiet"] + extra)
        cls.alpha = harness.read_image(w("cloudrender_alpha.png"))[..., 3]
        cls.sky = harness.read_image(w("cloudrender_sky.png"))[..., :3]
        cls.after, cls.after_log = blender_render("after")
        cls.before, _ = blender_render("before", before=True)

    def test_setup(self):
        r = self.after
        self.assertEqual(r["start_objects"], ["Camera", "Cube", "Light"], "not the factory start-up scene")
        self.assertNotIn("Cube", r["objects"])
        self.assertNotIn("Light", r["objects"])
        self.assertIn("Camera", r["objects"], "the start-up camera is reused, not removed")
        self.assertEqual(r["engine"], "CYCLES")
        self.assertGreaterEqual(r["volume_bounces"], 32)
        self.assertEqual(r["volume_bounces"], r["cloud_bounces"], "the bounces the imported cloud needs")
        self.assertGreaterEqual(r["max_bounces"], r["volume_bounces"], "the total limit caps volume bounces")
        self.assertEqual(r["denoising"], r["has_denoiser"])
        self.assertEqual((r["view_transform"], r["look"], r["exposure"]), ("Standard", "None", 0.0))
        self.assertAlmostEqual(r["anisotropy"], 0.691786, places=5)  # g(0.75), eq. 3.14-3.15
        self.assertEqual([round(x, 6) for x in r["albedo"]], [0.99] * 3)
        self.assertEqual(r["sun_strength"], 4.0)
        self.assertEqual([round(x, 6) for x in r["sun_color"]], [1.0, 0.97, 0.9])
        self.assertGreater(r["eevee_volumetric_end"], 17000.0)  # the camera is 17 km from the field
        self.assertEqual(r["resolution"], [540, 360])
        self.assertEqual(r["defaults"]["addon"], r["defaults"]["blender_render"], "blender_render.py's defaults")

    def test_user_scene_keeps_its_objects(self):
        """A start-up scene the user has changed (the cube moved) keeps its cube and light."""
        r, _ = blender_render("touched", extra=["--touch", "--no-render"])
        self.assertIn("Cube", r["objects"])
        self.assertIn("Light", r["objects"])
        self.assertEqual(r["engine"], "CYCLES")  # the render set-up still applies

    def test_render_succeeds(self):
        self.assertTrue(self.after["render"])
        self.assertNotIn("OpenImageDenoiser", self.after_log)
        self.assertTrue(os.path.getsize(w("after.png")) > 0)

    def test_sunlit_cloud_not_darker_than_sky(self):
        cloud, sky, diff = measure(w("after.png"), self.alpha, self.sky)
        print("after: sunlit cloud %.3f, sky around %.3f, sky colour difference %.4f" % (cloud, sky, diff))
        self.assertGreaterEqual(cloud, sky)
        self.assertLess(diff, 0.03, "the sky's colours are not kept")

    def test_control_fails(self):
        """What the operator used to leave (Filmic, 0 bounces) fails the same checks."""
        cloud, sky, diff = measure(w("before.png"), self.alpha, self.sky)
        print("before: sunlit cloud %.3f, sky around %.3f, sky colour difference %.4f" % (cloud, sky, diff))
        self.assertLess(cloud, sky)
        self.assertGreater(diff, 0.03)


def options(p):
    p.add_argument("--blender", default="blender")
    p.add_argument("--cloudbake", required=True)
    p.add_argument("--cloudrender", required=True)
    p.add_argument("--work", required=True)


if __name__ == "__main__":
    harness.main(options)
