#!/usr/bin/python3
"""The add-on's pure-Python VDB header reader gives the same grids and metadata as
pyopenvdb, and refuses bad files with VDBFormatError (never another exception).

Used by Blender when `import pyopenvdb` fails there. Files are written here with
pyopenvdb: several grids (float fog volume, vec3s, half-float), metadata of every
common type; plus a cloud baked by --cloudbake EXE TEMPLATE (in --work DIR) and any
VDB files named on the command line.

    /usr/bin/python3 test_vdb_meta.py [--cloudbake EXE TEMPLATE] [--work DIR] [FILE.vdb...]
"""
import argparse
import os
import random
import shutil
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
# vdb_meta needs no bpy: import it as a plain module, not through the add-on package.
sys.path.insert(0, os.path.join(HERE, "..", "..", "python", "cloudbake_blender"))
sys.path.insert(0, HERE)
import harness  # noqa: E402
import vdb_meta  # noqa: E402

import numpy as np  # noqa: E402
import pyopenvdb as vdb  # noqa: E402

def comparable(grids):
    """Drop what only one reader reports: the raw delayed-load bytes; unify types."""
    out = []
    for g in grids:
        md = {k: (tuple(v) if isinstance(v, (list, tuple)) else v)
              for k, v in g["metadata"].items() if k != "file_delayed_load"}
        t = g["type"]
        t = t[len("Tree_"):].rsplit("_5_4_3", 1)[0] if t.startswith("Tree_") else t
        out.append((g["name"], t, md))
    return sorted(out, key=lambda g: g[0])  # pyopenvdb does not keep the file's order


def write_sample(path, half):
    fog = vdb.FloatGrid(0.0)
    fog.copyFromArray(np.random.RandomState(1).rand(12, 9, 7).astype(np.float32),
                      ijk=(-5, 3, 100))
    fog.name = "density"
    fog.gridClass = vdb.GridClass.FOG_VOLUME
    fog.transform = vdb.createLinearTransform(voxelSize=0.25)
    fog["cloudbake_version"] = "0.1.0"
    fog["cloudbake_seed"] = -1
    fog["cloudbake_voxel_size"] = 0.25
    fog["a_float_like"] = 1.5
    fog["a_bool"] = True
    fog["a_vec3i"] = (1, -2, 3)
    fog["a_vec3d"] = (0.5, -1.25, 2.0)
    fog["unicode"] = "Cumulus – Taxén"
    vel = vdb.Vec3SGrid()
    vel.name = "velocity"
    vel.copyFromArray(np.ones((4, 4, 4, 3), np.float32))
    empty = vdb.FloatGrid()
    empty.name = "empty"
    fog.saveFloatAsHalf = half
    vdb.write(path, grids=[fog, vel, empty], metadata={"file_level": "x"})


def options(ap):
    ap.add_argument("--cloudbake", nargs=2, metavar=("EXE", "TEMPLATE"))
    ap.add_argument("--work")
    ap.add_argument("--extra", nargs="*", default=[], help=argparse.SUPPRESS)


class PureReader(unittest.TestCase):
    """read_header_pure against read_header_pyopenvdb, and on damaged files."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="vdb_meta_test.")
        cls.paths = []
        for half in (False, True):
            p = os.path.join(cls.tmp, "sample_half.vdb" if half else "sample.vdb")
            write_sample(p, half)
            cls.paths.append(p)
        cls.bake_error = None
        if harness.args.cloudbake:
            # A freshly baked cloud (written through io::Stream, without grid offsets).
            exe, template = harness.args.cloudbake
            work = harness.args.work or cls.tmp
            os.makedirs(work, exist_ok=True)
            baked = os.path.join(work, "baked.vdb")
            p = subprocess.run([exe, template, "-o", baked, "--voxel-size", "40", "--quiet"],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               universal_newlines=True)
            if p.returncode == 0:
                cls.paths.append(baked)
            else:
                cls.bake_error = "cloudbake %s exits %d: %s" % (
                    os.path.basename(template), p.returncode, p.stdout[-1000:])
        cls.paths += harness.args.extra

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_bake(self):
        if not harness.args.cloudbake:
            self.skipTest("no --cloudbake given")
        self.assertIsNone(self.bake_error)

    def test_same_as_pyopenvdb(self):
        for p in self.paths:
            with self.subTest(file=os.path.basename(p)):
                pure = vdb_meta.read_header_pure(p)
                ref = vdb_meta.read_header_pyopenvdb(p)
                self.assertEqual(comparable(pure), comparable(ref))
                self.assertEqual(
                    sorted((g["name"], vdb_meta.is_float_grid(g)) for g in pure),
                    sorted((g["name"], vdb_meta.is_float_grid(g)) for g in ref),
                    "float-grid test disagrees")

    def test_half_float_is_float(self):
        # Half-float grids report the float type, not a "_HalfFloat" one.
        self.assertTrue(vdb_meta.is_float_grid(vdb_meta.read_header_pure(self.paths[1])[0]))

    def test_cloudbake_metadata(self):
        meta = vdb_meta.cloudbake_metadata(vdb_meta.read_header_pure(self.paths[0]))
        self.assertEqual((meta.get("cloudbake_version"), meta.get("cloudbake_seed"),
                          meta.get("cloudbake_voxel_size")), ("0.1.0", -1, 0.25), meta)

    def test_bad_files(self):
        """Truncations at many offsets, random bytes, a text file, mutations: refused
        with VDBFormatError or read (a truncation after the headers read), nothing else."""
        with open(self.paths[0], "rb") as f:
            data = f.read()
        rng = random.Random(4)
        bad = [("empty", b""), ("text", b"not a vdb file at all\n"),
               ("random", bytes(rng.randrange(256) for _ in range(4096)))]
        bad += [("truncated at %d" % n, data[:n])
                for n in sorted(set(rng.randrange(len(data)) for _ in range(60)))]
        mutated = bytearray(data)
        for _ in range(200):
            mutated[rng.randrange(min(len(data), 600))] = rng.randrange(256)
        bad.append(("mutated", bytes(mutated)))
        refused = set()
        for i, (name, b) in enumerate(bad):
            with self.subTest(case=name):
                p = os.path.join(self.tmp, "bad_%03d.vdb" % i)
                with open(p, "wb") as f:
                    f.write(b)
                try:
                    vdb_meta.read_header_pure(p)
                except vdb_meta.VDBFormatError:
                    refused.add(name)
                # any other exception is an error of this subtest
        self.assertTrue({"empty", "text", "random"} <= refused,
                        "empty, text and random files are refused: %s" % sorted(refused))


if __name__ == "__main__":
    # Positional VDB files go to --extra (unittest would take them for test names).
    argv = sys.argv[1:]
    files = [a for a in argv if a.endswith(".vdb")]
    argv = [a for a in argv if not a.endswith(".vdb")] + (["--extra"] + files if files else [])
    harness.main(options, argv)
