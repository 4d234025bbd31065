#!/usr/bin/python3
"""Integration tests of the real `cloudbake` executable on the examples.

usage: cli_test.py --cloudbake EXE --examples DIR --version X.Y.Z [BakeCli.test_NAME ...]

Each test runs the executable, reads the output back with pyopenvdb (and vdb_print), and
checks one group of the behaviours docs/FORMATS.md describes (the baked grid, errors, exit
codes); loops over examples, bad templates and flags are subtests. --version is the project's version (CMake passes PROJECT_VERSION).
Determinism across --threads, interruption, limits and output faults are tests/robustness/
(test_determinism.py, test_interrupt.py, test_limits.py, test_output_faults.py).
"""
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest
import hashlib

import pyopenvdb as vdb

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None  # set by main(): .cloudbake, .examples, .version
TEMPLATES = ["cumulus_humilis.json", "cumulus_mediocris.json", "cumulus_congestus.json"]
FIELDS = ["field_humilis.json", "field_mediocris.json", "field_congestus.json"]
SUMMARY = re.compile(r"^cloudbake: wrote (\S+): [0-9.]+ [kMG]? ?active voxels, [0-9.]+ [KMG]?i?B, [0-9.]+ m?s "
                     r"\(index bbox \d+x\d+x\d+, voxel [0-9.e+-]+ m[^)]*\)$", re.M)


def run(*args, **kw):
    p = subprocess.run([ARGS.cloudbake, *map(str, args)], capture_output=True, text=True, timeout=120, **kw)
    return p.returncode, p.stdout, p.stderr


