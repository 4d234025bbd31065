#!/usr/bin/python3
"""The real `cloudbake` on templates with meshes (docs/FORMATS.md, "Meshes").

usage: mesh_cli_test.py --cloudbake EXE --examples DIR [MeshCli.test_NAME ...]

- the torus and the mixed example bake; every active voxel of the torus lies inside the
  analytic torus; the mixed grid covers the mesh and every turret;
- the same bytes for --threads 1, 2 and the default;
- bad meshes (open, empty, missing, unreadable, a garbage line, an index out of range, a
  folder, past the size limit) exit 3 naming the file, and write nothing; a mesh too large
  for the voxel size is a refused limit (exit 4) or index range (exit 2), nothing written;
- --print-input reads back as the same input; --print-instances lists the meshes;
- a scene places a mesh template; tiles of a mesh template merge to the single bake's bytes;
- an animated mesh template drifts with the wind, the same bytes for any --threads.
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
import pyopenvdb as vdb

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None

CUBE = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
        "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n")


def run(*args, **kw):
    p = subprocess.run([ARGS.cloudbake, *map(str, args)], capture_output=True, text=True, timeout=300, **kw)
    return p.returncode, p.stdout, p.stderr


def active_coords(path):
    g = vdb.read(path, "density")
    out = []
    for it in g.citerOnValues():
        assert it.count == 1, "a tile"
        out.append(it.min)
    return np.array(out, dtype=np.int64), g.transform.voxelSize()[0]


class MeshCli(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="cloudbake-mesh-cli-")

    def tearDown(self):
        shutil.rmtree(self.tmp)

    def path(self, *names):
        return os.path.join(self.tmp, *names)

    def write(self, name, text):
        p = self.path(name)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        with open(p, "w") as f:
            f.write(text)
        return p

    def template(self, mesh_file, voxel=10, scale=100, name="t.json"):
        return self.write(name, json.dumps({"cloudbake": 1, "voxel_size": voxel,
                                            "meshes": [{"file": mesh_file, "scale": scale}]}))

    def test_torus_inside_and_mixed_covers_every_shape(self):
        out = self.path("torus.vdb")
        code, _, err = run(os.path.join(ARGS.examples, "torus.json"), "-o", out)
        self.assertEqual(code, 0, err)
        ijk, vs = active_coords(out)
        x, y, z = ijk[:, 0] * vs, ijk[:, 1] * vs - 1500.0, ijk[:, 2] * vs
        excess = np.hypot(np.hypot(x, z) - 800.0, y) - 400.0
        self.assertGreater(len(ijk), 100000)
        self.assertLessEqual(excess.max(), 0.0, "an active voxel outside the torus")
        interior = 2 * math.pi ** 2 * 800.0 * 400.0 ** 2 / vs ** 3
        print("torus: %d active voxels, %.1f %% of the analytic interior's volume" % (len(ijk), 100 * len(ijk) / interior))
        self.assertGreater(len(ijk) / interior, 0.6)

        mixed = os.path.join(ARGS.examples, "mesh_turrets.json")
        out = self.path("mixed.vdb")
        code, _, err = run(mixed, "-o", out)
        self.assertEqual(code, 0, err)
        ijk, vs = active_coords(out)
        pts = ijk * vs
        with open(mixed) as f:
            doc = json.load(f)
        for e in doc["ellipsoids"]:  # each turret's top holds cloud
            c, r = np.array(e["center"]), np.array(e["radii"])
            n = np.sum(((pts - c) / r) ** 2, axis=1)
            top = (n < 1) & (pts[:, 1] > c[1] + 0.3 * r[1])
            self.assertGreater(top.sum(), 200, "turret at %s" % e["center"])
        ring = (np.abs(np.hypot(pts[:, 0], pts[:, 2]) - 800) < 200) & (np.abs(pts[:, 1] - 1500) < 150)
        self.assertGreater(ring.sum(), 10000, "the mesh body")
        # Within the union of the shapes' boxes.
        self.assertGreaterEqual(pts[:, 1].min(), 1100 - vs)
        self.assertLessEqual(pts[:, 1].max(), 2280 + vs)

    def test_same_bytes_for_any_thread_count(self):
        files = []
        for t in ("1", "2", "0"):
            out = self.path("t%s.vdb" % t)
            args = [os.path.join(ARGS.examples, "mesh_turrets.json"), "-o", out, "--quiet"]
            if t != "0":
                args += ["--threads", t]
            code, _, err = run(*args)
            self.assertEqual(code, 0, err)
            with open(out, "rb") as f:
                files.append(f.read())
        self.assertEqual(files[0], files[1])
        self.assertEqual(files[0], files[2])

    def test_animated_mesh_moves_with_the_wind(self):
        shutil.copytree(os.path.join(ARGS.examples, "meshes"), self.path("meshes"))
        t = self.write("anim.json", json.dumps({
            "cloudbake": 1, "voxel_size": 40,
            "meshes": [{"file": "meshes/torus.obj", "translate": [0, 1500, 0], "scale": 400}],
            "animation": {"frames": [1, 3], "fps": 1, "wind": [200, 0, 0], "evolution": 0.1}}))
        for threads in ("1", "2"):
            code, _, err = run(t, "-o", self.path("t%s.vdb" % threads), "--threads", threads, "--quiet")
            self.assertEqual(code, 0, err)
        xs = []
        for f in (1, 2, 3):
            with open(self.path("t1_%04d.vdb" % f), "rb") as a, open(self.path("t2_%04d.vdb" % f), "rb") as b:
                self.assertEqual(a.read(), b.read(), "frame %d differs between --threads 1 and 2" % f)
            ijk, vs = active_coords(self.path("t1_%04d.vdb" % f))
            xs.append(ijk[:, 0].mean() * vs)
        # 200 m/s for 1 s a frame: the mesh drifts 200 m (5 voxels) per frame.
        self.assertAlmostEqual(xs[1] - xs[0], 200, delta=40)
        self.assertAlmostEqual(xs[2] - xs[1], 200, delta=40)

    def test_bad_meshes_exit_3_naming_the_file_and_write_nothing(self):
        os.makedirs(self.path("folder.obj"))
        unreadable = self.write("unreadable.obj", CUBE)
        os.chmod(unreadable, 0)
        huge = self.write("huge.obj", "v 0 0 0\n")
        os.truncate(huge, 2 << 30)  # sparse
        cases = [
            ("open", "open.obj", CUBE[:CUBE.rindex("f ")], "open.obj: is not closed"),
            ("empty", "empty.obj", "", "empty.obj: is empty"),
            ("missing", "missing.obj", None, "missing.obj: cannot read mesh"),
            ("garbage", "garbage.obj", CUBE + "v 1 2 x\n", "garbage.obj:15: found \"v 1 2 x\""),
            ("index out of range", "range.obj", CUBE + "f 1 2 99\n", "range.obj:15: found vertex index 99, expected 1 to 8"),
            ("folder", "folder.obj", None, "folder.obj: cannot read mesh: not a regular file"),
            ("too large", "huge.obj", None, "huge.obj: cannot read mesh: 2147483648 bytes, larger than the limit"),
            ("ply without faces", "nofaces.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
             "property float y\nproperty float z\nend_header\n0 0 0\n", "nofaces.ply: has no \"vertex\" or no \"face\""),
        ]
        if os.geteuid() != 0:  # root reads any file
            cases.append(("unreadable", "unreadable.obj", None, "unreadable.obj: cannot read mesh"))
        for what, name, text, expect in cases:
            with self.subTest(what):
                if text is not None:
                    self.write(name, text)
                t = self.template(name)
                out = self.path("out.vdb")
                code, _, err = run(t, "-o", out)
                self.assertEqual(code, 3, err)
                self.assertIn("t.json:1:", err)
                self.assertIn("/meshes/0/file: bad mesh: ", err)
                self.assertIn(expect, err)
                self.assertFalse(os.path.exists(out))
                self.assertEqual(sorted(f for f in os.listdir(self.tmp) if f.startswith("out")), [])

    def test_mesh_too_large_for_the_voxel_size_is_refused(self):
        self.write("cube.obj", CUBE)
        out = self.path("out.vdb")
        # 1e6 m cube at 1 m voxels: 1e18 voxels — the --max-voxels estimate refuses it (exit 4).
        code, _, err = run(self.template("cube.obj", voxel=1, scale=1e6), "-o", out)
        self.assertEqual(code, 4, err)
        self.assertIn("refusing to bake", err)
        self.assertFalse(os.path.exists(out))
        # Past OpenVDB's index range: a template error at the voxel size (exit 2).
        code, _, err = run(self.template("cube.obj", voxel=1e-4, scale=1e6), "-o", out)
        self.assertEqual(code, 2, err)
        self.assertIn("/voxel_size", err)
        self.assertFalse(os.path.exists(out))

    def test_print_input_and_instances(self):
        t = os.path.join(ARGS.examples, "mesh_turrets.json")
        code, out, err = run(t, "--print-input")
        self.assertEqual(code, 0, err)
        doc = json.loads(out)
        self.assertEqual(doc["meshes"], [{"file": "meshes/torus.obj", "translate": [0, 1500, 0], "scale": 400}])
        again = os.path.join(ARGS.examples, "..", "examples", "mesh_turrets.json")
        self.assertTrue(os.path.exists(again))
        # The printout reads back beside the template as the same input.
        shutil.copytree(os.path.join(ARGS.examples, "meshes"), self.path("meshes"))
        code, out2, err = run(self.write("again.json", out), "--print-input")
        self.assertEqual(code, 0, err)
        self.assertEqual(json.loads(out2)["meshes"], doc["meshes"])
        code, out, err = run(t, "--print-instances", "--seed", "3")
        self.assertEqual(code, 0, err)
        inst = json.loads(out)["instances"]
        self.assertEqual(len(inst), 1)
        self.assertEqual(len(inst[0]["ellipsoids"]), 3)
        m = inst[0]["meshes"][0]
        self.assertEqual(m["file"], "meshes/torus.obj")
        self.assertTrue(os.path.isfile(m["path"]), m["path"])
        self.assertEqual(m["scale"], 400)

    def test_scene_and_tiles(self):
        shutil.copytree(os.path.join(ARGS.examples, "meshes"), self.path("meshes"))
        shutil.copy(os.path.join(ARGS.examples, "torus.json"), self.path("torus.json"))
        scene = self.write("scene.json", json.dumps({
            "cloudbake": 1, "voxel_size": 40,
            "clouds": [{"template": "torus.json", "translate": [5000, 0, 0], "scale": 0.5, "rotate_y": 45},
                       {"template": "torus.json", "translate": [-5000, 0, 0], "seed": 2}]}))
        out = self.path("scene.vdb")
        code, _, err = run(scene, "-o", out)
        self.assertEqual(code, 0, err)
        ijk, vs = active_coords(out)
        xs = ijk[:, 0] * vs
        self.assertTrue(((xs > 5000 - 700) & (xs < 5000 + 700)).any())
        self.assertTrue(((xs > -5000 - 1300) & (xs < -5000 + 1300)).any())
        self.assertLessEqual(xs[xs > 0].max(), 5000 + 600 + vs)  # scaled by 0.5: (800 + 400) / 2
        # Two tiles merge to the single bake's bytes.
        tiles = []
        for i in (1, 2):
            tile = self.path("tile%d.vdb" % i)
            code, _, err = run(scene, "--tile", "%d/2" % i, "-o", tile, "--quiet")
            self.assertEqual(code, 0, err)
            tiles.append(tile)
        merged = self.path("merged.vdb")
        code, _, err = run("merge", *tiles, "-o", merged, "--quiet")
        self.assertEqual(code, 0, err)
        with open(merged, "rb") as a, open(out, "rb") as b:
            self.assertEqual(a.read(), b.read(), "the merged tiles differ from the single bake")


def main():
    global ARGS
    ARGS = ctest_unittest.parse(["cloudbake", "examples"])
    return ctest_unittest.main(ARGS.tests)


if __name__ == "__main__":
    sys.exit(main())
