#!/usr/bin/python3
"""`cloudrender --info` (cloudbake's VDB reader, the add-on's source of grid metadata)
gives the grids and metadata pyopenvdb gives, in the documented JSON; the add-on's
grid_info module asks it; bad files exit 3 with a message, and grid_info raises
VDBFormatError (never another exception).

Files are written here with pyopenvdb: several grids (float fog volume, vec3s,
half-float), metadata of every common type; plus a cloud baked by --cloudbake EXE
TEMPLATE (in --work DIR) and any VDB files named on the command line.

    /usr/bin/python3 test_grid_info.py --cloudrender EXE [--cloudbake EXE TEMPLATE] [--work DIR] [FILE.vdb...]
"""
import argparse
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
# grid_info needs no bpy: import it as a plain module, not through the add-on package.
sys.path.insert(0, os.path.join(HERE, "..", "..", "python", "cloudbake_blender"))
sys.path.insert(0, HERE)
import harness  # noqa: E402
import grid_info  # noqa: E402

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
    ap.add_argument("--cloudrender", required=True)
    ap.add_argument("--cloudbake", nargs=2, metavar=("EXE", "TEMPLATE"))
    ap.add_argument("--work")
    ap.add_argument("--extra", nargs="*", default=[], help=argparse.SUPPRESS)


class InfoJson(unittest.TestCase):
    """cloudrender --info against pyopenvdb, its schema, and damaged files."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="grid_info_test.")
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

    def info(self, path):
        r = subprocess.run([harness.args.cloudrender, "--info", path], capture_output=True)
        self.assertEqual(r.returncode, 0, r.stderr.decode())
        self.assertEqual(r.stderr, b"")
        return json.loads(r.stdout.decode("utf-8"))

    def test_same_as_pyopenvdb(self):
        exe = harness.args.cloudrender
        for p in self.paths:
            with self.subTest(file=os.path.basename(p)):
                ours = grid_info.read_grids_cloudrender(p, exe)
                ref = grid_info.read_grids_pyopenvdb(p)
                self.assertEqual(comparable(ours), comparable(ref))
                self.assertEqual(
                    sorted((g["name"], grid_info.is_float_grid(g)) for g in ours),
                    sorted((g["name"], grid_info.is_float_grid(g)) for g in ref),
                    "float-grid test disagrees")

    def test_schema_and_values(self):
        """Every documented key, with pyopenvdb's values for the transform, voxel size,
        boxes and active voxel count."""
        keys = {"name", "type", "class", "float", "half", "voxel_size", "transform",
                "active_voxel_count", "index_bbox", "world_bbox", "cloudbake_version", "metadata"}
        for p in self.paths:
            with self.subTest(file=os.path.basename(p)):
                info = self.info(p)
                self.assertEqual(set(info), {"path", "format", "description", "file_version", "grids"})
                self.assertEqual((info["path"], info["format"]), (p, "openvdb"))
                self.assertIn(info["file_version"], (222, 223, 224, 225))
                ref = {m.name: m for m in vdb.readAllGridMetadata(p)}
                for g in info["grids"]:
                    self.assertEqual(set(g), keys, g["name"])
                    r = ref[g["name"]]
                    self.assertEqual(g["class"], r.gridClass if r.gridClass != "unknown" else g["class"])
                    grid = vdb.read(p, g["name"])
                    self.assertEqual(g["active_voxel_count"], grid.activeVoxelCount())
                    if grid.activeVoxelCount():
                        lo, hi = grid.evalActiveVoxelBoundingBox()
                        self.assertEqual(g["index_bbox"], [list(lo), list(hi)])
                        wlo = grid.transform.indexToWorld(lo)
                        whi = grid.transform.indexToWorld(hi)
                        for a in range(3):
                            self.assertAlmostEqual(g["world_bbox"][0][a], min(wlo[a], whi[a]), places=9)
                            self.assertAlmostEqual(g["world_bbox"][1][a], max(wlo[a], whi[a]), places=9)
                    else:
                        self.assertIsNone(g["index_bbox"])
                    vs = grid.transform.voxelSize()
                    for a in range(3):
                        self.assertAlmostEqual(g["voxel_size"][a], vs[a], places=12)
                    m = g["transform"]
                    for ijk in ((0, 0, 0), (1, 2, 3), (-4, 5, -6)):
                        w = grid.transform.indexToWorld(ijk)
                        ours = [sum(([*ijk, 1][r] * m[r][c] for r in range(4))) for c in range(3)]
                        for a in range(3):
                            self.assertAlmostEqual(ours[a], w[a], places=9)
                    self.assertEqual(g["cloudbake_version"], r.metadata.get("cloudbake_version"))

    def test_half_float_is_float(self):
        # Half-float grids report the float type, not a "_HalfFloat" one, and say half.
        g = self.info(self.paths[1])["grids"][0]
        self.assertTrue(grid_info.is_float_grid(g))
        self.assertTrue(g["half"] and g["float"])

    def test_cloudbake_metadata(self):
        grids = grid_info.read_grids_cloudrender(self.paths[0], harness.args.cloudrender)
        meta = grid_info.cloudbake_metadata(grids)
        self.assertEqual((meta.get("cloudbake_version"), meta.get("cloudbake_seed"),
                          meta.get("cloudbake_voxel_size")), ("0.1.0", -1, 0.25), meta)

    def test_addon_asks_cloudrender(self):
        os.environ["CLOUDBAKE_CLOUDRENDER"] = harness.args.cloudrender
        try:
            grids, reader = grid_info.read_grids(self.paths[0])
        finally:
            del os.environ["CLOUDBAKE_CLOUDRENDER"]
        self.assertEqual(reader, "cloudrender")
        self.assertEqual(comparable(grids), comparable(grid_info.read_grids_pyopenvdb(self.paths[0])))

    def test_bad_files(self):
        """Truncations at many offsets, random bytes, a text file, mutations: exit 3
        with a message naming the file and nothing on stdout, or read; grid_info raises
        VDBFormatError for the refused ones, nothing else."""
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
                r = subprocess.run([harness.args.cloudrender, "--info", p], capture_output=True)
                if r.returncode != 0:
                    self.assertEqual(r.returncode, 3, r.stderr)
                    self.assertIn(p.encode(), r.stderr)
                    self.assertEqual(r.stdout, b"")
                    refused.add(name)
                    with self.assertRaises(grid_info.VDBFormatError):
                        grid_info.read_grids_cloudrender(p, harness.args.cloudrender)
                else:
                    json.loads(r.stdout.decode("utf-8"))
        self.assertTrue({"empty", "text", "random"} <= refused,
                        "empty, text and random files are refused: %s" % sorted(refused))


if __name__ == "__main__":
    # Positional VDB files go to --extra (unittest would take them for test names).
    argv = sys.argv[1:]
    files = [a for a in argv if a.endswith(".vdb")]
    argv = [a for a in argv if not a.endswith(".vdb")] + (["--extra"] + files if files else [])
    harness.main(options, argv)
