"""The sea under the clouds through the real cloudrender (render/src/ocean.cpp):
a mirror-flat sea mirrors a cloud 10 km away, grazing views stay finite and never black, the
bytes do not depend on --threads, a camera under the surface is handled and said, bad ocean keys
exit 2 naming the field, a tile too large for the memory exits 4 before anything is written.

    ocean_cli_test.py --cloudrender EXE [OceanCli.test_NAME ...]

The cloud is a pyopenvdb fog ellipsoid; images are read back with OpenImageIO.
"""
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

import numpy as np
import OpenImageIO as oiio
import pyopenvdb as vdb

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None


def read_image(path):
    buf = oiio.ImageBuf(path)
    px = buf.get_pixels(oiio.FLOAT)
    if px is None or buf.has_error:
        raise AssertionError(f"cannot read {path}: {buf.geterror()}")
    return np.asarray(px)


def cloud_grid(center=(0.0, 700.0, -10000.0), radii=(500.0, 350.0, 400.0), voxel=25.0):
    """A fog ellipsoid of density 1 − r², voxel `voxel` metres."""
    g = vdb.FloatGrid(0.0)
    g.name = "density"
    g.gridClass = vdb.GridClass.FOG_VOLUME
    g.transform = vdb.createLinearTransform(voxelSize=voxel)
    lo = [int(math.floor((center[a] - radii[a]) / voxel)) - 1 for a in range(3)]
    hi = [int(math.ceil((center[a] + radii[a]) / voxel)) + 1 for a in range(3)]
    ii, jj, kk = np.meshgrid(*[np.arange(lo[a], hi[a] + 1) for a in range(3)], indexing="ij")
    r2 = sum(((idx * voxel - center[a]) / radii[a]) ** 2 for a, idx in enumerate((ii, jj, kk)))
    rho = np.where(r2 < 1.0, 1.0 - r2, 0.0).astype(np.float32)
    g.copyFromArray(rho, ijk=tuple(lo), tolerance=0.0)
    return g


