"""Integration tests of the real cloudrender on grids other tools write: pyopenvdb grids with
odd transforms, a vdb_tool fog sphere, a Blender Mantaflow smoke cache, NanoVDB files, a
foreign grid's kappa, every OpenVDB file version. Each test method of ForeignGrids is one
CTest test (render_foreign_test.py --cloudrender EXE [...] [ForeignGrids.test_NAME ...]);
a test whose tool is missing raises unittest.SkipTest (exit 77)."""
import math
import os
import re
import shutil
import struct
import sys

import numpy as np
import pyopenvdb as vdb

import render_cli_common as common
from render_cli_common import (HERE, alpha_mask, blob_cloud, centroid, fill_world_ellipsoid, fog_grid,
                               iou, odd_transform, read_image)


class ForeignGrids(common.RenderCliCase):
    def test_odd_transforms(self):
        """The same world-space ellipsoid in a plain grid and in a rotated, non-uniformly scaled,
        translated grid stored as half floats covers the same pixels with the same opacity."""
        center, radii = (120.0, -35.0, 14.0), (9.0, 6.0, 5.0)
        plain = fog_grid()
        plain.transform = vdb.createLinearTransform(voxelSize=0.5)
        fill_world_ellipsoid(plain, center, radii)
        odd = fog_grid()
        odd.transform = odd_transform()
        odd.saveFloatAsHalf = True
        fill_world_ellipsoid(odd, center, radii)
        vdb.write(self.path("plain.vdb"), grids=[plain])
        vdb.write(self.path("odd.vdb"), grids=[odd])
        flags = ["--res", "96x72", "--camera", "150,-20,60", "--look-at", "120,-35,14", "--fov", "35",
                 "--kappa", "0.4", "--transparent"]
        self.render(self.path("plain.vdb"), self.path("plain.png"), *flags)
        self.render(self.path("odd.vdb"), self.path("odd.png"), *flags)
        a, b = alpha_mask(self.path("plain.png")), alpha_mask(self.path("odd.png"))
        self.assertTrue(a.sum() > 300, f"plain grid covers only {a.sum()} pixels")
        self.assertTrue(iou(a, b) >= 0.95, f"odd-transform grid covers other pixels: IoU {iou(a, b):.3f}")
        pa, _ = read_image(self.path("plain.png"))
        pb, _ = read_image(self.path("odd.png"))
        diff = np.abs(pa[..., 3] - pb[..., 3])
        self.assertTrue(diff.mean() < 0.02, f"alpha differs by {diff.mean():.4f} on average")
        # The grids' own voxel sizes differ by up to 2x: the same opacity shows κ is per world unit.

    def test_vdb_tool_sphere(self):
        """vdb_tool's fog sphere renders as a centred disc of the projected radius; its level set
        (without -ls2fog) is refused, naming the grid's class."""
        if not shutil.which("vdb_tool"):
            self.skipTest("vdb_tool is not installed")
        fog, ls = self.path("fog.vdb"), self.path("ls.vdb")
        self.tool(["vdb_tool", "-sphere", "r=20", "center=0,0,0", "dim=96", "-ls2fog", "-write", fog])
        self.tool(["vdb_tool", "-sphere", "r=20", "center=0,0,0", "dim=96", "-write", ls])
        info = self.tool([common.ARGS.cloudrender, ls, "-o", self.path("ls.png")], expect=3).stderr
        self.assertTrue("level set" in info and ls in info, f"level-set refusal message: {info}")
        out = self.path("fog.png")
        self.render(fog, out, "--res", "80x80", "--camera", "0,0,100", "--look-at", "0,0,0", "--fov", "30",
                 "--kappa", "1", "--transparent")
        m = alpha_mask(out, 0.5)
        cx, cy = centroid(m)
        self.assertTrue(abs(cx - 40) < 1 and abs(cy - 40) < 1, f"sphere centred at ({cx:.1f}, {cy:.1f}), expected (40, 40)")
        # Projected radius of a sphere of radius 20 seen from 100: tan⁻¹ of the tangent cone.
        half = math.tan(math.radians(15))
        r_px = (math.tan(math.asin(20 / 100)) / half) * 40
        r_meas = math.sqrt(m.sum() / math.pi)
        self.assertTrue(abs(r_meas - r_px) < 2.5, f"disc radius {r_meas:.1f} px, expected {r_px:.1f} px")

    def test_smoke_cache(self):
        """A Blender Mantaflow smoke cache (OpenVDB format, half floats, a vector velocity grid)."""
        if not shutil.which("blender"):
            self.skipTest("blender is not installed")
        cache = self.path("cache")
        self.tool(["blender", "-b", "--factory-startup", "-P", os.path.join(HERE, "make_smoke_cache.py"), "--", cache, "3"],
            timeout=300)
        vdbf = os.path.join(cache, "data", "fluid_data_0003.vdb")
        self.assertTrue(os.path.exists(vdbf), f"Blender wrote no {vdbf}")
        out = self.path("smoke.png")
        self.render(vdbf, out, "--res", "64x64", "--kappa", "20", "--transparent")
        m = alpha_mask(out)
        self.assertTrue(m.sum() > 50, f"smoke covers only {m.sum()} pixels")
        # Default choice is `density`; --grid picks another float grid; a vector grid is refused.
        self.render(vdbf, self.path("flame.png"), "--grid", "flame", "--res", "32x32")
        flame, flame_spec = read_image(self.path("flame.png"))
        self.assertEqual((flame_spec.width, flame_spec.height), (32, 32), "--grid flame: image size")
        self.assertTrue(np.isfinite(flame).all(), "--grid flame: non-finite pixels")
        err = self.tool([common.ARGS.cloudrender, vdbf, "-o", self.path("vel.png"), "--grid", "velocity"], expect=3).stderr
        for word in ("velocity", "vec3s", "density", "flame", "temperature", "shadow"):
            self.assertIn(word, err, "refusal of --grid velocity does not list it")
        self.assertFalse(os.path.exists(self.path("vel.png")), "an output was left after a refusal")
        # Any VDB renders without flags: with no flags but -o the smoke shows (kappa from the grid), the summary names
        # the other grids, and --list prints them all like vdb_print.
        err = self.render_noisy(vdbf, self.path("noflags.png"), "--res", "64x64")
        self.assertIn("from the grid", err)
        for word in ("flame", "temperature", "velocity", "--grid"):
            self.assertIn(word, err, "the summary lists the file's other grids")
        self.render(vdbf, self.path("noflags_t.png"), "--res", "64x64", "--transparent")
        m = alpha_mask(self.path("noflags_t.png"))
        self.assertTrue(m.sum() > 50, f"no-flag smoke covers only {m.sum()} pixels")
        lst = self.tool([common.ARGS.cloudrender, vdbf, "--list"]).stdout
        for word in ("density", "flame", "temperature", "shadow", "velocity", "Tree_float_5_4_3", "Tree_vec3s_5_4_3", "voxel", "->"):
            self.assertIn(word, lst, "--list output")

    # ---------------------------------------------------------------- any VDB, no flags needed

    def render_noisy(self, vdb_path, out, *flags, expect=0):
        """Render without --quiet: the summary line (stderr) is part of what is checked."""
        return self.tool([common.ARGS.cloudrender, vdb_path, "-o", out, *flags], expect=expect).stderr

    def assert_same_png(self, a, b, what):
        with open(a, "rb") as fa, open(b, "rb") as fb:
            self.assertTrue(fa.read() == fb.read(), f"{what}: {a} and {b} differ")

    def assert_close_png(self, a, b, what, max_diff=3 / 255, mean_diff=0.25 / 255):
        pa, _ = read_image(a)
        pb, _ = read_image(b)
        d = np.abs(pa - pb)
        self.assertTrue(d.max() <= max_diff + 1e-6 and d.mean() <= mean_diff,
                        f"{what}: differ by up to {d.max() * 255:.2f}/255, {d.mean() * 255:.4f}/255 on average")

    def test_nanovdb(self):
        """.nvdb input renders to the same image as the .vdb of the same grid: byte for byte for
        float grids (cloudbake's and nanovdb_convert's, uncompressed, zip and blosc), within
        3/255 per channel and 0.25/255 on average for Fp16 (16-bit quantization per leaf:
        |error| <= (max - min)/131070 of the leaf's values). With no flags but -o."""
        if not common.ARGS.cloudbake:
            self.skipTest("cloudbake is not built")
        tpl = os.path.join(common.ARGS.examples, "cumulus_humilis.json")
        for name, extra in (("c.vdb", []), ("c.nvdb", []), ("ch.nvdb", ["--half"])):
            self.tool([common.ARGS.cloudbake, tpl, "-o", self.path(name), "--voxel-size", "40", "--quiet", *extra])
        res = ["--res", "96x64"]
        err_vdb = self.render_noisy(self.path("c.vdb"), self.path("c_vdb.png"), *res)
        err_nvdb = self.render_noisy(self.path("c.nvdb"), self.path("c_nvdb.png"), *res)
        self.render(self.path("ch.nvdb"), self.path("ch_nvdb.png"), *res)
        for err in (err_vdb, err_nvdb):
            self.assertIn("cloudbake's physical default", err, "a cloudbake grid keeps kappa 0.01")
        self.assertIn("NanoVDB float", err_nvdb)
        self.assert_same_png(self.path("c_vdb.png"), self.path("c_nvdb.png"), "cloudbake .vdb vs .nvdb")
        self.assert_close_png(self.path("c_vdb.png"), self.path("ch_nvdb.png"), "cloudbake .vdb vs Fp16 .nvdb")
        lst = self.tool([common.ARGS.cloudrender, self.path("ch.nvdb"), "--list"]).stdout
        self.assertIn("NanoVDB 32.", lst)
        self.assertIn("Float16", lst)
        # nanovdb_convert of a foreign grid with an odd transform (kappa chosen from the grid).
        if not shutil.which("nanovdb_convert"):
            self.skipTest("nanovdb_convert is not installed (libnanovdb-tools)")
        g = fog_grid()
        g.transform = odd_transform()
        fill_world_ellipsoid(g, (120.0, -35.0, 14.0), (9.0, 6.0, 5.0))
        t = fog_grid("temperature")
        t.fill((0, 0, 0), (3, 3, 3), 300.0, True)
        v = vdb.Vec3SGrid()
        v.name = "velocity"
        v.fill((0, 0, 0), (3, 3, 3), (1.0, 0.0, 0.0), True)
        vdb.write(self.path("odd.vdb"), grids=[g, t, v])
        self.render(self.path("odd.vdb"), self.path("odd_vdb.png"), *res)
        for label, flags in (("none", []), ("zip", ["-z"]), ("blosc", ["-b"]), ("fp16", ["--fp16"])):
            with self.subTest(codec=label):
                nv = self.path(f"odd_{label}.nvdb")
                self.tool(["nanovdb_convert", "-f", *flags, self.path("odd.vdb"), nv])
                out = self.path(f"odd_{label}.png")
                self.render(nv, out, *res)
                if label == "fp16":
                    self.assert_close_png(self.path("odd_vdb.png"), out, "nanovdb_convert --fp16")
                else:
                    self.assert_same_png(self.path("odd_vdb.png"), out, f"nanovdb_convert {label}")
                # --grid picks another float grid of a NanoVDB file; a vector grid is refused.
                self.render(nv, self.path("t.png"), "--grid", "temperature", "--res", "16x16")
                err = self.tool([common.ARGS.cloudrender, nv, "-o", self.path("v.png"), "--grid", "velocity"], expect=3).stderr
                self.assertIn("Vec3f", err)

    def test_foreign_kappa(self):
        """A grid without cloudbake metadata renders visibly with no flags (kappa from the grid);
        a kappa that empties or saturates the image is named in the summary with a suggestion."""
        g = fog_grid()
        g.transform = odd_transform()
        fill_world_ellipsoid(g, (120.0, -35.0, 14.0), (9.0, 6.0, 5.0), rho=37.0)  # any density scale
        vdb.write(self.path("odd.vdb"), grids=[g])
        res = ["--res", "96x72", "--transparent"]
        err = self.render_noisy(self.path("odd.vdb"), self.path("odd.png"), *res)
        self.assertIn("from the grid", err)
        self.assertNotIn("note:", err, "the grid's own kappa needs no advice")
        px, _ = read_image(self.path("odd.png"))
        a = px[..., 3]
        self.assertTrue((a > 0.1).sum() > 300 and a.max() > 0.9, f"no-flag render: {(a > 0.1).sum()} px, max alpha {a.max():.3f}")
        self.assertTrue((a > 0.99).sum() < 0.9 * (a > 1 / 255).sum(), "the grid's kappa saturates the image")
        chosen = re.search(r"kappa (\S+) \(from the grid", err).group(1)
        for kappa, word in (("1e-7", "nearly empty"), ("1e5", "fully opaque")):
            with self.subTest(kappa=kappa):
                e = self.render_noisy(self.path("odd.vdb"), self.path("k.png"), *res, "--kappa", kappa)
                self.assertIn(word, e)
                self.assertIn(f"try --kappa {chosen} ", e, "the suggestion is the grid's kappa")
        # The same grid scaled by 1000 renders the same picture (kappa follows the density scale).
        g2 = fog_grid()
        g2.transform = odd_transform()
        fill_world_ellipsoid(g2, (120.0, -35.0, 14.0), (9.0, 6.0, 5.0), rho=37000.0)
        vdb.write(self.path("odd1000.vdb"), grids=[g2])
        self.render(self.path("odd1000.vdb"), self.path("odd1000.png"), *res)
        self.assert_close_png(self.path("odd.png"), self.path("odd1000.png"), "density x1000", 2 / 255, 0.1 / 255)
        # A scene that sets kappa wins; one that does not leaves the grid's rule.
        scene = self.path("s.json")
        with open(scene, "w") as f:
            f.write('{"cloudbake": 1, "shading": {"kappa": 1e-7}}')
        e = self.render_noisy(self.path("odd.vdb"), self.path("k.png"), *res, "--scene", scene)
        self.assertIn("the scene's shading.kappa", e)
        with open(scene, "w") as f:
            f.write('{"cloudbake": 1, "shading": {}}')
        e = self.render_noisy(self.path("odd.vdb"), self.path("k.png"), *res, "--scene", scene)
        self.assertIn("from the grid", e)
        # vdb_tool's fog sphere, no flags at all but -o.
        if not shutil.which("vdb_tool"):
            self.skipTest("vdb_tool is not installed")
        fog = self.path("fog.vdb")
        self.tool(["vdb_tool", "-sphere", "r=20", "center=0,0,0", "dim=96", "-ls2fog", "-write", fog])
        self.render(fog, self.path("fog.png"), "--res", "64x64", "--transparent")
        m = alpha_mask(self.path("fog.png"), 0.5)
        self.assertTrue(m.sum() > 200, f"vdb_tool sphere covers only {m.sum()} pixels")

    def test_versions(self):
        """Files by other writers and versions: the OpenVDB 10 (Debian) file as written, the same
        bytes with the header's library version patched to 12.0 (what Blender 4's OpenVDB 11/12
        writes: file format 224, a newer library; made by patching here, no such writer being
        installed), and format 225 with library 13.0 (what OpenVDB 13 writes for a float grid:
        224's bytes, the version changed; made by patching here too) render identically;
        format versions outside 222-225 are refused by number."""
        g = blob_cloud()
        vdb.write(self.path("v10.vdb"), grids=[g])
        data = open(self.path("v10.vdb"), "rb").read()
        version, major, minor = struct.unpack("<III", data[8:20])
        self.assertEqual((version, major), (224, 10), "Debian's OpenVDB 10 writes format 224")
        patched = data[:12] + struct.pack("<II", 12, 0) + data[20:]
        with open(self.path("v12.vdb"), "wb") as f:
            f.write(patched)
        lst = self.tool([common.ARGS.cloudrender, self.path("v12.vdb"), "--list"]).stdout
        self.assertIn("file format 224, written by OpenVDB 12.0", lst)
        self.render(self.path("v10.vdb"), self.path("v10.png"), "--res", "64x48")
        self.render(self.path("v12.vdb"), self.path("v12.png"), "--res", "64x48")
        self.assert_same_png(self.path("v10.png"), self.path("v12.png"), "library version 10.0 vs 12.0")
        with open(self.path("v13.vdb"), "wb") as f:
            f.write(data[:8] + struct.pack("<III", 225, 13, 0) + data[20:])
        lst = self.tool([common.ARGS.cloudrender, self.path("v13.vdb"), "--list"]).stdout
        self.assertIn("file format 225, written by OpenVDB 13.0", lst)
        self.render(self.path("v13.vdb"), self.path("v13.png"), "--res", "64x48")
        self.assert_same_png(self.path("v10.png"), self.path("v13.png"), "file format 224 vs 225")
        for v in (221, 226, 300):
            with self.subTest(version=v):
                p = self.path(f"v{v}.vdb")
                with open(p, "wb") as f:
                    f.write(data[:8] + struct.pack("<I", v) + data[12:])
                err = self.tool([common.ARGS.cloudrender, p, "-o", self.path("x.png")], expect=3).stderr
                self.assertIn(f"version {v}", err)
                self.assertIn("222 to 225", err)



if __name__ == "__main__":
    sys.exit(common.main(__doc__))
