#!/usr/bin/python3
"""Tiled bakes with the real `cloudbake`: --tile I/N, plan, merge (docs/SCALING.md).

usage: tiles_test.py --cloudbake EXE --cloudrender EXE --examples DIR [Tiles.test_NAME ...]

The merged tiles must be the single bake's bytes for several N, with tiles that cut
through clouds; a set that is incomplete, mixes bakes, or holds a file that is not a
tile is refused (exit 2 or 3) naming the files and the missing tiles, and writes
nothing; bad --tile values are exit 2; an interrupted tile leaves no file, and baking
only the missing tiles completes the set. The same on a real Slurm cluster:
tests/bake/slurm_tiles_test.py.
"""
import filecmp
import glob
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import unittest

import pyopenvdb as vdb

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None


def run(*args, **kw):
    p = subprocess.run([ARGS.cloudbake, *map(str, args)], capture_output=True, text=True, timeout=300, **kw)
    return p.returncode, p.stdout, p.stderr


def example(name):
    return os.path.join(ARGS.examples, name)


def meta(path):
    grid = vdb.readAllGridMetadata(path)[0]
    return grid.metadata


def side(text):
    return {"-inf": -float("inf"), "+inf": float("inf")}.get(text, None) if text in ("-inf", "+inf") else int(text)


