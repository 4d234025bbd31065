#!/usr/bin/python3
"""The two builds of cloudbake (bake/include/cloudbake/bake/backend.h): the lean `cloudbake`,
linked without libopenvdb, and `cloudbake-openvdb`, the same program with OpenVDB.

usage: lean_cli_test.py --cloudbake EXE --openvdb EXE --examples DIR --bench-cloud JSON [Lean.test_NAME ...]

- `cloudbake` does not load libopenvdb (no DT_NEEDED entry, none mapped while it bakes);
  `cloudbake-openvdb` does;
- both write the same bytes for every example (the mesh ones reach cloudbake-openvdb through
  the lean one), for --half, --seed, --variations, --tile, an animation's frames and any
  --threads;
- what the lean build hands over (meshes, .nvdb, CLOUDBAKE_VDB_WRITER=openvdb, an input that is
  not a regular file, plan, merge) gives what cloudbake-openvdb gives, and `plan --sbatch` scripts run the lean `cloudbake`;
- without cloudbake-openvdb beside it, the lean `cloudbake` still bakes what it can, and a run
  that needs OpenVDB fails with exit 1, says why and where it looked, and writes nothing.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None

# Examples baked coarser than their own voxel size where theirs would take long (the bytes
# are compared, not the pictures).
COARSER = {"sky_100km.json": 40, "cumulus_congestus.json": 24, "cumulus_congestus_growing.json": 24}


def run(exe, *args, env=None, **kw):
    e = dict(os.environ)
    e.pop("CLOUDBAKE_VDB_WRITER", None)
    if env:
        e.update(env)
    p = subprocess.run([exe, *map(str, args)], capture_output=True, text=True, timeout=600, env=e, **kw)
    return p.returncode, p.stdout, p.stderr


def needed(exe):
    out = subprocess.run(["readelf", "-dW", exe], capture_output=True, text=True, check=True).stdout
    return [line.split("[")[1].split("]")[0] for line in out.splitlines() if "(NEEDED)" in line]


def read(path):
    with open(path, "rb") as f:
        return f.read()


class Lean(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="cloudbake-lean-")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def both(self, *args, env=None, name="out.vdb"):
        """Bake with each build into its own file; returns their bytes (lean, openvdb)."""
        files = []
        for tag, exe in (("lean", ARGS.cloudbake), ("openvdb", ARGS.openvdb)):
            out = os.path.join(self.tmp, tag + "_" + name)
            rc, _, err = run(exe, *args, "-o", out, "-q", env=env)
            self.assertEqual(rc, 0, f"{tag}: {args}: {err}")
            files.append(out)
        return files

    def assertSameFiles(self, a, b, what):
        self.assertTrue(os.path.getsize(a) > 0, a)
        self.assertEqual(read(a), read(b), f"{what}: {a} and {b} differ")

    def test_lean_build_has_no_openvdb(self):
        lean, full = needed(ARGS.cloudbake), needed(ARGS.openvdb)
        self.assertFalse([n for n in lean if "openvdb" in n], f"cloudbake needs {lean}")
        self.assertTrue([n for n in full if "openvdb" in n], f"cloudbake-openvdb needs {full}")
        # Nothing maps it while a bake runs either (no dlopen): the maps at exit, via the
        # loader's own report of what it loaded.
        out = os.path.join(self.tmp, "c.vdb")
        rc, _, err = run(ARGS.cloudbake, ARGS.bench_cloud, "-o", out, "-q", env={"LD_DEBUG": "files"})
        self.assertEqual(rc, 0, err)
        loaded = [line for line in err.splitlines() if "file=" in line and "openvdb" in line]
        self.assertFalse(loaded, "\n".join(loaded[:5]))
        self.assertIn("libblosc", err)

    def test_same_bytes_for_every_example(self):
        examples = sorted(os.path.join(ARGS.examples, f) for f in os.listdir(ARGS.examples) if f.endswith(".json"))
        examples += sorted(os.path.join(ARGS.examples, "thesis", f) for f in os.listdir(os.path.join(ARGS.examples, "thesis")))
        examples.append(ARGS.bench_cloud)
        self.assertGreater(len(examples), 10)
        for path in examples:
            with self.subTest(example=os.path.basename(path)):
                extra = []
                if os.path.basename(path) in COARSER:
                    extra = ["--voxel-size", COARSER[os.path.basename(path)]]
                if "growing" in path:
                    extra += ["--frames", "1"]  # one frame of the animation (OUT_0001.vdb)
                a, b = self.both(path, *extra, name=os.path.basename(path) + ".vdb")
                if "growing" in path:
                    a, b = a.replace(".vdb", "_0001.vdb"), b.replace(".vdb", "_0001.vdb")
                self.assertSameFiles(a, b, path)

    def test_same_bytes_for_options(self):
        mediocris = os.path.join(ARGS.examples, "cumulus_mediocris.json")
        cases = {
            "half": ["--half"],
            "seed": ["--seed", "7"],
            "threads1": ["--threads", "1"],
            "threads3": ["--threads", "3"],
            "tile": ["--tile", "2/3"],
            "voxel": ["--voxel-size", "31"],
        }
        for name, extra in cases.items():
            with self.subTest(case=name):
                a, b = self.both(mediocris, *extra, name=name + ".vdb")
                self.assertSameFiles(a, b, name)
        # Thread counts of the lean build against each other.
        a, _ = self.both(mediocris, "--threads", "1", name="t1.vdb")
        c, _ = self.both(mediocris, "--threads", "2", name="t2.vdb")
        self.assertSameFiles(a, c, "lean --threads 1 against 2")
        with self.subTest(case="variations"):
            a, b = self.both(mediocris, "--variations", "2", "--voxel-size", "20", name="var.vdb")
            for i in (1, 2):
                self.assertSameFiles(a.replace(".vdb", f"_000{i}.vdb"), b.replace(".vdb", f"_000{i}.vdb"), f"variation {i}")
        with self.subTest(case="frames"):
            growing = os.path.join(ARGS.examples, "cumulus_congestus_growing.json")
            a, b = self.both(growing, "--frames", "2-3", "--voxel-size", "30", name="seq.vdb")
            for f in (2, 3):
                self.assertSameFiles(a.replace(".vdb", f"_000{f}.vdb"), b.replace(".vdb", f"_000{f}.vdb"), f"frame {f}")

    def test_handed_over_runs_give_the_openvdb_builds_results(self):
        torus = os.path.join(ARGS.examples, "torus.json")
        mediocris = os.path.join(ARGS.examples, "cumulus_mediocris.json")
        with self.subTest(case="meshes"):
            a, b = self.both(torus, name="torus.vdb")
            self.assertSameFiles(a, b, "torus")
            rc, _, err = run(ARGS.cloudbake, torus, "-o", os.path.join(self.tmp, "p.vdb"), "-q", env={"CLOUDBAKE_PROFILE": "1"})
            self.assertEqual(rc, 0, err)
            self.assertIn("meshes (OpenVDB's meshToVolume): handed to cloudbake-openvdb", err)
        with self.subTest(case="nanovdb"):
            a, b = self.both(mediocris, "--voxel-size", "20", name="m.nvdb")
            self.assertSameFiles(a, b, "nvdb")
        with self.subTest(case="openvdb writer"):
            a, _ = self.both(mediocris, name="w.vdb", env={"CLOUDBAKE_VDB_WRITER": "openvdb"})
            c, _ = self.both(mediocris, name="plain.vdb")
            self.assertSameFiles(a, c, "CLOUDBAKE_VDB_WRITER=openvdb against the lean writer")
        with self.subTest(case="plan and merge"):
            script = os.path.join(self.tmp, "bake.sbatch")
            out = os.path.join(self.tmp, "sky.vdb")
            rc, _, err = run(ARGS.cloudbake, "plan", mediocris, "--tiles", "2", "-o", out, "--sbatch", script)
            self.assertEqual(rc, 0, err)
            with open(script) as f:
                text = f.read()
            self.assertIn(os.path.realpath(ARGS.cloudbake), text)
            self.assertNotIn("cloudbake-openvdb", text)
            tiles = []
            for i in (1, 2):
                tile = os.path.join(self.tmp, f"sky_tile_000{i}.vdb")
                rc, _, err = run(ARGS.cloudbake, mediocris, "--tile", f"{i}/2", "-o", tile, "-q")
                self.assertEqual(rc, 0, err)
                tiles.append(tile)
            rc, _, err = run(ARGS.cloudbake, "merge", *tiles, "-o", out, "-q")
            self.assertEqual(rc, 0, err)
            whole, _ = self.both(mediocris, name="whole.vdb")
            self.assertSameFiles(out, whole, "merged tiles against the whole bake")
        with self.subTest(case="an input read from a pipe"):
            # Read once: handed over before it is read, whatever it holds (here .nvdb output,
            # which is decided only by the flags, and a plain .vdb).
            with open(mediocris) as f:
                text = f.read()
            for name in ("pipe.nvdb", "pipe.vdb"):
                outs = []
                for exe in (ARGS.cloudbake, ARGS.openvdb):
                    out = os.path.join(self.tmp, os.path.basename(exe) + "_" + name)
                    p = subprocess.run([exe, "/dev/stdin", "-o", out, "-q", "--voxel-size", "20"], input=text,
                                       capture_output=True, text=True, timeout=300)
                    self.assertEqual(p.returncode, 0, p.stderr)
                    outs.append(out)
                self.assertSameFiles(outs[0], outs[1], name)
        with self.subTest(case="errors are the same"):
            bad = os.path.join(self.tmp, "bad.json")
            with open(bad, "w") as f:
                f.write('{"ellipsoids": [{"center": [0, 0, 0], "radii": [1, 2]}]}\n')
            r1 = run(ARGS.cloudbake, bad, "-o", os.path.join(self.tmp, "x.vdb"))
            r2 = run(ARGS.openvdb, bad, "-o", os.path.join(self.tmp, "x.vdb"))
            self.assertEqual(r1[0], 2, r1[2])
            self.assertEqual(r1[0], r2[0])
            self.assertEqual(r1[2], r2[2])
            self.assertFalse(os.path.exists(os.path.join(self.tmp, "x.vdb")))

    def test_alone_it_bakes_and_says_what_it_needs(self):
        alone = os.path.join(self.tmp, "bin")
        os.mkdir(alone)
        exe = os.path.join(alone, "cloudbake")
        shutil.copy2(ARGS.cloudbake, exe)
        mediocris = os.path.join(ARGS.examples, "cumulus_mediocris.json")
        out = os.path.join(self.tmp, "alone.vdb")
        rc, _, err = run(exe, mediocris, "-o", out, "-q")
        self.assertEqual(rc, 0, err)
        _, ref = self.both(mediocris, name="ref.vdb")
        self.assertSameFiles(out, ref, "the lean build alone")
        if os.path.exists("/usr/libexec/cloudbake/cloudbake-openvdb") or os.path.exists("/usr/local/libexec/cloudbake/cloudbake-openvdb"):
            self.skipTest("an installed cloudbake-openvdb would be found")
        torus = os.path.join(ARGS.examples, "torus.json")
        out = os.path.join(self.tmp, "torus.vdb")
        rc, _, err = run(exe, torus, "-o", out)
        self.assertEqual(rc, 1, err)
        self.assertIn("needs cloudbake-openvdb", err)
        self.assertIn("meshes", err)
        self.assertIn(os.path.join(alone, "cloudbake-openvdb"), err)
        self.assertFalse(os.path.exists(out))
        self.assertEqual([f for f in os.listdir(self.tmp) if f.startswith("torus")], [])


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--cloudbake", required=True)
    ap.add_argument("--openvdb", required=True)
    ap.add_argument("--examples", required=True)
    ap.add_argument("--bench-cloud", required=True)
    ARGS, rest = ap.parse_known_args()
    sys.exit(ctest_unittest.main(rest))