def sha(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def example(name):
    return os.path.join(ARGS.examples, name)


def union_box(ellipsoids, grow=0.0, grow_radius=0.0):
    """World box of the ellipsoids; grow by position/radius variation factors (eq. 2.50-2.55)."""
    lo = [min(e["center"][k] - e["radii"][k] * (grow + 1 + grow_radius) for e in ellipsoids) for k in range(3)]
    hi = [max(e["center"][k] + e["radii"][k] * (grow + 1 + grow_radius) for e in ellipsoids) for k in range(3)]
    return lo, hi


def listing(folder):
    return sorted(os.listdir(folder))


BASE = {
    "cloudbake": 1, "name": "bad", "voxel_size": 20.0,
    "ellipsoids": [{"center": [0, 1200, 0], "radii": [500, 300, 400]}],
}

ERRORS = [
    # (what, file text, expected pointer/substring)
    ("syntax", '{"cloudbake": 1, "voxel_size": 20,', r"bad\.json:1:\d+: "),
    ("trailing comma", '{"cloudbake": 1, "voxel_size": 20, }', r"bad\.json:1:\d+: .*trailing comma"),
    ("byte-order mark", "\ufeff" + json.dumps(BASE), r"bad\.json:1:1: .*byte-order mark"),
    ("invalid utf-8", b'{"cloudbake": 1, "name": "\xff\xfe", "voxel_size": 20}', r"bad\.json:1:\d+: .*UTF-8"),
    ("duplicate key", '{"cloudbake": 1, "cloudbake": 1}', r"bad\.json:1:\d+: .*duplicate"),
    ("unknown key", json.dumps({**BASE, "voxelsize": 3}), r"bad\.json:1:\d+: /voxelsize: unknown field \"voxelsize\"; did you mean \"voxel_size\"\?"),
    ("wrong type", json.dumps({**BASE, "voxel_size": "big"}), r"bad\.json:1:\d+: /voxel_size: found the string \"big\", expected a number"),
    ("missing field", json.dumps({k: v for k, v in BASE.items() if k != "ellipsoids"}), r"bad\.json:1:1: /: missing required field \"ellipsoids\""),
    ("version", json.dumps({**BASE, "cloudbake": 7}), r"bad\.json:1:\d+: /cloudbake: found format version 7, expected 1"),
    ("number out of range", '{"cloudbake": 1, "voxel_size": 1e400}', r"bad\.json:1:\d+: .*1e400"),
    ("zero voxel", json.dumps({**BASE, "voxel_size": 0}), r"bad\.json:1:\d+: /voxel_size: found 0, expected a finite number > 0"),
    ("negative voxel", json.dumps({**BASE, "voxel_size": -2}), r"bad\.json:1:\d+: /voxel_size: found -2"),
    ("tiny voxel", json.dumps({**BASE, "voxel_size": 1e-300}), r"bad\.json:1:\d+: /voxel_size: found voxel size 1e-300, too small"),
    ("empty ellipsoids", json.dumps({**BASE, "ellipsoids": []}), r"bad\.json:1:\d+: /ellipsoids: found an empty array"),
    ("zero radius", json.dumps({**BASE, "ellipsoids": [{"center": [0, 0, 0], "radii": [1, 0, 1]}]}), r"/ellipsoids/0/radii/1: found 0, expected a radius > 0"),
    ("octaves", json.dumps({**BASE, "noise": {"octaves": 1000}}), r"/noise/octaves: found 1000, expected 0"),
    ("density scale", json.dumps({**BASE, "density_scale": 1e38}), r"/density_scale: found 1e\+?38"),
    ("not an object", "42", r"bad\.json:1:1: /: found"),
    ("empty file", "", r"bad\.json:1:1: "),
]


class BakeCli(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="cloudbake-cli-%s-" % self._testMethodName)
        self.addCleanup(shutil.rmtree, self.tmp, True)

    def path(self, *parts):
        return os.path.join(self.tmp, *parts)

    def read_grid(self, path):
        grids, _ = vdb.readAll(path)
        self.assertEqual(len(grids), 1, f"{path}: expected one grid")
        return grids[0]

    def assertInside(self, grid, lo, hi, what):
        vs = grid.transform.voxelSize()[0]
        bmin, bmax = grid.evalActiveVoxelBoundingBox()
        for k in range(3):
            self.assertTrue(bmin[k] * vs >= lo[k] - 1e-6 and bmax[k] * vs <= hi[k] + 1e-6,
                            f"{what}: active box {bmin}..{bmax} (x{vs}) not inside the ellipsoids' box {lo}..{hi}")

    def assertBaked(self, rc, se, what):
        self.assertEqual(rc, 0, f"{what}: stderr {se}")

    def test_conventions(self):
        for name in TEMPLATES:
            with self.subTest(template=name):
                path = example(name)
                text = open(path).read()
                tmpl = json.loads(text)
                out = self.path(name.replace(".json", ".vdb"))
                rc, so, se = run(path, "-o", out)
                self.assertBaked(rc, se, name)
                self.assertRegex(se, SUMMARY, "no summary line in stderr")
                g = self.read_grid(out)
                self.assertEqual(g.name, "density")
                self.assertEqual(g.gridClass, "fog volume")
                self.assertEqual(g.background, 0.0)
                vs = tmpl["voxel_size"]
                self.assertEqual(g.transform.voxelSize(), (vs, vs, vs))
                self.assertEqual(g.transform.indexToWorld((1, 2, 3)), (vs, 2 * vs, 3 * vs), "transform has an offset")
                n = g.activeVoxelCount()
                self.assertTrue(300_000 <= n <= 2_000_000, f"{n} active voxels, expected the example's ~0.5-1.5 M")
                lo, hi = g.evalMinMax()
                # Each ρ_i ≤ Σ 2^-k < 2 (Turbulence bound) and eq. 2.49 sums the containing ellipsoids.
                bound = 2.0 * tmpl.get("density_scale", 1.0) * len(tmpl["ellipsoids"])
                self.assertTrue(lo > 0.0 and hi < bound, f"values {lo}..{hi} outside (0, {bound})")
                m = g.metadata
                self.assertEqual(m["cloudbake_source"], text, "cloudbake_source is not the template text")
                self.assertEqual(m["cloudbake_source_kind"], "template")
                self.assertEqual(m["cloudbake_name"], tmpl["name"])
                self.assertEqual(m["cloudbake_up_axis"], "y")
                self.assertEqual(m["cloudbake_voxel_size"], vs)
                self.assertEqual(m["cloudbake_seed"], tmpl["variation"]["seed"])
                self.assertEqual(m["cloudbake_noise_seed"], tmpl["noise"]["seed"])
                self.assertEqual(m["cloudbake_version"], ARGS.version, "version metadata is not the project's version")
                self.assertIn("blosc", m.get("file_compression", ""), "not Blosc-compressed")
                # Varied ellipsoids move by ≤ 0.5·r and grow by ≤ 0.1·r: the active box stays inside.
                var = tmpl["variation"]
                self.assertInside(g, *union_box(tmpl["ellipsoids"], var["position"], var["radius"]), name)
                # Without variation the active box lies inside the union of the ellipsoids' own boxes.
                plain = dict(tmpl)
                del plain["variation"]
                plain_path = self.path("plain_" + name)
                json.dump(plain, open(plain_path, "w"))
                rc, _, se = run(plain_path, "-o", out, "--quiet")
                self.assertEqual((rc, se), (0, ""), "without variation: exit status, and --quiet must print nothing")
                gp = self.read_grid(out)
                self.assertEqual(gp.metadata["cloudbake_seed"], -1, "no variation: seed metadata should be -1")
                self.assertInside(gp, *union_box(tmpl["ellipsoids"]), "plain " + name)
                # vdb_print sees the same grid.
                p = subprocess.run(["vdb_print", "-l", out], capture_output=True, text=True)
                self.assertEqual(p.returncode, 0, f"vdb_print: {p.stderr}")
                self.assertIn("Name: density", p.stdout)
                self.assertIn("class: fog volume", p.stdout)

    def test_variations(self):
        out = self.path("cloud.vdb")
        rc, _, se = run(example("cumulus_humilis.json"), "-o", out, "--variations", 3, "--voxel-size", 16)
        self.assertBaked(rc, se, "--variations 3")
        names = listing(self.tmp)
        self.assertEqual(names, ["cloud_0001.vdb", "cloud_0002.vdb", "cloud_0003.vdb"])
        self.assertEqual(len(SUMMARY.findall(se)), 3, f"expected three summary lines: {se}")
        seeds = [self.read_grid(self.path(n)).metadata["cloudbake_seed"] for n in names]
        self.assertEqual(seeds, [1, 2, 3], "seeds: expected base (variation.seed 1) + i - 1")
        self.assertEqual(len({sha(self.path(n)) for n in names}), 3, "variations are identical")
        # Variation 2 is the bake with --seed 2.
        single = self.path("single.vdb")
        rc, _, se = run(example("cumulus_humilis.json"), "-o", single, "--seed", 2, "--voxel-size", 16, "-q")
        self.assertBaked(rc, se, "--seed 2")
        self.assertEqual(sha(single), sha(self.path("cloud_0002.vdb")), "--seed 2 differs from variation 2")
        # --seed sets the base.
        rc, _, se = run(example("cumulus_humilis.json"), "-o", self.path("s.vdb"), "--seed", 2, "--variations", 2,
                        "--voxel-size", 16, "-q")
        self.assertBaked(rc, se, "--seed 2 --variations 2")
        self.assertEqual(sha(self.path("s_0001.vdb")), sha(single), "--seed 2 --variations: first is not seed 2")

    def test_half(self):
        full, half = self.path("full.vdb"), self.path("half.vdb")
        rc, _, se = run(example("cumulus_congestus.json"), "-o", full, "-q")
        self.assertBaked(rc, se, "full bake")
        rc, _, se = run(example("cumulus_congestus.json"), "-o", half, "--half")
        self.assertBaked(rc, se, "--half")
        self.assertIn("half", se)
        self.assertLess(os.path.getsize(half), 0.8 * os.path.getsize(full), "half file is not smaller")
        gf, gh = self.read_grid(full), self.read_grid(half)
        self.assertIs(gh.metadata.get("is_saved_as_half_float"), True, "half flag not stored")
        self.assertEqual(gh.activeVoxelCount(), gf.activeVoxelCount(), "half changed the active voxels")
        import numpy as np
        bmin, bmax = gf.evalActiveVoxelBoundingBox()
        shape = tuple(bmax[k] - bmin[k] + 1 for k in range(3))
        a, b = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
        gf.copyToArray(a, ijk=bmin)
        gh.copyToArray(b, ijk=bmin)
        err = np.max(np.abs(a - b) / np.maximum(a, 1e-3))
        self.assertLess(err, 1e-3, "half values differ (relative; half precision is 4.9e-4)")

    def test_nvdb(self):
        vdbout, nout, hout = (self.path(n) for n in ("c.vdb", "c.nvdb", "h.nvdb"))
        rc, _, se = run(example("cumulus_humilis.json"), "-o", vdbout, "-q")
        self.assertBaked(rc, se, "vdb bake")
        rc, _, se = run(example("cumulus_humilis.json"), "-o", nout)
        self.assertBaked(rc, se, ".nvdb")
        self.assertIn("NanoVDB", se)
        data = open(nout, "rb").read()
        # NanoVDB file: magic "NanoVDB0" (little-endian uint64), then version, grid count, codec.
        self.assertEqual(data[:8], b"NanoVDB0", "no NanoVDB magic")
        self.assertIn(b"density", data[:4096], "grid name 'density' not in the NanoVDB header")
        self.assertEqual(int.from_bytes(data[12:14], "little"), 1, "grid count")
        # The first grid's data begins with its own magic; the voxel count sits in its metadata.
        self.assertGreaterEqual(data.count(b"NanoVDB0"), 2, "no grid after the file header")
        rc, _, se = run(example("cumulus_humilis.json"), "-o", hout, "--half")
        self.assertBaked(rc, se, "--half .nvdb")
        self.assertLess(os.path.getsize(hout), os.path.getsize(nout), "--half nvdb not smaller")
        h2 = self.path("c2.nvdb")
        rc, _, se = run(example("cumulus_humilis.json"), "-o", h2, "--threads", 1, "-q")
        self.assertBaked(rc, se, ".nvdb --threads 1")
        self.assertEqual(sha(h2), sha(nout), ".nvdb differs across thread counts")

    def test_errors(self):
        outdir = self.path("out")
        os.mkdir(outdir)
        target = os.path.join(outdir, "cloud.vdb")
        for what, text, pattern in ERRORS:
            with self.subTest(template=what):
                path = self.path("bad.json")
                with open(path, "wb") as f:
                    f.write(text if isinstance(text, bytes) else text.encode("utf-8"))
                rc, so, se = run(path, "-o", target)
                self.assertEqual(rc, 2, f"stderr: {se}")
                self.assertTrue(se.startswith("cloudbake: "), f"message does not start with the program: {se!r}")
                self.assertRegex(se, pattern)
                self.assertEqual(listing(outdir), [], "files left behind")
        # An existing target stays intact when the template is refused.
        with self.subTest("existing target kept"):
            with open(target, "wb") as f:
                f.write(b"previous")
            rc, _, _ = run(self.path("bad.json"), "-o", target)
            self.assertEqual(rc, 2)
            self.assertEqual(open(target, "rb").read(), b"previous", "target changed")
            self.assertEqual(listing(outdir), ["cloud.vdb"])
            os.unlink(target)
        # Flags and input files.
        for args, code, pattern in [
            (["--voxel-size", "0"], 2, r"--voxel-size: found 0"),
            (["--voxel-size", "nan"], 2, r"--voxel-size"),
            (["--threads", "-1"], 2, r"--threads"),
            (["--bogus"], 2, r"bogus"),
        ]:
            with self.subTest(flags=" ".join(args)):
                rc, _, se = run(example("cumulus_humilis.json"), "-o", target, *args)
                self.assertEqual(rc, code, f"stderr: {se}")
                self.assertRegex(se, pattern)
        with self.subTest("missing input"):
            rc, _, se = run(self.path("missing.json"), "-o", target)
            self.assertEqual(rc, 3, f"stderr: {se}")
            self.assertIn("missing.json", se)
        with self.subTest("bad extension"):
            rc, _, se = run(example("cumulus_humilis.json"), "-o", os.path.join(outdir, "cloud.png"))
            self.assertEqual(rc, 2, f"stderr: {se}")
            self.assertIn(".vdb or .nvdb", se)
        self.assertEqual(listing(outdir), [], "files left behind")
        with self.subTest("--help"):
            rc, so, _ = run("--help")
            self.assertEqual(rc, 0)
            self.assertIn("--voxel-size", so)
            self.assertIn("--variations", so)
        with self.subTest("--version"):
            rc, so, se = run("--version")
            self.assertEqual(rc, 0)
            self.assertEqual(so, "cloudbake %s\n" % ARGS.version, "--version is not the project's version")
            self.assertEqual(se, "")

    def test_scene(self):
        for name in FIELDS:
            with self.subTest(scene=name):
                scene = json.load(open(example(name)))
                out = self.path(name.replace(".json", ".vdb"))
                rc, _, se = run(example(name), "-o", out)
                self.assertBaked(rc, se, name)
                self.assertRegex(se, SUMMARY)
                g = self.read_grid(out)
                m = g.metadata
                self.assertEqual(m["cloudbake_source_kind"], "scene")
                self.assertEqual(m["cloudbake_source"], open(example(name)).read())
                self.assertEqual(g.transform.voxelSize()[0], scene["voxel_size"])
                self.assertGreater(g.activeVoxelCount(), 100_000)
                # Inside the field's area, grown by the largest scaled, rotated, varied template extent.
                f = scene["fields"][0]
                tmpl = json.load(open(example(f["template"])))
                reach = max(max(abs(e["center"][0]), abs(e["center"][2])) + 1.6 * max(e["radii"])
                            for e in tmpl["ellipsoids"])
                reach *= f["scale"][1] * 1.5  # position variation of the centre (0.5 r) included above; rotation: √2 < 1.5
                top = max(e["center"][1] + 1.6 * e["radii"][1] for e in tmpl["ellipsoids"]) * f["scale"][1]
                lo = [f["area"]["min"][0] - reach, 0.0, f["area"]["min"][1] - reach]
                hi = [f["area"]["max"][0] + reach, top + f["altitude"], f["area"]["max"][1] + reach]
                self.assertInside(g, lo, hi, name)
        # A scene with explicit clouds next to its templates in another folder.
        with self.subTest(scene="two explicit clouds"):
            shutil.copy(example("cumulus_humilis.json"), self.path("h.json"))
            with open(self.path("two.json"), "w") as fo:
                json.dump({"cloudbake": 1, "voxel_size": 25, "clouds": [
                    {"template": "h.json", "translate": [0, 0, 0], "seed": 1},
                    {"template": "h.json", "translate": [4000, 0, 0], "rotate_y": 45, "scale": 1.5, "seed": 2}]}, fo)
            out = self.path("two.vdb")
            rc, _, se = run(self.path("two.json"), "-o", out)
            self.assertBaked(rc, se, "two clouds")
            bmin, bmax = self.read_grid(out).evalActiveVoxelBoundingBox()
            self.assertTrue(bmax[0] * 25 > 3000 and bmin[0] * 25 < 0, f"box {bmin}..{bmax} does not hold both clouds")

    def test_print_instances(self):
        """--print-instances: the clouds a bake places, as JSON. A varied template's ellipsoids
        stay within eq. 2.50-2.55's reach of the file's, and the grid baked with the same seed
        lies inside their boxes; a field lists its count of instances inside its area; the
        output is the same every time and bakes nothing."""
        tmpl = json.load(open(example("cumulus_humilis.json")))
        rc, out, se = run(example("cumulus_humilis.json"), "--print-instances", "--seed", "3")
        self.assertEqual(rc, 0, se)
        doc = json.loads(out)
        self.assertEqual(doc["variation_seed"], 3)
        (inst,) = doc["instances"]
        self.assertEqual(len(inst["ellipsoids"]), len(tmpl["ellipsoids"]))
        pos = tmpl["variation"]["position"]
        for e, f in zip(inst["ellipsoids"], tmpl["ellipsoids"]):
            for k in range(3):
                self.assertLessEqual(abs(e["center"][k] - f["center"][k]), pos * max(f["radii"]) * 1.0001 + 1e-9)
        self.assertNotEqual(inst["ellipsoids"], tmpl["ellipsoids"], "seed 3 varies the template")
        vdb_path = self.path("seed3.vdb")
        rc, _, se = run(example("cumulus_humilis.json"), "-o", vdb_path, "--seed", "3", "--voxel-size", "20")
        self.assertBaked(rc, se, "seed 3")
        lo, hi = union_box(inst["ellipsoids"])
        g = self.read_grid(vdb_path)
        self.assertInside(g, [v - 20 for v in lo], [v + 20 for v in hi], "seed 3 inside its printed ellipsoids")
        # A field: its instances, inside its area.
        scene = json.load(open(example("field_humilis.json")))
        rc, out, se = run(example("field_humilis.json"), "--print-instances")
        self.assertEqual(rc, 0, se)
        rc2, out2, _ = run(example("field_humilis.json"), "--print-instances")
        self.assertEqual(out, out2, "deterministic")
        f = scene["fields"][0]
        insts = json.loads(out)["instances"]
        self.assertEqual(len(insts), f["count"])
        for i in insts:
            self.assertTrue(f["area"]["min"][0] <= i["translate"][0] <= f["area"]["max"][0])
            self.assertTrue(f["area"]["min"][1] <= i["translate"][2] <= f["area"]["max"][1])
            self.assertTrue(f["scale"][0] <= i["scale"] <= f["scale"][1])

    def test_simd(self):
        """CLOUDBAKE_SIMD: every noise target (and the scalar path) writes the same bytes."""
        names = ["scalar", "best", "SCALAR", "SSSE3", "SSE4", "AVX2", "AVX3", "AVX3_DL"]
        for name in ["cumulus_mediocris.json", "field_humilis.json"]:
            want, tried = None, []
            for simd in names:
                out = self.path(f"simd_{simd}_{name}.vdb")
                rc, _, se = run(example(name), "-o", out, "--voxel-size", "30", env={**os.environ, "CLOUDBAKE_SIMD": simd})
                if rc == 2 and "unknown noise target" in se and simd not in ("scalar", "best"):
                    continue  # not compiled in or not on this CPU
                with self.subTest(input=name, simd=simd):
                    self.assertBaked(rc, se, f"{name} CLOUDBAKE_SIMD={simd}")
                    tried.append(simd)
                    want = want or sha(out)
                    self.assertEqual(sha(out), want, f"{name}: CLOUDBAKE_SIMD={simd} wrote other bytes than {tried[0]}")
            self.assertGreaterEqual(len(tried), 3, f"{name}: too few targets ran: {tried}")
        rc, _, se = run(example("cumulus_humilis.json"), "-o", self.path("x.vdb"),
                        env={**os.environ, "CLOUDBAKE_SIMD": "no-such-target"})
        self.assertEqual(rc, 2, se)
        self.assertIn("expected one of scalar, best", se)


    def test_stdin(self):
        """`-` reads the template or scene from standard input; a scene's templates resolve
        against the working directory; the grid equals the one baked from the file."""
        with self.subTest(input="template"):
            out_file, out_stdin = self.path("file.vdb"), self.path("stdin.vdb")
            self.assertBaked(*run(example("cumulus_humilis.json"), "-o", out_file, "--voxel-size", 40)[::2], "file")
            with open(example("cumulus_humilis.json"), "rb") as f:
                p = subprocess.run([ARGS.cloudbake, "-", "-o", out_stdin, "--voxel-size", "40"], stdin=f,
                                   capture_output=True, text=True, timeout=120)
            self.assertBaked(p.returncode, p.stderr, "stdin")
            a, b = self.read_grid(out_file), self.read_grid(out_stdin)
            self.assertEqual(a.activeVoxelCount(), b.activeVoxelCount())
            self.assertEqual(a.metadata["cloudbake_source"], b.metadata["cloudbake_source"])
        with self.subTest(input="scene, templates from the working directory"):
            with open(example("field_humilis.json"), "rb") as f:
                p = subprocess.run([ARGS.cloudbake, "-", "-o", self.path("field.vdb"), "--voxel-size", "80"], stdin=f,
                                   cwd=ARGS.examples, capture_output=True, text=True, timeout=120)
            self.assertBaked(p.returncode, p.stderr, "stdin scene")
        with self.subTest(input="a pipe, written as .nvdb and .vdb: the bytes of the same input from a file"):
            # A pipe is read once: the bake must not need it a second time (it once came out empty).
            with open(example("cumulus_mediocris.json")) as f:
                text = f.read()
            for name in ("pipe.nvdb", "pipe.vdb"):
                from_file, from_pipe = self.path("file_" + name), self.path(name)
                with open(example("cumulus_mediocris.json"), "rb") as f:  # /dev/stdin a regular file
                    p = subprocess.run([ARGS.cloudbake, "/dev/stdin", "-o", from_file, "-q", "--voxel-size", "20"], stdin=f,
                                       capture_output=True, text=True, timeout=300)
                self.assertEqual(p.returncode, 0, p.stderr)
                p = subprocess.run([ARGS.cloudbake, "/dev/stdin", "-o", from_pipe, "-q", "--voxel-size", "20"], input=text,
                                   capture_output=True, text=True, timeout=300)
                self.assertEqual(p.returncode, 0, p.stderr)
                with open(from_file, "rb") as a, open(from_pipe, "rb") as b:
                    self.assertEqual(a.read(), b.read(), name)
        with self.subTest(input="a bad template names <stdin>"):
            p = subprocess.run([ARGS.cloudbake, "-", "-o", self.path("bad.vdb")], input='{"cloudbake": 1, "voxel_size": 0}',
                               capture_output=True, text=True, timeout=120)
            self.assertEqual(p.returncode, 2)
            self.assertRegex(p.stderr, r"^cloudbake: <stdin>:1:\d+: /voxel_size: found 0")
            self.assertFalse(os.path.exists(self.path("bad.vdb")))


def main():
    global ARGS
    ARGS = ctest_unittest.parse(["cloudbake", "examples", "version"])
    return ctest_unittest.main(ARGS.tests)


if __name__ == "__main__":
    sys.exit(main())