class Tiles(unittest.TestCase):
    def setUp(self):
        self._tmp = tempfile.TemporaryDirectory()
        self.tmp = self._tmp.name

    def tearDown(self):
        self._tmp.cleanup()

    def path(self, name):
        return os.path.join(self.tmp, name)

    def bake(self, src, out, *flags):
        rc, _, err = run(src, "-o", out, "-q", *flags)
        self.assertEqual(rc, 0, err)
        return out

    def bake_tiles(self, src, n, *flags, prefix="t"):
        paths = []
        for i in range(1, n + 1):
            paths.append(self.bake(src, self.path(f"{prefix}_{i}.vdb"), "--tile", f"{i}/{n}", *flags))
        return paths

    def test_merge_equals_single_bake(self):
        """merge(tiles) has the single bake's bytes, for N = 1, 2, 3, 4, 8, a field and a template,
        plain, --half and --seed; every voxel in one tile; clouds cut."""
        cases = [("field_humilis.json", ()), ("cumulus_congestus.json", ()), ("field_humilis.json", ("--half",)),
                 ("field_mediocris.json", ("--seed", "3"))]
        cut_clouds = 0
        for name, flags in cases:
            whole = self.bake(example(name), self.path("whole.vdb"), *flags)
            whole_active = vdb.read(whole, "density").activeVoxelCount()
            for n in (1, 2, 3, 4, 8):
                with self.subTest(example=name, flags=flags, tiles=n):
                    for f in glob.glob(self.path("t_*.vdb")):
                        os.remove(f)
                    tiles = self.bake_tiles(example(name), n, *flags)
                    merged = self.path("merged.vdb")
                    rc, _, err = run("merge", *tiles, "-o", merged, "-q")
                    self.assertEqual(rc, 0, err)
                    self.assertTrue(filecmp.cmp(whole, merged, shallow=False), f"{name} {flags} N={n}: merged != single bake")
                    # Disjoint tiles: their active voxels add up to the whole's, and each tile's
                    # active box lies inside its own x/z box.
                    total = 0
                    for t in tiles:
                        g = vdb.read(t, "density")
                        total += g.activeVoxelCount()
                        m = g.metadata
                        self.assertEqual((m["cloudbake_tile_count"], m["cloudbake_scene_hash"]),
                                         (n, meta(tiles[0])["cloudbake_scene_hash"]))
                        xlo, xhi, zlo, zhi = [side(s) for s in m["cloudbake_tile_box"].split()]
                        if g.activeVoxelCount():
                            lo, hi = g.evalActiveVoxelBoundingBox()
                            self.assertTrue(xlo <= lo[0] and hi[0] < xhi and zlo <= lo[2] and hi[2] < zhi, (t, lo, hi, m["cloudbake_tile_box"]))
                        # A cloud cut by this tile's box: its instance box straddles a side.
                        vs = m["cloudbake_voxel_size"]
                        for box in m.get("cloudbake_instance_boxes", "").split(";"):
                            b = [float(v) / vs for v in box.split()]
                            if any(b[a] < cut < b[a + 3] for a, cut in ((0, xlo), (0, xhi), (2, zlo), (2, zhi)) if abs(cut) != float("inf")):
                                cut_clouds += 1
                    self.assertEqual(total, whole_active)
                    for key in ("cloudbake_tile_index", "cloudbake_scene_hash", "cloudbake_tile_box"):
                        self.assertNotIn(key, meta(merged))
        self.assertGreater(cut_clouds, 0, "no tile boundary cut through a cloud")

    def test_threads_and_order(self):
        """A tile is the same bytes for any --threads; merge takes the tiles in any order."""
        src = example("field_humilis.json")
        a = self.bake(src, self.path("a.vdb"), "--tile", "2/3", "--threads", "1")
        b = self.bake(src, self.path("b.vdb"), "--tile", "2/3", "--threads", "2")
        self.assertTrue(filecmp.cmp(a, b, shallow=False))
        tiles = self.bake_tiles(src, 3)
        whole = self.bake(src, self.path("whole.vdb"))
        rc, _, err = run("merge", tiles[2], tiles[0], tiles[1], "-o", self.path("m.vdb"), "-q")
        self.assertEqual(rc, 0, err)
        self.assertTrue(filecmp.cmp(whole, self.path("m.vdb"), shallow=False))

    def test_refused_sets(self):
        """Incomplete, foreign, other-seed, duplicated and non-tile sets: refused with a message, nothing written."""
        src = example("field_humilis.json")
        tiles = self.bake_tiles(src, 4)
        other = self.bake(example("field_mediocris.json"), self.path("other.vdb"), "--tile", "3/4")
        seeded = self.bake(src, self.path("seeded.vdb"), "--tile", "3/4", "--seed", "9")
        eight = self.bake(src, self.path("eight.vdb"), "--tile", "3/8")
        whole = self.bake(src, self.path("whole.vdb"))
        out = self.path("merged.vdb")
        with open(out, "wb") as f:
            f.write(b"previous")
        cases = [
            ("missing two", [tiles[0], tiles[3]], 2, r"incomplete set: 2 of 4 tiles given, missing tiles 2/4, 3/4; .*--array=2,3"),
            ("missing one", tiles[:3], 2, r"missing tile 4/4"),
            ("another scene", [tiles[0], tiles[1], other, tiles[3]], 2, r"other\.vdb \(tile 3/4\) .*another scene"),
            ("another seed", [tiles[0], tiles[1], seeded, tiles[3]], 2, r"seeded\.vdb \(tile 3/4\) .*another seed \(9"),
            ("another count", [tiles[0], tiles[1], eight, tiles[3]], 2, r"eight\.vdb \(tile 3/8\).* than|different layouts|another"),
            ("twice", [tiles[0], tiles[1], tiles[2], tiles[3], tiles[1]], 2, r"t_2\.vdb: given twice"),
            ("not a tile", [tiles[0], whole], 3, r"whole\.vdb: not a tile of a cloudbake bake \(no cloudbake_tile_index metadata\)"),
            ("missing file", [tiles[0], self.path("nope.vdb")], 3, r"nope\.vdb: cannot open"),
        ]
        for what, files, code, pattern in cases:
            with self.subTest(what):
                rc, _, err = run("merge", *files, "-o", out)
                self.assertEqual(rc, code, err)
                self.assertRegex(err, r"^cloudbake: ")
                self.assertRegex(err, pattern)
                with open(out, "rb") as f:
                    self.assertEqual(f.read(), b"previous", "a refused merge touched the output")
        self.assertEqual(sorted(os.listdir(self.tmp)), sorted(["merged.vdb", "other.vdb", "seeded.vdb", "eight.vdb", "whole.vdb"] +
                                                             [os.path.basename(t) for t in tiles]))

    def test_bad_tile_values(self):
        """--tile 0/N, I>N, N=0, garbage: exit 2 naming the flag and what it expects; nothing written."""
        out = self.path("x.vdb")
        for value in ("0/4", "5/4", "1/0", "abc", "3", "1/2/3", "-1/4", "1.5/4", "", "1/100001", " 1/4"):
            with self.subTest(value=value):
                rc, _, err = run(example("cumulus_humilis.json"), "--tile", value, "-o", out)
                self.assertEqual(rc, 2, err)
                self.assertRegex(err, r"^cloudbake: --tile .*expected I/N|^cloudbake: .*--tile")
                self.assertFalse(os.path.exists(out))
        for flags, pattern in [(("--tile", "1/2", "-o", self.path("x.nvdb")), r"tiles are written as \.vdb"),
                               (("--tile", "1/2", "--variations", "2", "-o", out), r"--variations"),
                               (("--tile", "1/100000", "-o", out), r"too small for 100000 tiles")]:
            with self.subTest(flags=flags):
                rc, _, err = run(example("cumulus_humilis.json"), *flags)
                self.assertEqual(rc, 2, err)
                self.assertRegex(err, pattern)
        self.assertEqual(os.listdir(self.tmp), [])

    def test_plan(self):
        """plan: a row per tile whose estimates add up to the whole bake's; the sbatch script; --missing."""
        src = example("field_humilis.json")
        rc, out, err = run("plan", src, "--tiles", "4", "-o", self.path("sky.vdb"), "--sbatch", self.path("sky.sbatch"),
                           "--throttle", "2", "--cpus-per-task", "1")
        self.assertEqual(rc, 0, err)
        rows = re.findall(r"^\s+(\d+)\s+x \[\S+, \S+\) z \[\S+, \S+\)\s+([0-9.]+) ?([kMG]?)\s", out, re.M)
        self.assertEqual([r[0] for r in rows], ["1", "2", "3", "4"], out)
        unit = {"": 1, "k": 1e3, "M": 1e6, "G": 1e9}
        tiles_sum = sum(float(v) * unit[u] for _, v, u in rows)
        whole = re.search(r"^\s+whole\s+one machine, no tiles\s+([0-9.]+) ?([kMG]?)\s", out, re.M)
        self.assertIsNotNone(whole, out)
        self.assertAlmostEqual(tiles_sum / (float(whole.group(1)) * unit[whole.group(2)]), 1.0, delta=0.02)
        self.assertRegex(out, r"node-hours: [0-9.]+")
        with open(self.path("sky.sbatch")) as f:
            script = f.read()
        self.assertRegex(script, r"(?m)^#SBATCH --array=1-4%2$")
        self.assertRegex(script, r"(?m)^#SBATCH --cpus-per-task=1$")
        self.assertRegex(script, r"(?m)^#SBATCH --mem=\d+M$")
        self.assertRegex(script, r"(?m)^#SBATCH --time=\d+-\d\d:\d\d:\d\d$")
        self.assertIn('--tile "$i/4"', script)
        # Bake tiles 1 and 4 only; --missing writes an array of the other two.
        for i in (1, 4):
            self.bake(src, self.path(f"sky_tile_{i:04d}.vdb"), "--tile", f"{i}/4")
        rc, out, err = run("plan", src, "--tiles", "4", "-o", self.path("sky.vdb"), "--sbatch", self.path("sky.sbatch"), "--missing")
        self.assertEqual(rc, 0, err)
        with open(self.path("sky.sbatch")) as f:
            self.assertRegex(f.read(), r"(?m)^#SBATCH --array=2-3$")
        # The script runs without Slurm too, as one task: SLURM_ARRAY_TASK_ID given by hand.
        for i in (2, 3):
            p = subprocess.run(["bash", self.path("sky.sbatch")], env={**os.environ, "SLURM_ARRAY_TASK_ID": str(i)},
                               capture_output=True, text=True, timeout=300)
            self.assertEqual(p.returncode, 0, p.stderr)
        rc, _, err = run("merge", *sorted(glob.glob(self.path("sky_tile_*.vdb"))), "-o", self.path("sky.vdb"), "-q")
        self.assertEqual(rc, 0, err)
        self.assertTrue(filecmp.cmp(self.bake(src, self.path("whole.vdb")), self.path("sky.vdb"), shallow=False))
        # --tile-size: as many tiles as make them about that wide (12 km x 12 km at 3 km: 4 x 5 or so).
        rc, out, err = run("plan", src, "--tile-size", "3000", "-o", self.path("sky.vdb"), "--sbatch", self.path("size.sbatch"))
        self.assertEqual(rc, 0, err)
        n = int(re.search(r"--tile-size 3000 m over [0-9.]+ x [0-9.]+ m: (\d+) tiles \(bake them with --tile I/(\d+)\)", out).group(1))
        self.assertTrue(16 <= n <= 25, out)
        with open(self.path("size.sbatch")) as f:
            self.assertIn(f"#SBATCH --array=1-{n}\n", f.read())
        for flags, pattern in [(("--tiles", "0"), r"--tiles 0: expected 1 to"), (("--tiles", "2", "--sbatch", "x.sh"), r"give -o"),
                               ((), r"give --tiles N or --tile-size"), (("--tiles", "2", "--tile-size", "100"), r"give one of them"),
                               (("--tiles", "2", "--missing"), r"--missing: only with --sbatch")]:
            with self.subTest(flags=flags):
                rc, _, err = run("plan", src, *flags)
                self.assertEqual(rc, 2, err)
                self.assertRegex(err, pattern)

    def test_render_tiles_unmerged(self):
        """cloudrender TILE...: the merged grid's image, byte for byte (ontogenetic and physical);
        overlapping files and different voxel sizes refused (exit 3) naming both files."""
        src = example("field_humilis.json")
        tiles = self.bake_tiles(src, 5)
        merged = self.path("merged.vdb")
        rc, _, err = run("merge", *tiles, "-o", merged, "-q")
        self.assertEqual(rc, 0, err)
        for flags in ((), ("--lighting", "physical"), ("--camera", "0,26000,0", "--look-at", "0,0,0", "--up", "0,0,-1")):
            with self.subTest(flags=flags):
                images = []
                for inputs, name in ((tiles, "tiles.png"), ([merged], "merged.png")):
                    p = subprocess.run([ARGS.cloudrender, *inputs, "--scene", src, "--res", "180x120", "-o", self.path(name), "-q", *flags],
                                       capture_output=True, text=True, timeout=300)
                    self.assertEqual(p.returncode, 0, p.stderr)
                    images.append(self.path(name))
                self.assertTrue(filecmp.cmp(*images, shallow=False))
        coarse = self.bake(src, self.path("coarse.vdb"), "--tile", "2/5", "--voxel-size", "25")
        for inputs, pattern in (([tiles[0], tiles[1], tiles[0]], r"t_1\.vdb and \S*t_1\.vdb overlap at index \[-?\d+, -?\d+, -?\d+\] \(two leaves\)"),
                                ([tiles[0], coarse], r"coarse\.vdb: its grid's transform differs from .*t_1\.vdb")):
            with self.subTest(inputs=[os.path.basename(i) for i in inputs]):
                p = subprocess.run([ARGS.cloudrender, *inputs, "-o", self.path("bad.png")], capture_output=True, text=True, timeout=300)
                self.assertEqual(p.returncode, 3, p.stderr)
                self.assertRegex(p.stderr, r"^cloudrender: \S*" + pattern)
                self.assertFalse(os.path.exists(self.path("bad.png")))

    def test_interrupted_tile_leaves_no_file(self):
        """SIGTERM during a tile's bake: exit 143, no tile file, no temporary file; baking it again completes the set."""
        src = example("cumulus_congestus.json")
        flags = ("--voxel-size", "4")
        out = self.path("t_2.vdb")
        p = subprocess.Popen([ARGS.cloudbake, src, "--tile", "2/2", "-o", out, "-q", "--threads", "1", *flags],
                             stderr=subprocess.PIPE, text=True)
        # During the bake, not the start-up (loading libopenvdb takes a few hundred ms of a
        # loaded machine, before the handlers exist): once it has used 0.2 s of CPU.
        deadline = time.monotonic() + 60
        while p.poll() is None and time.monotonic() < deadline:
            try:
                with open(f"/proc/{p.pid}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                if (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK") >= 0.2:
                    break
            except OSError:
                break
            time.sleep(0.01)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=120)
        if p.returncode == 0:
            self.skipTest("the tile finished before the signal (a fast machine)")
        self.assertEqual(p.returncode, 143, err)
        self.assertEqual(os.listdir(self.tmp), [], "an interrupted tile left a file")
        first = self.bake(src, self.path("t_1.vdb"), "--tile", "1/2", *flags)
        rc, _, err = run("merge", first, "-o", self.path("m.vdb"))
        self.assertEqual(rc, 2)
        self.assertRegex(err, r"missing tile 2/2")
        self.bake(src, out, "--tile", "2/2", *flags)
        rc, _, err = run("merge", first, out, "-o", self.path("m.vdb"), "-q")
        self.assertEqual(rc, 0, err)
        self.assertTrue(filecmp.cmp(self.bake(src, self.path("whole.vdb"), *flags), self.path("m.vdb"), shallow=False))


def main():
    global ARGS
    ARGS = ctest_unittest.parse(["cloudbake", "cloudrender", "examples"])
    return ctest_unittest.main(ARGS.tests)


if __name__ == "__main__":
    sys.exit(main())
