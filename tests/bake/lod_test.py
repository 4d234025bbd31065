#!/usr/bin/python3
"""Levels of detail with the real `cloudbake --lod N` and `cloudrender` (docs/FORMATS.md, the baked grid).

usage: lod_test.py --cloudbake EXE --cloudrender EXE --examples DIR [Lod.test_NAME ...]

Each level keeps the full grid's mass (mean density × volume, the optical depth through the
cloud) within 2 %, and each level voxel is the mean of its 2×2×2 children at their centre;
the grids are named and sized as OpenVDB's MultiResGrid names them; the bytes are the same
for 1 and 2 threads; merged tiles with levels are the single bake's bytes; bad --lod values
are exit 2 with nothing written; a far render of the levels matches the full grid's.
"""
import filecmp
import os
import re
import subprocess
import sys
import tempfile
import unittest

import numpy as np
import pyopenvdb as vdb

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None


def run(exe, *args):
    p = subprocess.run([exe, *map(str, args)], capture_output=True, text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


def example(name):
    return os.path.join(ARGS.examples, name)


def dense(grid):
    """The grid's active values as a dense array and the index of its [0,0,0]."""
    (lo, hi) = grid.evalActiveVoxelBoundingBox()
    shape = tuple(h - l + 1 for l, h in zip(lo, hi))
    a = np.zeros(shape, dtype=np.float32)
    grid.copyToArray(a, ijk=lo)
    return a, np.array(lo)


class Lod(unittest.TestCase):
    def setUp(self):
        self._tmp = tempfile.TemporaryDirectory()
        self.tmp = self._tmp.name

    def tearDown(self):
        self._tmp.cleanup()

    def path(self, name):
        return os.path.join(self.tmp, name)

    def bake(self, src, out, *flags):
        rc, _, err = run(ARGS.cloudbake, src, "-o", out, "-q", *flags)
        self.assertEqual(rc, 0, err)
        return out

    def test_levels_keep_the_mean(self):
        """Every level's mass within 2 % of level 0's; a level voxel = the mean of its children."""
        out = self.bake(example("cumulus_humilis.json"), self.path("lod.vdb"), "--lod", "4")
        grids = {g.name: g for g in vdb.readAll(out)[0]}
        full = grids["density"]
        vs = full.transform.voxelSize()[0]
        mass0 = sum(v for _, v in ((None, it.value) for it in full.citerOnValues())) * vs ** 3
        self.assertGreater(mass0, 0)
        fine, fine_lo = dense(full)
        for level in (1, 2, 3):
            g = grids[f"density_level_{level}"]
            s = 2 ** level
            mass = sum(it.value for it in g.citerOnValues()) * (s * vs) ** 3
            self.assertAlmostEqual(mass / mass0, 1.0, delta=0.02, msg=f"level {level}")
            # A few voxels of the level against the mean of their s³ level-0 children, at their centre.
            coarse, lo = dense(g)
            picks = np.argwhere(coarse > 0.5 * coarse.max())[:: max(1, int(np.sum(coarse > 0.5 * coarse.max())) // 20)]
            self.assertGreater(len(picks), 3)
            for p in picks:
                ijk = lo + p
                child = ijk * s - fine_lo
                box = np.zeros((s, s, s), dtype=np.float64)
                src = fine[max(child[0], 0):child[0] + s, max(child[1], 0):child[1] + s, max(child[2], 0):child[2] + s]
                box[: src.shape[0], : src.shape[1], : src.shape[2]] = src
                self.assertAlmostEqual(float(coarse[tuple(p)]), box.mean(), delta=1e-4 + 1e-4 * box.mean(), msg=f"level {level} {ijk}")
                centre = full.transform.indexToWorld(tuple(float(c) for c in ijk * s + (s - 1) / 2.0))
                np.testing.assert_allclose(g.transform.indexToWorld(tuple(int(c) for c in ijk)), centre, atol=1e-9)

    def test_names_and_voxel_sizes(self):
        """density, density_level_1 … at 2×, 4× … the voxel size; velocity levels for frames; .nvdb too."""
        out = self.bake(example("cumulus_humilis.json"), self.path("lod.vdb"), "--lod", "3")
        metas = vdb.readAllGridMetadata(out)
        self.assertEqual([g.name for g in metas], ["density", "density_level_1", "density_level_2"])
        vs = metas[0].transform.voxelSize()[0]
        for level, g in enumerate(metas):
            self.assertEqual(g.transform.voxelSize()[0], vs * 2 ** level)
            self.assertEqual(g.gridClass, vdb.GridClass.FOG_VOLUME)
        self.assertEqual(metas[0].metadata["cloudbake_lod_levels"], 3)
        # An animated bake: velocity and its levels after the density's.
        self.bake(example("cumulus_congestus_growing.json"), self.path("f.vdb"), "--frames", "1", "--lod", "3")
        names = [g.name for g in vdb.readAllGridMetadata(self.path("f_0001.vdb"))]
        self.assertEqual(names, ["density", "density_level_1", "density_level_2", "velocity", "velocity_level_1", "velocity_level_2"])
        vel = {g.name: g for g in vdb.readAll(self.path("f_0001.vdb"))[0]}
        v0 = np.array([it.value for it in vel["velocity"].citerOnValues()])
        v2 = np.array([it.value for it in vel["velocity_level_2"].citerOnValues()])
        # Active where density_level_2 is, and on the velocity's shell beyond it: wherever a
        # child in velocity_level_1 is active.
        on2 = {it.min for it in vel["velocity_level_2"].citerOnValues()}
        self.assertTrue({it.min for it in vel["density_level_2"].citerOnValues()} < on2)
        self.assertEqual(on2, {tuple(c >> 1 for c in it.min) for it in vel["velocity_level_1"].citerOnValues()})
        # The density-weighted mean of a drift stays the drift (within the range of level 0's).
        self.assertTrue(np.all(v2.min(axis=0) >= v0.min(axis=0) - 1e-4) and np.all(v2.max(axis=0) <= v0.max(axis=0) + 1e-4))
        # .nvdb: the same grids, listed by cloudrender.
        self.bake(example("cumulus_humilis.json"), self.path("lod.nvdb"), "--lod", "3")
        rc, listing, err = run(ARGS.cloudrender, self.path("lod.nvdb"), "--list")
        self.assertEqual(rc, 0, err)
        for name in ("density", "density_level_1", "density_level_2"):
            self.assertRegex(listing, rf"\b{name}\b")

    def test_deterministic_threads(self):
        """--lod 3 writes the same bytes with 1 and 2 threads; without --lod the bytes are unchanged by the flag's default."""
        src = example("field_humilis.json")
        a = self.bake(src, self.path("a.vdb"), "--lod", "3", "--threads", "1")
        b = self.bake(src, self.path("b.vdb"), "--lod", "3", "--threads", "2")
        self.assertTrue(filecmp.cmp(a, b, shallow=False))
        c = self.bake(src, self.path("c.vdb"), "--lod", "1")
        d = self.bake(src, self.path("d.vdb"))
        self.assertTrue(filecmp.cmp(c, d, shallow=False))
        self.assertFalse(filecmp.cmp(a, d, shallow=False))

    def test_tiles_merge_with_levels(self):
        """Merged tiles baked with --lod 3 are the single --lod 3 bake, byte for byte (levels span tile borders)."""
        src = example("field_humilis.json")
        whole = self.bake(src, self.path("whole.vdb"), "--lod", "3")
        for n in (2, 3):
            tiles = [self.bake(src, self.path(f"t{n}_{i}.vdb"), "--lod", "3", "--tile", f"{i}/{n}") for i in range(1, n + 1)]
            self.assertIn("density_level_2", [g.name for g in vdb.readAllGridMetadata(tiles[0])])
            merged = self.path(f"m{n}.vdb")
            rc, _, err = run(ARGS.cloudbake, "merge", *tiles, "-o", merged, "-q")
            self.assertEqual(rc, 0, err)
            self.assertTrue(filecmp.cmp(whole, merged, shallow=False), f"{n} tiles")
        # Tiles of different --lod are refused, nothing written.
        other = self.bake(src, self.path("o_2.vdb"), "--lod", "2", "--tile", "2/2")
        rc, _, err = run(ARGS.cloudbake, "merge", self.path("t2_1.vdb"), other, "-o", self.path("bad.vdb"))
        self.assertEqual(rc, 2, err)
        self.assertIn("--lod", err)
        self.assertFalse(os.path.exists(self.path("bad.vdb")))

    def render(self, vdb_path, out, *flags):
        rc, _, err = run(ARGS.cloudrender, vdb_path, "-o", out, "--camera", "0,1300,40000", "--look-at", "0,1300,0",
                         "--fov", "5", "--res", "320x200", "--transparent", *flags)
        self.assertEqual(rc, 0, err)
        return out, err

    @staticmethod
    def luminance(path):
        import OpenImageIO as oiio
        a = oiio.ImageBuf(path).get_pixels(oiio.FLOAT)
        return 0.2126 * a[..., 0] + 0.7152 * a[..., 1] + 0.0722 * a[..., 2]

    def test_far_render_matches_full_grid(self):
        """A cloud 40 km away: the levels' render within 3 % of level 0's mean luminance, correlation >= 0.95,
        and its summary names the coarse levels it read; the same bytes for any thread count and from the .nvdb;
        --no-lod and a file without levels read none."""
        lod = self.bake(example("cumulus_humilis.json"), self.path("lod.vdb"), "--lod", "5")
        a, err = self.render(lod, self.path("lod.png"))
        m = re.search(r"levels? (\d+)(?:-(\d+))? of 5", err)
        self.assertIsNotNone(m, err)
        self.assertGreaterEqual(int(m.group(1)), 1, err)  # level 0 not read at all from 40 km
        b, err0 = self.render(lod, self.path("full.png"), "--no-lod")
        self.assertNotRegex(err0, r"levels? \d+")
        la, lb = self.luminance(a), self.luminance(b)
        self.assertGreater(lb.mean(), 0.005)  # the cloud is in the picture
        self.assertAlmostEqual(la.mean() / lb.mean(), 1.0, delta=0.03)
        self.assertGreaterEqual(np.corrcoef(la.ravel(), lb.ravel())[0, 1], 0.95)
        # The same bytes for 1 and 2 threads; the .nvdb's levels (read whole, their cloud box
        # from level 0: a NanoVDB file has no instance boxes) the same picture.
        one, _ = self.render(lod, self.path("one.png"), "--threads", "1")
        two, _ = self.render(lod, self.path("two.png"), "--threads", "2")
        self.assertTrue(filecmp.cmp(one, two, shallow=False))
        self.assertTrue(filecmp.cmp(one, a, shallow=False))
        nano = self.bake(example("cumulus_humilis.json"), self.path("lod.nvdb"), "--lod", "5")
        n, errn = self.render(nano, self.path("nano.png"))
        self.assertRegex(errn, r"levels? [1-9]", errn)
        ln = self.luminance(n)
        self.assertAlmostEqual(ln.mean() / la.mean(), 1.0, delta=0.01)
        self.assertGreaterEqual(np.corrcoef(ln.ravel(), la.ravel())[0, 1], 0.99)
        # A file without levels renders exactly as --no-lod renders the file with them.
        plain = self.bake(example("cumulus_humilis.json"), self.path("plain.vdb"))
        c, _ = self.render(plain, self.path("plain.png"))
        self.assertTrue(filecmp.cmp(b, c, shallow=False))

    def test_foreign_levels(self):
        """A foreign file whose density_level_1 is not at twice the voxel size: exit 3 naming it and --no-lod,
        no image; --no-lod renders it; a foreign file with well-formed levels uses them."""
        def write(path, level_voxel):
            g = vdb.FloatGrid()
            g.name = "density"
            g.gridClass = vdb.GridClass.FOG_VOLUME
            g.transform = vdb.createLinearTransform(voxelSize=10.0)
            g.fill((-40, -40, -40), (40, 40, 40), 1.0)
            c = vdb.FloatGrid()
            c.name = "density_level_1"
            c.gridClass = vdb.GridClass.FOG_VOLUME
            c.transform = vdb.createLinearTransform(voxelSize=level_voxel)
            c.fill((-20, -20, -20), (20, 20, 20), 1.0)
            vdb.write(path, grids=[g, c])
            return path
        far = ("--camera", "0,0,60000", "--look-at", "0,0,0", "--fov", "2", "--res", "64x64", "-q")
        bad = write(self.path("bad.vdb"), 10.0)
        out = self.path("bad.png")
        rc, _, err = run(ARGS.cloudrender, bad, "-o", out, *far)
        self.assertEqual(rc, 3, err)
        self.assertIn("density_level_1", err)
        self.assertIn("--no-lod", err)
        self.assertFalse(os.path.exists(out))
        rc, _, err = run(ARGS.cloudrender, bad, "-o", out, "--no-lod", *far)
        self.assertEqual(rc, 0, err)
        good = write(self.path("good.vdb"), 20.0)
        rc, _, err = run(ARGS.cloudrender, good, "-o", self.path("good.png"), *far[:-1])
        self.assertEqual(rc, 0, err)
        self.assertRegex(err, r"levels? [01](-1)? of 2")

    def test_bad_values(self):
        """--lod 0, 17, 40, -1, x: exit 2, the flag named, nothing written."""
        for value in ("0", "17", "40", "-1", "x"):
            out = self.path("bad.vdb")
            rc, _, err = run(ARGS.cloudbake, example("cumulus_humilis.json"), "-o", out, "--lod", value)
            self.assertEqual(rc, 2, (value, err))
            self.assertIn("--lod", err)
            self.assertEqual(os.listdir(self.tmp), [], value)


def main():
    global ARGS
    ARGS = ctest_unittest.parse(["cloudbake", "cloudrender", "examples"])
    return ctest_unittest.main(ARGS.tests)


if __name__ == "__main__":
    sys.exit(main())
