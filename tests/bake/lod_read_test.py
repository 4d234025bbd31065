#!/usr/bin/python3
"""cloudrender reads a file's levels of detail for the view (docs/FORMATS.md, levels of detail).

usage: lod_read_test.py --cloudbake EXE --cloudrender EXE --examples DIR [LodRead.test_NAME ...]

Each level's leaves are decoded only where the view samples that level; the summary line
counts them ("decoded D of N leaves, D0 of level 0's N0"). From far away no leaf of level 0
is decoded and the picture still matches level 0's (--no-lod); a view from inside the field
decodes level 0 near the camera only, and keeps only those of its leaves in the tree (the
sun pass's level gives the cloud boxes and skips the empty space); the tiles of a bake rendered directly with their
levels give the merged file's bytes, as do tiles large enough for the join to give their
leaves' memory back as it copies them.
"""
import filecmp
import os
import re
import subprocess
import sys
import tempfile
import unittest

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None
DECODED = re.compile(r"decoded (\S+) of (\S+) leaves, (\S+) of level 0's (\S+);")
KEPT = re.compile(r"level 0 kept (\S+), walked in (\d+) of (\d+) files;")


def run(exe, *args):
    p = subprocess.run([exe, *map(str, args)], capture_output=True, text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


def count(text):
    """'1234' or '12.3 k' as a number (the summary's formatCount)."""
    return int(text) if text.isdigit() else None


def luminance(path):
    import OpenImageIO as oiio
    a = oiio.ImageBuf(path).get_pixels(oiio.FLOAT)
    return 0.2126 * a[..., 0] + 0.7152 * a[..., 1] + 0.0722 * a[..., 2]


class LodRead(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls._tmp = tempfile.TemporaryDirectory()
        cls.tmp = cls._tmp.name
        cls.field = os.path.join(cls.tmp, "field.vdb")
        rc, _, err = run(ARGS.cloudbake, os.path.join(ARGS.examples, "field_humilis.json"), "--lod", "4", "-o", cls.field, "-q")
        assert rc == 0, err

    @classmethod
    def tearDownClass(cls):
        cls._tmp.cleanup()

    def path(self, name):
        return os.path.join(self.tmp, name)

    def render(self, inputs, out, view, *flags):
        rc, _, err = run(ARGS.cloudrender, *inputs, "-o", out, *view, "--res", "240x150", *flags)
        self.assertEqual(rc, 0, err)
        return out, err

    def bake_tiles(self, prefix, count, *flags):
        """The field baked as `count` tiles with `flags`, and the tiles merged: (tile paths, merged path)."""
        src = os.path.join(ARGS.examples, "field_humilis.json")
        tiles = []
        for i in range(1, count + 1):
            t = self.path(f"{prefix}_{i}.vdb")
            rc, _, err = run(ARGS.cloudbake, src, *flags, "--tile", f"{i}/{count}", "-o", t, "-q")
            self.assertEqual(rc, 0, err)
            tiles.append(t)
        merged = self.path(f"{prefix}_merged.vdb")
        rc, _, err = run(ARGS.cloudbake, "merge", *tiles, "-o", merged, "-q")
        self.assertEqual(rc, 0, err)
        return tiles, merged

    def decoded(self, err):
        m = DECODED.search(err)
        self.assertIsNotNone(m, err)
        d, n, d0, n0 = (count(g) for g in m.groups())
        self.assertTrue(None not in (d, n, d0, n0), err)  # a small file: plain counts
        return d, n, d0, n0

    def assertSamePicture(self, a, b):
        la, lb = luminance(a), luminance(b)
        self.assertGreater(lb.mean(), 0.01)
        self.assertAlmostEqual(la.mean() / lb.mean(), 1.0, delta=0.03)
        self.assertGreaterEqual(np.corrcoef(la.ravel(), lb.ravel())[0, 1], 0.95)

    def kept(self, err):
        """(level 0's leaves kept, files whose level 0 was walked, files) from the summary line."""
        m = KEPT.search(err)
        self.assertIsNotNone(m, err)
        return count(m.group(1)), int(m.group(2)), int(m.group(3))

    def test_far_view_decodes_no_level0_leaf(self):
        """40 km away: no leaf of level 0 decoded, none even walked (level 1, the sun pass's, gives the cloud boxes), the picture level 0's."""
        view = ["--camera", "0,1500,40000", "--look-at", "0,800,0", "--fov", "12"]
        a, err = self.render([self.field], self.path("far.png"), view)
        d, n, d0, n0 = self.decoded(err)
        self.assertEqual(d0, 0, err)
        self.assertEqual(self.kept(err), (0, 0, 1), err)
        self.assertGreater(n, 500, err)
        self.assertLess(d, n, err)
        b, err0 = self.render([self.field], self.path("far0.png"), view, "--no-lod")
        self.assertNotRegex(err0, "decoded")
        self.assertSamePicture(a, b)
        # The same bytes for 1 and 2 threads.
        one, _ = self.render([self.field], self.path("one.png"), view, "--threads", "1")
        self.assertTrue(filecmp.cmp(one, a, shallow=False))
        # A shadow lattice of 4 voxels: the sun pass on level 2, the picture still level 0's.
        c, errc = self.render([self.field], self.path("far4.png"), view, "--shadow-step", "4")
        self.assertEqual(self.decoded(errc)[2], 0, errc)
        c0, _ = self.render([self.field], self.path("far40.png"), view, "--shadow-step", "4", "--no-lod")
        self.assertSamePicture(c, c0)

    def test_near_and_far_decodes_level0_only_near(self):
        """From inside the field, looking across it: level 0 decoded near the camera, not over the whole field."""
        view = ["--camera", "0,900,6000", "--look-at", "0,700,-20000", "--fov", "50"]
        a, err = self.render([self.field], self.path("near.png"), view)
        d, n, d0, n0 = self.decoded(err)
        self.assertGreater(d0, 0, err)
        self.assertLess(d0, n0 // 2, err)
        self.assertRegex(err, r"levels 0-\d of 4")
        b, _ = self.render([self.field], self.path("near0.png"), view, "--no-lod")
        self.assertSamePicture(a, b)
        # Finer levels asked for (--lod-bias -1: level 0 twice as far): more of level 0 decoded.
        c, errc = self.render([self.field], self.path("finer.png"), view, "--lod-bias", "-1")
        self.assertGreater(self.decoded(errc)[2], d0, errc)

    def test_level0_kept_only_where_sampled(self):
        """Levels finer than the sun pass's keep only the leaves the view samples: from inside the field, level 0's kept leaves are its decoded ones, a fraction of the file's; the tiles far from the camera not walked; the picture level 0's."""
        view = ["--camera", "0,900,6000", "--look-at", "0,700,-20000", "--fov", "50"]
        tiles, _ = self.bake_tiles("k", 3, "--lod", "4")
        a, err = self.render(tiles, self.path("kept.png"), view)
        d, n, d0, n0 = self.decoded(err)
        kept, walked, files = self.kept(err)
        self.assertEqual(kept, d0, err)
        self.assertGreater(kept, 0, err)
        self.assertLess(kept, n0, err)
        self.assertEqual(files, 3, err)
        self.assertLess(walked, 3, err)
        b, _ = self.render(tiles, self.path("kept0.png"), view, "--no-lod")
        self.assertSamePicture(a, b)
        # The sun pass on level 2 (--shadow-step 4): levels 0 and 1 partial, the picture the same.
        c, errc = self.render(tiles, self.path("kept4.png"), view, "--shadow-step", "4")
        self.assertEqual(self.kept(errc)[0], self.decoded(errc)[2], errc)
        c0, _ = self.render(tiles, self.path("kept40.png"), view, "--shadow-step", "4", "--no-lod")
        self.assertSamePicture(c, c0)
        # The sun pass on level 0 (--shadow-step 1): level 0 whole, no level partial.
        _, err1 = self.render(tiles, self.path("kept1.png"), view, "--shadow-step", "1")
        self.assertNotRegex(err1, KEPT, err1)
        self.assertLess(kept, self.decoded(err1)[3] // 2, err + err1)  # of all the files' level 0

    def test_cloud_boxes_are_the_instances_at_every_skip_level(self):
        """The cloud boxes from a coarse level's leaves (the view read) are the field's clouds, as level 0's: no coarse leaf left a cloud of its own, no neighbours joined; a .nvdb (no instance boxes) takes them from level 0."""
        view = ["--camera", "0,900,6000", "--look-at", "0,700,-20000", "--fov", "50"]
        nano = self.path("field.nvdb")
        rc, _, err = run(ARGS.cloudbake, os.path.join(ARGS.examples, "field_humilis.json"), "--lod", "4", "-o", nano, "-q")
        self.assertEqual(rc, 0, err)
        clouds = re.compile(r"for (\d+) clouds")
        for f in (self.field, nano):
            for step in ("2", "4"):
                _, err = self.render([f], self.path("c.png"), view, "--shadow-step", step)
                _, err0 = self.render([f], self.path("c0.png"), view, "--shadow-step", step, "--no-lod")
                n, n0 = clouds.search(err), clouds.search(err0)
                self.assertIsNotNone(n, err)
                self.assertIsNotNone(n0, err0)
                self.assertEqual(n.group(1), n0.group(1), f + " --shadow-step " + step + ": " + err + err0)

    def test_tiles_with_levels_equal_merged(self):
        """Three tiles rendered directly, with their levels (coarse leaves span the cuts), give the merged file's bytes."""
        tiles, merged = self.bake_tiles("t", 3, "--lod", "4")
        for name, view in (("far", ["--camera", "0,1500,40000", "--look-at", "0,800,0", "--fov", "12"]),
                           ("near", ["--camera", "0,900,6000", "--look-at", "0,700,-20000", "--fov", "50"])):
            a, erra = self.render(tiles, self.path(f"tiles_{name}.png"), view)
            b, errb = self.render([merged], self.path(f"merged_{name}.png"), view)
            self.assertRegex(erra, r"levels? \d", erra)
            self.assertEqual(self.decoded(erra)[2], self.decoded(errb)[2], erra + errb)
            self.assertTrue(filecmp.cmp(a, b, shallow=False), name + ": " + erra + errb)

    def test_tiles_whose_coarse_voxels_straddle_the_cuts(self):
        """Levels wider than the tiles' block (256 voxels against cuts every 128): a coarse voxel active in two tiles holds each one's share, summed as the merged file's."""
        tiles, merged = self.bake_tiles("s", 3, "--lod", "9")
        view = ["--camera", "0,1500,40000", "--look-at", "0,800,0", "--fov", "12", "--lod-bias", "7"]
        a, erra = self.render(tiles, self.path("s_tiles.png"), view)
        b, errb = self.render([merged], self.path("s_merged.png"), view)
        self.assertRegex(erra, r"level 8 of 9", erra)
        self.assertSamePicture(a, b)

    def test_foreign_levels_take_kappa_from_the_whole_grid(self):
        """A grid with levels but not cloudbake's (MultiResGrid's names, no metadata) and no kappa given: its kappa comes from level 0's densest line of sight, whatever the camera decodes."""
        try:
            import pyopenvdb as vdb
        except ImportError:
            self.skipTest("pyopenvdb is not installed")
        grids, _ = vdb.readAll(self.field)
        for g in grids:
            for key in [k for k in g.metadata.keys() if k.startswith("cloudbake_")]:
                del g[key]
        foreign = self.path("foreign_levels.vdb")
        vdb.write(foreign, grids=grids)
        view = ["--camera", "0,1500,40000", "--look-at", "0,800,0", "--fov", "12"]
        kappa = re.compile(r"kappa \S+ \(from the grid[^)]*\)")
        _, err = self.render([foreign], self.path("foreign.png"), view)
        _, err0 = self.render([foreign], self.path("foreign0.png"), view, "--no-lod")
        self.assertRegex(err0, kappa)
        self.assertEqual(kappa.search(err).group(0), kappa.search(err0).group(0), err + err0)

    def test_large_tiles_joined_as_merged(self):
        """Tiles whose leaves take over 32 MiB each (joining gives their memory back as it copies them) render as the merged file."""
        tiles, merged = self.bake_tiles("big", 2, "--voxel-size", "6")
        view = ["--camera", "0,1500,40000", "--look-at", "0,800,0", "--fov", "12"]
        a, erra = self.render(tiles, self.path("big_tiles.png"), view)
        b, errb = self.render([merged], self.path("big_merged.png"), view)
        self.assertRegex(errb, r"\(\d+(\.\d+)? M voxels\)")  # millions: over 32 MiB of leaves a tile
        self.assertTrue(filecmp.cmp(a, b, shallow=False), erra + errb)


def main():
    global ARGS
    ARGS = ctest_unittest.parse(["cloudbake", "cloudrender", "examples"])
    return ctest_unittest.main(ARGS.tests)


if __name__ == "__main__":
    sys.exit(main())
