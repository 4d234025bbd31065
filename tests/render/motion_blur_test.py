"""cloudrender --shutter: motion blur from an animated bake's velocity grid, on the real programs.

    motion_blur_test.py --cloudrender EXE --cloudbake EXE [MotionBlur.test_NAME ...]

A small cloud (three ellipsoids, 25 m voxels, a few thousand voxels) is baked as frame 1 of
an animation drifting with the wind along +x (the screen's horizontal: the camera frames it
from +z), along +y (the screen's vertical), and still (wind 0: a velocity grid of zeros).
The blur is measured by the alpha image's gradient energy along the screen's x and y,
gx = Σ (a[y, x+1] − a[y, x])², gy likewise, of the blurred frame against the same frame
without blur: A = (gx_blur / gx) / (gy_blur / gy). Motion blur along x lowers gx much more
than gy (A well under 1); along y the reverse (A well over 1); a still cloud, or a shutter
of 0, changes no byte. The texture's own averaging lowers both energies, so the test is on
their ratio, not on either alone. Each render is 96x64 and takes well under a second.
"""
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import numpy as np
import OpenImageIO as oiio

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None  # set by main()
RES = "96x64"
SAMPLES = "16"  # rays per pixel where the cloud is: the shutter's time samples
# A drift of 400 m/s at 1 fps over a shutter of 1 frame: 400 m, a quarter of the cloud.
WIND = 400.0


def template(wind):
    return {
        "cloudbake": 1,
        "name": "drifting cloud",
        "voxel_size": 25.0,
        "noise": {"seed": 3, "space": "ellipsoid", "scale": 1.0, "octaves": 0},
        "threshold": {"boundary": 0.6, "falloff": 2.0},
        "ellipsoids": [
            {"center": [0, 1250, 0], "radii": [500, 280, 400]},
            {"center": [-350, 1210, 80], "radii": [330, 230, 300]},
            {"center": [380, 1220, -60], "radii": [340, 230, 300]},
        ],
        "animation": {"frames": [1, 1], "fps": 1, "wind": list(wind), "evolution": 0},
    }


def alpha(path):
    buf = oiio.ImageBuf(path)
    px = buf.get_pixels(oiio.FLOAT)
    if px is None or buf.has_error:
        raise AssertionError("cannot read %s: %s" % (path, buf.geterror()))
    return np.asarray(px, dtype=np.float64)[..., 3]


def energies(path):
    """(gx, gy): the alpha image's squared differences along the screen's x and y."""
    a = alpha(path)
    return float((np.diff(a, axis=1) ** 2).sum()), float((np.diff(a, axis=0) ** 2).sum())


def anisotropy(still, blurred):
    """(gx_blur / gx) / (gy_blur / gy): < 1 when the blur runs along x, > 1 along y."""
    (gx0, gy0), (gx1, gy1) = energies(still), energies(blurred)
    return (gx1 / gx0) / (gy1 / gy0)


def same_bytes(a, b):
    with open(a, "rb") as fa, open(b, "rb") as fb:
        return fa.read() == fb.read()