class OceanCli(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory(prefix="cloudbake-ocean-")
        self.dir = self.tmp.name
        self.vdb = os.path.join(self.dir, "cloud.vdb")
        vdb.write(self.vdb, grids=[cloud_grid()])

    def tearDown(self):
        self.tmp.cleanup()

    def path(self, name):
        return os.path.join(self.dir, name)

    def scene(self, name, ocean, camera, **extra):
        doc = {"cloudbake": 1, "clouds": [{"template": "unused.json"}], "camera": camera}
        if ocean is not None:
            doc["ocean"] = ocean
        doc.update(extra)
        p = self.path(name)
        with open(p, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=1)
        return p

    def render(self, scene, out, *flags, expect=0):
        r = subprocess.run([ARGS.cloudrender, self.vdb, "--scene", scene, "-o", out, *flags], capture_output=True, text=True)
        self.assertEqual(r.returncode, expect, "cloudrender %s exit %d: %s" % (" ".join(flags), r.returncode, r.stderr))
        return r

    def test_mirror(self):
        """wind_speed 0: a camera 1 m above the sea looking at the horizon sees the cloud 10 km
        away again below the horizon, mirrored (masks of cloud and reflection: IoU ≥ 0.8)."""
        w, h = 320, 240
        cam = {"position": [0, 1, 0], "look_at": [0, 1, -10000], "fov": 16, "resolution": [w, h]}
        s = self.scene("mirror.json", {"wind_speed": 0}, cam)
        self.render(s, self.path("with.exr"), "--threads", "2")
        self.render(s, self.path("without.exr"), "--threads", "2", "--kappa", "0")
        a, b = read_image(self.path("with.exr")), read_image(self.path("without.exr"))
        self.assertFalse(np.isnan(a).any())
        diff = np.abs(a[..., :3] - b[..., :3]).max(axis=2)
        # The horizon (y = 1 m seen from 1 m above an infinite plane) runs between rows h/2 − 1
        # and h/2: row y mirrors to row h − 1 − y.
        cloud = diff[: h // 2] > 0.02
        mirror = diff[h // 2:][::-1] > 0.02
        self.assertGreater(cloud.sum(), 400, "the cloud covers too few pixels to compare")
        self.assertGreater(mirror.sum(), 0.5 * cloud.sum(), "the reflection is missing")
        iou = (cloud & mirror).sum() / (cloud | mirror).sum()
        self.assertGreaterEqual(iou, 0.8, "cloud and reflection masks: IoU %.3f" % iou)
        # The reflection is the cloud seen through Fresnel's F < 1: dimmer, never brighter.
        self.assertLessEqual(diff[h // 2:].max(), diff[: h // 2].max() + 1e-3)

    def test_grazing(self):
        """A rough sea (12 m/s) seen from 1 m at grazing angles: every pixel finite, none black."""
        cam = {"position": [0, 1, 0], "look_at": [0, -5, -1000], "fov": 12, "resolution": [400, 200]}
        s = self.scene("grazing.json", {"wind_speed": 12, "wind_direction": [0.3, -1]}, cam)
        self.render(s, self.path("g.exr"), "--threads", "2")
        self.render(s, self.path("g.png"), "--threads", "2")
        px = read_image(self.path("g.exr"))[..., :3]
        self.assertTrue(np.isfinite(px).all(), "NaN or Inf in the EXR")
        self.assertGreater(px.max(axis=2).min(), 0.01, "a black pixel in the EXR")
        png = read_image(self.path("g.png"))[..., :3]
        self.assertGreater(png.max(axis=2).min(), 2.0 / 255.0, "a black pixel in the PNG")

    def test_threads(self):
        """The same bytes for --threads 1, 2 and 3 (PNG and EXR), with ocean and cast shadows."""
        cam = {"position": [0, 20, 2000], "look_at": [0, 600, -10000], "fov": 30, "resolution": [240, 160]}
        s = self.scene("threads.json", {"wind_speed": 8, "seed": 3}, cam, sun={"direction": [0.2, 0.4, -1.0]})
        for ext in ("png", "exr"):
            with self.subTest(format=ext):
                outs = []
                for t in ("1", "2", "3"):
                    out = self.path("t%s.%s" % (t, ext))
                    self.render(s, out, "--threads", t)
                    with open(out, "rb") as f:
                        outs.append(f.read())
                self.assertEqual(outs[0], outs[1])
                self.assertEqual(outs[0], outs[2])

    def test_shadow(self):
        """The cloud's shadow falls on the water: with the sun straight above the cloud, the sea
        under it is darker with cast shadows on than off (seen from above, where the water's own
        colour outweighs the reflected sky)."""
        cam = {"position": [0, 3000, -7000], "look_at": [0, 0, -10000], "fov": 40, "resolution": [200, 150]}
        s = self.scene("shadow.json", {"wind_speed": 5, "color": [0.05, 0.12, 0.16]}, cam, sun={"direction": [0, 1, 0]})
        self.render(s, self.path("on.exr"), "--shadows", "on")
        self.render(s, self.path("off.exr"), "--shadows", "off")
        on, off = read_image(self.path("on.exr"))[..., :3], read_image(self.path("off.exr"))[..., :3]
        # The sea point straight under the cloud (0, 0, −10000) is the look-at: the centre pixel.
        c_on, c_off = on[70:80, 95:105].mean(), off[70:80, 95:105].mean()
        self.assertLess(c_on, 0.8 * c_off, "no shadow under the cloud: %.4f vs %.4f" % (c_on, c_off))
        # Far from the cloud the sea is the same either way.
        self.assertAlmostEqual(float(on[140:, :20].mean()), float(off[140:, :20].mean()), places=4)

    def test_underwater(self):
        """A camera under the surface (or an ocean above the camera): the picture is the water's
        colour, exit 0, and a note says why."""
        for name, ocean, y in (("under", {"altitude": 0}, -5), ("above", {"altitude": 200}, 50)):
            with self.subTest(case=name):
                cam = {"position": [0, y, 0], "look_at": [0, y + 100, -10000], "resolution": [64, 48]}
                s = self.scene(name + ".json", dict(ocean, color=[0.02, 0.1, 0.15]), cam)
                r = self.render(s, self.path(name + ".exr"))
                self.assertIn("not above the ocean's surface", r.stderr)
                px = read_image(self.path(name + ".exr"))
                self.assertTrue(np.allclose(px[..., :3], [0.02, 0.1, 0.15], atol=1e-3), "not the water's colour")

    def test_ocean_flag(self):
        """--ocean adds the default sea when the scene has none; a scene's own ocean wins."""
        r = subprocess.run([ARGS.cloudrender, self.vdb, "--ocean", "--print-scene"], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        ocean = json.loads(r.stdout)["ocean"]
        self.assertEqual(ocean["altitude"], 0)
        self.assertEqual(ocean["wind_speed"], 7)
        r = subprocess.run([ARGS.cloudrender, self.vdb, "--print-scene"], capture_output=True, text=True)
        self.assertNotIn("ocean", json.loads(r.stdout))
        s = self.scene("own.json", {"altitude": -3, "wind_speed": 2}, {})
        r = subprocess.run([ARGS.cloudrender, self.vdb, "--scene", s, "--ocean", "--print-scene"], capture_output=True, text=True)
        self.assertEqual(json.loads(r.stdout)["ocean"]["wind_speed"], 2)
        out = self.path("flag.png")
        r = subprocess.run([ARGS.cloudrender, self.vdb, "--ocean", "-o", out, "--res", "96x64"], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("the ocean's 512² tile", r.stderr)

    def test_pov(self):
        """--export-pov writes the sea: a plane with the tile's heights as a 16-bit PGM for the
        normal, Fresnel reflection; POV-Ray renders it (ripples below the horizon, the sky above)."""
        cam = {"position": [0, 20, 0], "look_at": [0, 100, -3000], "fov": 40, "resolution": [160, 100]}
        s = self.scene("pov.json", {"wind_speed": 6, "seed": 1, "resolution": 128}, cam)
        pov = self.path("sea.pov")
        r = subprocess.run([ARGS.cloudrender, self.vdb, "--scene", s, "--export-pov", pov], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(self.path("sea_ocean.pgm"), "rb") as f:
            data = f.read()
        header = b"P5\n128 128\n65535\n"
        self.assertTrue(data.startswith(header))
        self.assertEqual(len(data), len(header) + 128 * 128 * 2)
        heights = np.frombuffer(data[len(header):], dtype=">u2")
        self.assertGreater(heights.std(), 1000, "a flat height map")
        with open(pov, encoding="utf-8") as f:
            text = f.read()
        self.assertIn("plane {", text)
        self.assertIn("fresnel on", text)
        self.assertIn("ior 1.33", text)
        if not shutil.which("povray"):
            raise unittest.SkipTest("povray is not installed")
        out = self.path("sea.png")
        r = subprocess.run(["povray", "-D", "+I" + pov, "+O" + out, "+W160", "+H100", "-GA"], capture_output=True, text=True,
                           cwd=self.dir)
        self.assertEqual(r.returncode, 0, r.stderr[-2000:])
        px = read_image(out)[..., :3].mean(axis=2)
        below, above = px[80:], px[:20]
        self.assertGreater(below.std(), 3 * above.std(), "no ripples on POV-Ray's sea")
        self.assertLess(below.mean(), above.mean(), "POV-Ray's sea is brighter than its sky")

    def test_thesis_figures(self):
        """scripts/thesis-figures.sh bakes and renders the three figures (540x360 and 1920x1080)
        and prints the table beside the thesis's times; each picture has sky above the horizon
        and a darker, rippled sea below it."""
        if not ARGS.cloudbake:
            raise unittest.SkipTest("cloudbake is not built")
        out = self.path("thesis")
        env = dict(os.environ, THREADS="2", CLOUDBAKE=ARGS.cloudbake, CLOUDRENDER=ARGS.cloudrender)
        r = subprocess.run([os.path.join(HERE, "..", "..", "scripts", "thesis-figures.sh"), out], capture_output=True, text=True, env=env)
        self.assertEqual(r.returncode, 0, r.stderr[-3000:])
        rows = [l for l in r.stdout.splitlines() if l.startswith("| 4.")]
        self.assertEqual(len(rows), 3, r.stdout)
        for n, thesis in ((1, 400), (2, 2260), (3, 1432)):
            with self.subTest(figure=n):
                self.assertIn("| %d |" % thesis, rows[n - 1])
                for name, (w, h) in (("figure_4_%d.png" % n, (540, 360)), ("figure_4_%d_1080p.png" % n, (1920, 1080))):
                    px = read_image(os.path.join(out, name))[..., :3]
                    self.assertEqual(px.shape[:2], (h, w))
                    sky, sea = px[: h // 10].mean(axis=2), px[-h // 10:].mean(axis=2)
                    self.assertLess(sea.mean(), sky.mean(), "%s: the bottom is not darker than the sky" % name)
                    # Ripples are fine detail: neighbouring pixels differ far more than in the sky
                    # (whose clouds are smooth at this scale).
                    detail = lambda a: float(np.abs(np.diff(a, axis=1)).mean())
                    self.assertGreater(detail(sea), 2 * detail(sky), "%s: no ripples at the bottom" % name)
                    self.assertGreater(px[..., 0].min() + px[..., 1].min() + px[..., 2].min(), 0.0, "%s: a black pixel" % name)

    def test_blender(self):
        """The add-on's scene set-up adds cloudrender's own sea: a plane at the scene's altitude
        whose normal is the slope tile cloudrender synthesizes (ocean_synth.py reproduces it:
        its heights equal --export-pov's 16-bit tile to one step), water with Fresnel for
        IOR 1.33; a scene without `ocean` gets none."""
        sys.path.insert(0, os.path.join(HERE, "..", "..", "python", "cloudbake_blender"))
        import ocean_synth  # noqa: E402  (no bpy: the package's __init__ needs Blender)
        cam = {"position": [0, 30, 0], "look_at": [0, 100, -3000], "resolution": [64, 48]}
        sea = {"altitude": -4, "wind_speed": 9, "seed": 5, "patch_size": 150, "resolution": 128, "wind_direction": [0.3, -1]}
        self.scene("sea.json", sea, cam)
        self.scene("nosea.json", None, cam)
        # The numpy synthesis against cloudrender's: the heights of --export-pov's tile.
        r = subprocess.run([ARGS.cloudrender, self.vdb, "--scene", self.path("sea.json"), "--export-pov", self.path("sea.pov")],
                           capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(self.path("sea_ocean.pgm"), "rb") as f:
            data = f.read()
        header = b"P5\n128 128\n65535\n"
        tile = np.frombuffer(data[len(header):], dtype=">u2").reshape(128, 128)[::-1].astype(np.float64)  # first row: last z
        h, sx, sz, L = ocean_synth.synthesize(dict(sea, color=[0, 0, 0], visibility=0))
        self.assertAlmostEqual(L, 150.0)
        q = np.round(65534.0 * (h.astype(np.float64) - h.min()) / (float(h.max()) - float(h.min())))
        self.assertLessEqual(np.abs(q - tile).max(), 1.0, "the numpy heights differ from cloudrender's")
        self.assertLess((q != tile).mean(), 0.02, "the numpy heights differ from cloudrender's")
        # The slopes are the heights' derivatives (spectral): compare with central differences.
        cell = L / 128
        dx = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) / (2 * cell)
        self.assertGreater(np.corrcoef(dx.ravel(), sx.ravel())[0, 1], 0.9)
        other = ocean_synth.synthesize(dict(sea, seed=6))[0]
        self.assertLess(abs(np.corrcoef(other.ravel(), h.ravel())[0, 1]), 0.1, "another seed, the same sea")

        blender = shutil.which("blender")
        if not blender:
            raise unittest.SkipTest("blender is not installed")
        probe = self.path("probe.py")
        with open(probe, "w", encoding="utf-8") as f:
            f.write("""
import json, sys, bpy
import numpy as np
sys.path.insert(0, %r)
from cloudbake_blender import scene_format, scene_setup
out = {}
for name in ("sea.json", "nosea.json"):
    s = scene_format.load(sys.argv[-1] + "/" + name, "scene")
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    scene_setup.apply_scene(bpy.context.scene, s)
    r = {}
    for o in bpy.context.scene.objects:
        r[o.name] = {"z": o.location[2], "modifiers": len(o.modifiers),
                     "material": o.active_material.name if o.type == "MESH" and o.active_material else None}
        if o.type == "MESH" and o.active_material:
            nodes = o.active_material.node_tree.nodes
            r[o.name]["ior"] = [n.inputs["IOR"].default_value for n in nodes if n.bl_idname == "ShaderNodeFresnel"]
            r[o.name]["images"] = [n.image.name for n in nodes if n.bl_idname == "ShaderNodeTexImage" and n.image]
    img = bpy.data.images.get("cloudbake ocean slopes")
    if img is not None and name == "sea.json":
        px = np.array(img.pixels[:], dtype=np.float64).reshape(img.size[1], img.size[0], 4)
        np.save(sys.argv[-1] + "/pixels.npy", px)
        r["image"] = {"size": list(img.size), "packed": img.packed_file is not None, "patch": img["cloudbake_patch_size"]}
    out[name] = r
print("RESULT " + json.dumps(out))
""" % os.path.join(HERE, "..", "..", "python"))
        r = subprocess.run([blender, "-b", "--factory-startup", "-P", probe, "--", self.dir], capture_output=True, text=True, timeout=300)
        line = [l for l in r.stdout.splitlines() if l.startswith("RESULT ")]
        self.assertTrue(line, r.stdout[-2000:] + r.stderr[-2000:])
        res = json.loads(line[0][len("RESULT "):])
        ob = res["sea.json"]["cloudbake ocean"]
        self.assertAlmostEqual(ob["z"], -4.0, places=4)
        self.assertEqual(ob["modifiers"], 0)
        self.assertEqual(ob["material"], "cloudbake water")
        self.assertAlmostEqual(ob["ior"][0], 1.33, places=5)
        self.assertEqual(ob["images"], ["cloudbake ocean slopes"])
        img = res["sea.json"]["image"]
        self.assertEqual(img["size"], [128, 128])
        self.assertTrue(img["packed"])
        self.assertAlmostEqual(img["patch"], 150.0)
        px = np.load(self.path("pixels.npy"))
        self.assertLess(np.abs(px[..., 0] - sx).max(), 1e-6, "the image's R is not dh/dx")
        self.assertLess(np.abs(px[..., 1] - sz).max(), 1e-6, "the image's G is not dh/dz")
        self.assertLess(np.abs(px[..., 2] - h).max(), 1e-5, "the image's B is not the height")
        self.assertNotIn("cloudbake ocean", res["nosea.json"])

    def test_bad_keys(self):
        """Bad ocean keys: exit 2, file:line:column and the field named, nothing written."""
        cases = [
            ({"wind_speed": -1}, "/ocean/wind_speed", "found -1"),
            ({"wind_speed": 200}, "/ocean/wind_speed", "[0, 60]"),
            ({"wind_direction": [0, 0]}, "/ocean/wind_direction", "not zero"),
            ({"wind_direction": [1, 0, 0]}, "/ocean/wind_direction", "2 numbers"),
            ({"resolution": 500}, "/ocean/resolution", "power of two"),
            ({"resolution": 512.5}, "/ocean/resolution", "integer"),
            ({"seed": "x"}, "/ocean/seed", "integer"),
            ({"color": [0, 0, -1]}, "/ocean/color", ""),
            ({"wind_sped": 5}, "/ocean/wind_sped", 'did you mean "wind_speed"'),
            ("calm", "/ocean", "object"),
        ]
        for ocean, pointer, words in cases:
            with self.subTest(ocean=ocean):
                s = self.scene("bad.json", ocean, {})
                out = self.path("bad.png")
                r = self.render(s, out, expect=2)
                self.assertRegex(r.stderr, r"bad\.json:\d+:\d+: " + re.escape(pointer))
                self.assertIn(words, r.stderr)
                self.assertFalse(os.path.exists(out))

    def test_memory_limit(self):
        """A tile too large for the memory (65536², about 160 GiB) is refused before anything
        is allocated or written: exit 4, the field and the estimate named."""
        s = self.scene("huge.json", {"resolution": 65536}, {"resolution": [64, 48]})
        out = self.path("huge.png")
        r = self.render(s, out, expect=4)
        self.assertRegex(r.stderr, r"huge\.json:\d+:\d+: /ocean/resolution: .*needs about [0-9.]+ GiB")
        self.assertFalse(os.path.exists(out))
        self.assertEqual([f for f in os.listdir(self.dir) if f.startswith("huge.png")], [])


def main():
    global ARGS
    ARGS = ctest_unittest.parse(["cloudrender"], ["cloudbake"])
    return ctest_unittest.main(ARGS.tests)


if __name__ == "__main__":
    sys.exit(main())