class MotionBlur(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        if not ARGS.cloudbake:
            raise unittest.SkipTest("cloudbake is not built")
        cls.work = tempfile.mkdtemp(prefix="motion_blur_")
        cls.vdb = {}
        for name, wind, extra in (("x", (WIND, 0, 0), []), ("y", (0, WIND, 0), []), ("still", (0, 0, 0), []),
                                  ("novel", (WIND, 0, 0), ["--no-velocity"])):
            src = os.path.join(cls.work, name + ".json")
            with open(src, "w") as f:
                json.dump(template(wind), f)
            subprocess.run([ARGS.cloudbake, src, "-o", os.path.join(cls.work, name + ".vdb"), "-q"] + extra, check=True)
            cls.vdb[name] = os.path.join(cls.work, name + "_0001.vdb")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.work, ignore_errors=True)

    def render(self, name, out, *flags, expect=0):
        path = os.path.join(self.work, out)
        p = subprocess.run([ARGS.cloudrender, self.vdb[name], "-o", path, "--res", RES, "--transparent", "-q"] + list(flags),
                           capture_output=True, text=True)
        self.assertEqual(p.returncode, expect, p.stderr)
        return path, p.stderr

    def test_smear(self):
        """The blur runs along the wind's screen direction, for both lighting models."""
        for lighting in ("ontogenetic", "physical"):
            for name, along_x in (("x", True), ("y", False)):
                with self.subTest(lighting=lighting, wind=name):
                    base = ["--samples", SAMPLES, "--lighting", lighting]
                    still, _ = self.render(name, "%s_%s_0.png" % (name, lighting), *base)
                    blurred, _ = self.render(name, "%s_%s_1.png" % (name, lighting), *base, "--shutter", "1")
                    a = anisotropy(still, blurred)
                    if along_x:
                        self.assertLess(a, 0.85, "wind along x: gx should fall much more than gy")
                    else:
                        self.assertGreater(a, 1.0 / 0.85, "wind along y: gy should fall much more than gx")

    def test_extent(self):
        """A longer shutter smears further: a shutter of 1 frame lowers gx more than half a frame."""
        base = ["--samples", SAMPLES]
        still, _ = self.render("x", "ext_0.png", *base)
        half, _ = self.render("x", "ext_h.png", *base, "--shutter", "0.5")
        one, _ = self.render("x", "ext_1.png", *base, "--shutter", "1")
        # Half a frame and one frame carry lookups 100 and 200 m (4 and 8 voxels) each way. The
        # bake's velocity reaches 16 voxels past the density, but cloudrender samples it only
        # in the density's own leaves (render/src/volume/velocity_field.h), so its smear stops
        # growing where those leaves end, up to 8 voxels out: a shutter of 2 frames (16 voxels)
        # smears this cloud barely more than 1 frame does.
        self.assertLess(energies(one)[0], 0.9 * energies(half)[0])
        self.assertLess(energies(half)[0], 0.9 * energies(still)[0])
        # --fps (over the grid's cloudbake_fps of 1) counts the frames in seconds: 2 frames at
        # 2 fps are the same second as 1 frame at 1 fps.
        fps, _ = self.render("x", "ext_fps.png", *base, "--shutter", "2", "--fps", "2")
        self.assertTrue(same_bytes(fps, one))

    def test_still(self):
        """A still cloud (velocity 0) does not blur, and a shutter of 0 changes nothing."""
        plain, _ = self.render("still", "still_plain.png", "--samples", "1")
        shut, _ = self.render("still", "still_shutter.png", "--samples", "1", "--shutter", "1")
        self.assertTrue(same_bytes(plain, shut), "a velocity of 0 moved the density")
        plain, _ = self.render("x", "x_plain.png")
        zero, _ = self.render("x", "x_zero.png", "--shutter", "0")
        self.assertTrue(same_bytes(plain, zero), "--shutter 0 changed the image")
        # camera.shutter of a scene file is the same setting.
        scene = os.path.join(self.work, "shutter_scene.json")
        with open(scene, "w") as f:
            json.dump({"cloudbake": 1, "camera": {"shutter": 1}}, f)
        flag, _ = self.render("x", "x_flag.png", "--shutter", "1")
        key, _ = self.render("x", "x_key.png", "--scene", scene)
        self.assertTrue(same_bytes(flag, key), "camera.shutter and --shutter differ")
        self.assertFalse(same_bytes(flag, plain), "--shutter 1 left a drifting cloud unchanged")

    def test_threads(self):
        """The blurred image is the same bytes for 1 and 2 threads."""
        one, _ = self.render("x", "t1.png", "--samples", SAMPLES, "--shutter", "1", "--threads", "1")
        two, _ = self.render("x", "t2.png", "--samples", SAMPLES, "--shutter", "1", "--threads", "2")
        self.assertTrue(same_bytes(one, two))

    def test_refused(self):
        """Bad flags and keys are exit 2, a grid without velocity exit 3, and nothing is written."""
        cases = [
            ("novel", ["--shutter", "1"], 3, "velocity"),
            ("x", ["--shutter=-1"], 2, "--shutter"),
            ("x", ["--shutter", "nan"], 2, "--shutter"),
            ("x", ["--shutter", "inf"], 2, "--shutter"),
            ("x", ["--shutter", "1e9"], 2, "--shutter"),
            ("x", ["--shutter", "1", "--fps", "0"], 2, "--fps"),
            ("x", ["--shutter", "1", "--lighting", "reference"], 2, "reference"),
        ]
        for i, (name, flags, code, word) in enumerate(cases):
            with self.subTest(flags=flags):
                out = "refused_%d.png" % i
                _, err = self.render(name, out, *flags, expect=code)
                self.assertIn(word, err)
                self.assertFalse(os.path.exists(os.path.join(self.work, out)))
                self.assertEqual([f for f in os.listdir(self.work) if f.startswith(".") or f.startswith("refused")], [])
        scene = os.path.join(self.work, "bad_shutter.json")
        with open(scene, "w") as f:
            json.dump({"cloudbake": 1, "camera": {"shutter": -1}}, f)
        _, err = self.render("x", "refused_scene.png", "--scene", scene, expect=2)
        self.assertIn("/camera/shutter", err)
        self.assertFalse(os.path.exists(os.path.join(self.work, "refused_scene.png")))


def main():
    global ARGS
    ARGS = ctest_unittest.parse(["cloudrender"], ["cloudbake"])
    return ctest_unittest.main(ARGS.tests)


if __name__ == "__main__":
    sys.exit(main())
