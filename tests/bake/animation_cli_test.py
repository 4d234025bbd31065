#!/usr/bin/python3
"""Animation: the real `cloudbake` baking sequences, read back with pyopenvdb.

usage: animation_cli_test.py --cloudbake EXE [Animation.test_NAME ...]

  drift        only wind: the density's centroid moves by wind·Δt per frame (within a voxel),
               for ellipsoid-space and world-space noise
  coherence    only evolution: mean |Δρ| between consecutive frames is small against the mean
               density, and between 0.35 and 0.65 of it when the frame rate doubles
  growth       a growing ellipsoid's active extent grows by growth·Δt per frame (within a voxel)
  determinism  frame k has the same bytes alone, inside any range, for any --threads and SIMD target
  scene        a scene's wind and a placed cloud's velocity move its instances
  files        OUT_0009.vdb ... named by frame number, frame metadata, --frames on a still template
  errors       bad animation keys and flags: exit 2 with the field named, ten million frames exit 4,
               nothing written
  output_fault frames that cannot be written: exit 5, nothing left, the missing frames named
  interrupt    SIGINT in the middle of a sequence: exit 130, only complete frames, the missing ones named
  render       cloudrender IN_####.vdb -o OUT_####.png: one image per frame, one camera for all
               (the drifting cloud moves across a fixed view), bad patterns refused
  velocity_wind    the velocity grid of a wind-only cloud: the wind (within 5 %) at every active
                   voxel, active wherever the density is, vec3s, contravariant relative
  velocity_growth  a growing ellipsoid's velocity: growth_i·P_i, outward, growth_i at the surface,
                   and extrapolated on the shell beyond it; a rotated, scaled, moving scene
                   instance: its velocity, turned and scaled
  velocity_shell   the velocity active on a shell beyond the density: exactly the density dilated
                   by ceil(|v|max / fps / voxel) voxels (a cube about each voxel), 16 at most, the
                   wind (within 5 %) on it
  velocity_options --no-velocity leaves it out, a still bake has none (--no-velocity harmless),
                   .nvdb carries it (a Vec3f grid); cloudrender renders density and refuses
                   --grid velocity
"""
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

import numpy as np
import pyopenvdb as vdb

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None
VOXEL = 10.0


def cloud(animation=None, space="ellipsoid", **extra):
    t = {
        "cloudbake": 1, "name": "anim", "voxel_size": VOXEL,
        # feature_size belongs to world space (cloudbake refuses it in ellipsoid space).
        "noise": dict({"seed": 3, "space": space, "octaves": 5}, **({"feature_size": 150} if space == "world" else {})),
        "ellipsoids": [{"center": [0, 1000, 0], "radii": [300, 160, 220]},
                       {"center": [180, 1080, 40], "radii": [160, 120, 150]}],
    }
    if animation is not None:
        t["animation"] = animation
    t.update(extra)
    return t


def density(path):
    """(values, index origin) of the grid's active box, as a float array."""
    grids, _ = vdb.readAll(path)
    g = grids[0]
    lo, hi = g.evalActiveVoxelBoundingBox()
    a = np.zeros(tuple(h - l + 1 for l, h in zip(lo, hi)), dtype=np.float32)
    g.copyToArray(a, ijk=lo)
    return a, np.array(lo), g


def dilate_cube(mask, width):
    """`mask` grown by `width` voxels along each axis in turn: the cube of side 2·width + 1
    about every set voxel (26-neighbour dilation repeated `width` times). The array must hold
    the result (the velocity's box does)."""
    out = mask.copy()
    for axis in range(3):
        grown = out.copy()
        n = out.shape[axis]
        for s in range(1, width + 1):
            if s >= n:
                break
            lo = [slice(None)] * 3
            hi = [slice(None)] * 3
            lo[axis], hi[axis] = slice(0, n - s), slice(s, n)
            grown[tuple(hi)] |= out[tuple(lo)]
            grown[tuple(lo)] |= out[tuple(hi)]
        out = grown
    return out


def centroid(path):
    a, lo, g = density(path)
    idx = np.indices(a.shape).reshape(3, -1).T + lo
    w = a.reshape(-1).astype(np.float64)
    return (idx * w[:, None]).sum(0) / w.sum() * g.transform.voxelSize()[0]


class Animation(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="cloudbake-anim-%s-" % self._testMethodName)
        self.addCleanup(shutil.rmtree, self.tmp, True)

    def path(self, *parts):
        return os.path.join(self.tmp, *parts)

    def write(self, name, doc):
        with open(self.path(name), "w") as f:
            f.write(doc if isinstance(doc, str) else json.dumps(doc))
        return self.path(name)

    def bake(self, src, out, *flags, expect=0, env=None):
        p = subprocess.run([ARGS.cloudbake, src, "-o", out, "--quiet", *map(str, flags)], capture_output=True, text=True,
                           timeout=600, env=env)
        self.assertEqual(p.returncode, expect, "%s %s: %s" % (src, flags, p.stderr))
        return p

    def frame(self, out, f):
        base, ext = os.path.splitext(out)
        return "%s_%04d%s" % (base, f, ext)

    def test_drift(self):
        wind = [14.0, 3.0, -9.0]
        fps = 2.0  # Δt = 0.5 s: the cloud moves 7, 1.5, −4.5 m per frame (fractions of a 10 m voxel)
        for space in ("ellipsoid", "world"):
            with self.subTest(space=space):
                src = self.write("drift_%s.json" % space, cloud({"frames": [1, 5], "fps": fps, "wind": wind}, space))
                out = self.path("drift_%s.vdb" % space)
                self.bake(src, out)
                c = [centroid(self.frame(out, f)) for f in range(1, 6)]
                for f in range(1, 5):
                    step = c[f] - c[f - 1]
                    want = np.array(wind) / fps
                    self.assertLess(np.abs(step - want).max(), VOXEL,
                                    "frame %d→%d: centroid moved %s, expected wind·Δt = %s" % (f, f + 1, step, want))
                total = c[4] - c[0]
                self.assertLess(np.abs(total - np.array(wind) * 4 / fps).max(), VOXEL, "4 frames: %s" % total)

    def test_coherence(self):
        def mean_change(fps):
            src = self.write("evo_%g.json" % fps, cloud({"frames": [1, 4], "fps": fps, "evolution": 0.5}))
            out = self.path("evo_%g.vdb" % fps)
            self.bake(src, out)
            frames = [density(self.frame(out, f)) for f in range(1, 5)]
            # One common box: the union of the frames' active boxes.
            lo = np.min([lo for _, lo, _ in frames], axis=0)
            hi = np.max([lo + np.array(a.shape) for a, lo, _ in frames], axis=0)
            full = []
            for a, l, _ in frames:
                b = np.zeros(tuple(hi - lo), np.float32)
                o = l - lo
                b[o[0]:o[0] + a.shape[0], o[1]:o[1] + a.shape[1], o[2]:o[2] + a.shape[2]] = a
                full.append(b)
            inside = np.logical_or.reduce([b > 0 for b in full])
            rho = np.mean([b[inside].mean() for b in full])
            delta = np.mean([np.abs(full[i + 1] - full[i])[inside].mean() for i in range(3)])
            return delta, rho

        d24, rho = mean_change(24.0)
        d48, _ = mean_change(48.0)
        print("mean rho %.4g; mean |drho| per frame at 24 fps %.4g (%.2f %% of rho), at 48 fps %.4g: ratio %.3f"
              % (rho, d24, 100 * d24 / rho, d48, d48 / d24))
        self.assertGreater(d24, 0.0, "evolution changed nothing")
        self.assertLess(d24 / rho, 0.1, "frames pop: mean |Δρ| %.4g against mean ρ %.4g" % (d24, rho))
        self.assertTrue(0.35 <= d48 / d24 <= 0.65, "doubling fps: mean |Δρ| %.4g → %.4g (ratio %.3f)" % (d24, d48, d48 / d24))

    def test_growth(self):
        growth = [30.0, 12.0, -8.0]
        fps = 1.0
        t = cloud({"frames": [1, 5], "fps": fps}, threshold={"boundary": 0.0, "falloff": 2.0})
        t["ellipsoids"] = [{"center": [0, 1000, 0], "radii": [300, 160, 220], "growth": growth}]
        src = self.write("grow.json", t)
        out = self.path("grow.vdb")
        self.bake(src, out)
        half = []
        for f in range(1, 6):
            _, lo, g = density(self.frame(out, f))
            lo, hi = g.evalActiveVoxelBoundingBox()
            half.append((np.array(hi) - np.array(lo)) * VOXEL / 2.0)
        for f in range(4):
            grew = half[f + 1] - half[f]
            self.assertLess(np.abs(grew - np.array(growth) / fps).max(), VOXEL,
                            "frame %d→%d: half extent grew by %s, expected growth·Δt = %s" % (f + 1, f + 2, grew, growth))

    def test_determinism(self):
        anim = {"frames": [1, 6], "fps": 12, "wind": [20, 0, 5], "evolution": 0.7}
        t = cloud(anim, "world")
        t["ellipsoids"][0]["velocity"] = [0, 25, 0]
        t["ellipsoids"][1]["growth"] = [6, 9, 6]
        src = self.write("det.json", t)
        runs = {}
        for name, flags, env in [("range t2", ["--threads", "2"], None), ("range t1", ["--threads", "1"], None),
                                 ("sub 3-5", ["--frames", "3-5", "--threads", "2"], None),
                                 ("alone", ["--frames", "4", "--threads", "3"], None),
                                 ("scalar", ["--frames", "4"], dict(os.environ, CLOUDBAKE_SIMD="scalar"))]:
            out = self.path(name.replace(" ", "_") + ".vdb")
            self.bake(src, out, *flags, env=env)
            with open(self.frame(out, 4), "rb") as f:
                runs[name] = f.read()
        # Every noise target the machine has (as bake_cli_simd forces them) writes frame 4 alike.
        for simd in ["SSSE3", "SSE4", "AVX2", "AVX3", "AVX3_DL"]:
            out = self.path("simd_%s.vdb" % simd)
            p = subprocess.run([ARGS.cloudbake, src, "-o", out, "--quiet", "--frames", "4"], capture_output=True, text=True,
                               env=dict(os.environ, CLOUDBAKE_SIMD=simd))
            if p.returncode == 2 and "unknown noise target" in p.stderr:
                continue  # not compiled in or not on this CPU
            self.assertEqual(p.returncode, 0, p.stderr)
            with open(self.frame(out, 4), "rb") as f:
                runs[simd] = f.read()
        self.assertGreaterEqual(len(runs), 7, "too few SIMD targets ran: %s" % sorted(runs))
        ref = runs["range t2"]
        self.assertEqual(sorted(self.grids(self.frame(self.path("range_t2.vdb"), 4))), ["density", "velocity"])
        for name, data in runs.items():
            self.assertTrue(data == ref, "frame 4 of '%s' differs from frame 4 of the whole range" % name)
        # And the frames differ from each other (time really moves).
        with open(self.frame(self.path("range_t2.vdb"), 3), "rb") as f:
            self.assertNotEqual(f.read(), ref)

    def grids(self, path):
        grids, _ = vdb.readAll(path)
        return {g.name: g for g in grids}

    def active_arrays(self, path):
        """(density, velocity, index origin) over the velocity's active box (it holds the density's)."""
        g = self.grids(path)
        d, v = g["density"], g["velocity"]
        lo, hi = v.evalActiveVoxelBoundingBox()
        shape = tuple(h - l + 1 for l, h in zip(lo, hi))
        a = np.zeros(shape, dtype=np.float32)
        d.copyToArray(a, ijk=lo)
        u = np.zeros(shape + (3,), dtype=np.float32)
        v.copyToArray(u, ijk=lo)
        return a, u, np.array(lo)

    def test_velocity_wind(self):
        wind = [14.0, 3.0, -9.0]
        for space in ("ellipsoid", "world"):
            with self.subTest(space=space):
                src = self.write("vw_%s.json" % space, cloud({"frames": [1, 3], "fps": 2.0, "wind": wind}, space))
                out = self.path("vw_%s.vdb" % space)
                self.bake(src, out)
                for f in (1, 3):
                    g = self.grids(self.frame(out, f))
                    self.assertEqual(sorted(g), ["density", "velocity"])
                    v = g["velocity"]
                    self.assertEqual(v.valueTypeName, "vec3s")
                    self.assertEqual(v.vectorType, "contravariant relative")
                    self.assertEqual(v.gridClass, "unknown")
                    self.assertEqual(v.transform.voxelSize(), g["density"].transform.voxelSize())
                    self.assertGreater(v.activeVoxelCount(), g["density"].activeVoxelCount())
                    a, u, _ = self.active_arrays(self.frame(out, f))
                    active = a > 0
                    # Every density voxel has a velocity (the shell beyond is test_velocity_shell's).
                    self.assertTrue(np.all(np.linalg.norm(u[active], axis=-1) > 0))
                    err = np.linalg.norm(u[active] - np.array(wind), axis=-1) / np.linalg.norm(wind)
                    self.assertLess(err.max(), 0.05, "frame %d: velocity off the wind by %.3g" % (f, err.max()))

    def test_velocity_shell(self):
        wind = np.array([14.0, 3.0, -9.0])
        # One frame's motion |wind| / fps in voxels, rounded up: 3.4 -> 4; 17.0 -> 18, capped at 16.
        for fps, width in ((0.5, 4), (0.1, 16)):
            with self.subTest(fps=fps):
                src = self.write("vsh_%g.json" % fps, cloud({"frames": [1, 1], "fps": fps, "wind": list(wind)}))
                out = self.path("vsh_%g.vdb" % fps)
                self.bake(src, out)
                a, u, _ = self.active_arrays(self.frame(out, 1))
                density_on = a > 0
                velocity_on = np.linalg.norm(u, axis=-1) > 0  # the wind is never 0: active = nonzero
                self.assertTrue(np.array_equal(velocity_on, dilate_cube(density_on, width)),
                                "fps %g: the velocity is not the density dilated by %d voxels" % (fps, width))
                shell = velocity_on & ~density_on
                self.assertGreater(shell.sum(), density_on.sum() // 4)
                err = np.linalg.norm(u[shell] - wind, axis=-1) / np.linalg.norm(wind)
                self.assertLess(err.max(), 0.05, "fps %g: shell velocity off the wind by %.3g" % (fps, err.max()))

    def test_velocity_growth(self):
        growth = [30.0, 12.0, -8.0]
        radii, center = np.array([300.0, 160.0, 220.0]), np.array([0.0, 1000.0, 0.0])
        t = cloud({"frames": [1, 3], "fps": 1.0}, threshold={"boundary": 0.0, "falloff": 2.0})
        t["ellipsoids"] = [{"center": list(center), "radii": list(radii), "growth": growth}]
        src = self.write("vg.json", t)
        out = self.path("vg.vdb")
        self.bake(src, out)
        for f in (1, 3):
            a, u, lo = self.active_arrays(self.frame(out, f))
            r = radii + np.array(growth) * (f - 1)  # t = f − 1 s
            idx = np.argwhere(a > 0)
            p = (idx + lo) * VOXEL
            P = (p - center) / r
            want = P * np.array(growth)  # a point at offset d moves at ġ·d/r per axis
            got = u[tuple(idx.T)]
            self.assertLess(np.abs(got - want).max(), 1e-3 * max(map(abs, growth)), "frame %d" % f)
            # The shell beyond the density (3 voxels: 30 m/s over one frame at 1 fps, 10 m voxels)
            # carries the same expansion, extrapolated past the surface (|P_i| > 1 there).
            shell = np.argwhere((np.linalg.norm(u, axis=-1) > 0) & ~(a > 0))
            self.assertGreater(len(shell), 0)
            Ps = ((shell + lo) * VOXEL - center) / r
            self.assertLess(np.abs(u[tuple(shell.T)] - Ps * np.array(growth)).max(), 1e-3 * max(map(abs, growth)),
                            "frame %d: shell" % f)
            self.assertGreater(np.abs(Ps).max(), 1.0)
            for i in range(3):
                # Outward (inward for the shrinking z), and about growth_i near the surface on axis i.
                self.assertTrue(np.all(got[:, i] * P[:, i] * np.sign(growth[i]) >= 0))
                edge = np.abs(got[:, i]).max()
                self.assertTrue(0.9 * abs(growth[i]) <= edge <= abs(growth[i]) * 1.0001,
                                "frame %d axis %d: fastest %.4g, growth %.4g" % (f, i, edge, growth[i]))

        # A scene instance turned 90° about +y, scaled 2, moving, in a wind; its ellipsoid moves too.
        tmpl = cloud(None)
        tmpl["ellipsoids"] = [{"center": [0, 0, 0], "radii": [150, 80, 110], "velocity": [5, 0, 0]}]
        self.write("vg_tmpl.json", tmpl)
        scene = {"cloudbake": 1, "voxel_size": VOXEL,
                 "animation": {"frames": [1, 2], "fps": 1.0, "wind": [3, 0, 0]},
                 "clouds": [{"template": "vg_tmpl.json", "translate": [0, 1000, 0], "scale": 2, "rotate_y": 90,
                             "velocity": [0, 1, 0]}]}
        src = self.write("vs.json", scene)
        out = self.path("vs.vdb")
        self.bake(src, out)
        a, u, _ = self.active_arrays(self.frame(out, 2))
        # R_y(90°) maps local +x to world −z; scale 2 doubles the ellipsoid's own velocity.
        want = np.array([3.0, 1.0, -10.0])
        self.assertLess(np.abs(u[a > 0] - want).max(), 1e-4, "scene instance velocity")

    def test_velocity_options(self):
        src = self.write("vo.json", cloud({"frames": [1, 2], "fps": 4.0, "wind": [8, 0, 2]}))
        out = self.path("vo.vdb")
        self.bake(src, out, "--no-velocity")
        self.assertEqual(sorted(self.grids(self.frame(out, 2))), ["density"])
        with_v = self.path("vo_v.vdb")
        self.bake(src, with_v)
        # The density is the same with or without the velocity beside it.
        a0, _, g0 = density(self.frame(out, 2))
        a1, _, _ = density(self.frame(with_v, 2))
        self.assertTrue(np.array_equal(a0, a1))
        # A still bake has none; --no-velocity on it is harmless (the same bytes).
        still = self.write("still.json", cloud(None))
        self.bake(still, self.path("s1.vdb"))
        self.bake(still, self.path("s2.vdb"), "--no-velocity")
        self.assertEqual(sorted(self.grids(self.path("s1.vdb"))), ["density"])
        with open(self.path("s1.vdb"), "rb") as f1, open(self.path("s2.vdb"), "rb") as f2:
            self.assertEqual(f1.read(), f2.read())
        # .nvdb: two grids in one segment, density first, then the Vec3f velocity.
        self.bake(src, self.path("vo.nvdb"))
        with open(self.frame(self.path("vo.nvdb"), 1), "rb") as f:
            data = f.read()
        self.assertEqual(int.from_bytes(data[12:14], "little"), 2, "grid count of the NanoVDB segment")
        self.assertIn(b"velocity", data)
        self.bake(src, self.path("vo_n.nvdb"), "--no-velocity")
        with open(self.frame(self.path("vo_n.nvdb"), 1), "rb") as f:
            self.assertEqual(int.from_bytes(f.read()[12:14], "little"), 1)
        if not ARGS.cloudrender:
            self.skipTest("no cloudrender given")
        # cloudrender picks density beside the velocity, and refuses the vector grid by name.
        frame = self.frame(with_v, 2)
        for path in (frame, self.frame(self.path("vo.nvdb"), 2)):
            p = subprocess.run([ARGS.cloudrender, path, "-o", self.path("vo.png"), "--res", "48x32"],
                               capture_output=True, text=True, timeout=300)
            self.assertEqual(p.returncode, 0, p.stderr)
        p = subprocess.run([ARGS.cloudrender, frame, "-o", self.path("vv.png"), "--res", "48x32", "--grid", "velocity"],
                           capture_output=True, text=True, timeout=300)
        self.assertNotEqual(p.returncode, 0)
        self.assertIn("velocity", p.stderr)
        self.assertRegex(p.stderr, r"vec3s|vector|not a float")
        self.assertFalse(os.path.exists(self.path("vv.png")))

    def test_files(self):
        src = self.write("f.json", cloud({"frames": [1, 48], "fps": 30, "wind": [10, 0, 0]}))
        out = self.path("seq.vdb")
        p = subprocess.run([ARGS.cloudbake, src, "-o", out, "--frames", "9-11"], capture_output=True, text=True, timeout=300)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertEqual(sorted(os.listdir(self.tmp)), ["f.json", "seq_0009.vdb", "seq_0010.vdb", "seq_0011.vdb"])
        self.assertEqual(len(re.findall(r"^cloudbake: wrote .*seq_00(09|10|11)\.vdb: .*, t [0-9.]+ s\)$", p.stderr, re.M)), 3,
                         p.stderr)
        for f in (9, 10, 11):
            g = vdb.readAll(self.frame(out, f))[0][0]
            self.assertEqual(g["cloudbake_frame"], f)
            self.assertAlmostEqual(g["cloudbake_time"], (f - 1) / 30.0, places=12)
            self.assertEqual(g["cloudbake_fps"], 30.0)
        # A still template with --frames: only the ellipsoids' velocity and growth move it.
        still = cloud()
        still["ellipsoids"][0]["velocity"] = [40, 0, 0]
        src = self.write("still.json", still)
        self.bake(src, self.path("still.vdb"), "--frames", "1-2")
        c1, c2 = centroid(self.path("still_0001.vdb")), centroid(self.path("still_0002.vdb"))
        self.assertGreater(c2[0] - c1[0], 0.3 * 40 / 24.0, "the default fps is 24: %s → %s" % (c1, c2))
        # Without any motion a still template's frames are the same cloud.
        src = self.write("frozen.json", cloud())
        self.bake(src, self.path("frozen.vdb"), "--frames", "1-2")
        a1, _, _ = density(self.path("frozen_0001.vdb"))
        a2, _, _ = density(self.path("frozen_0002.vdb"))
        self.assertTrue(np.array_equal(a1, a2))

    def test_scene(self):
        """A scene's animation section moves every cloud with the wind, a placed cloud's
        `velocity` on top; the instance boxes in the metadata follow."""
        self.write("t.json", cloud())
        scene = {"cloudbake": 1, "voxel_size": 20,
                 "clouds": [{"template": "t.json", "translate": [-3000, 0, 0]},
                            {"template": "t.json", "translate": [3000, 0, 0], "velocity": [0, 0, 30]}],
                 "animation": {"frames": [1, 3], "fps": 0.5, "wind": [10, 0, 0]}}
        self.bake(self.write("s.json", scene), self.path("s.vdb"))

        def boxes(f):
            g = vdb.readAll(self.frame(self.path("s.vdb"), f))[0][0]
            return [list(map(float, b.split())) for b in g["cloudbake_instance_boxes"].split(";") if b]

        b1, b3 = boxes(1), boxes(3)
        dt = 4.0  # frames 1 → 3 at 0.5 fps
        for k, want in [(0, [10 * dt, 0, 0]), (1, [10 * dt, 0, 30 * dt])]:
            moved = [b3[k][i] - b1[k][i] for i in range(3)]
            self.assertTrue(all(abs(m - w) < 1e-6 for m, w in zip(moved, want)), "cloud %d moved %s, expected %s" % (k, moved, want))

    def test_errors(self):
        cases = [
            ("negative fps", cloud({"fps": -24}), r"bad\.json:1:\d+: /animation/fps: found -24, expected a number in \(0, 1000\]", 2),
            ("zero fps", cloud({"fps": 0}), r"/animation/fps: found 0", 2),
            ("first > last", cloud({"frames": [10, 3]}), r"/animation/frames: found \[10, 3\], expected \[first, last\] with first <= last", 2),
            ("fractional frame", cloud({"frames": [1.5, 3]}), r"/animation/frames/0: found 1.5, expected an integer", 2),
            ("negative frame", cloud({"frames": [-1, 3]}), r"/animation/frames/0: found -1", 2),
            ("non-finite wind", json.dumps(cloud({"wind": [0, 0, 0]})).replace("[0, 0, 0]", "[1e400, 0, 0]"),
             r"bad\.json:1:\d+: .*1e400", 2),
            ("wind too fast", cloud({"wind": [0, 2e6, 0]}), r"/animation/wind/1: found 2000000(\.0)?, expected a number in \[-1e0?6, 1e0?6\]", 2),
            ("negative evolution", cloud({"evolution": -1}), r"/animation/evolution: found -1", 2),
            ("unknown key", cloud({"fpss": 24}), r"/animation/fpss: unknown field \"fpss\"; did you mean \"fps\"\?", 2),
            ("bad velocity", cloud(None, ellipsoids=[{"center": [0, 0, 0], "radii": [1, 1, 1], "velocity": [1, 2]}]),
             r"/ellipsoids/0/velocity: found .*expected an array of 3 numbers", 2),
            ("bad growth", cloud(None, ellipsoids=[{"center": [0, 0, 0], "radii": [1, 1, 1], "growth": [0, "x", 0]}]),
             r"/ellipsoids/0/growth/1: found", 2),
            ("ten million frames", cloud({"frames": [1, 10000000]}),
             r"bad\.json:1:\d+: /animation/frames: 10000000 frames, refused: at most 100000 frames per run", 4),
        ]
        for what, doc, pattern, code in cases:
            with self.subTest(what):
                folder = self.path(what.replace(" ", "_"))
                os.mkdir(folder)
                src = os.path.join(folder, "bad.json")
                with open(src, "w") as f:
                    f.write(doc if isinstance(doc, str) else json.dumps(doc))
                p = subprocess.run([ARGS.cloudbake, src, "-o", os.path.join(folder, "out.vdb")], capture_output=True,
                                   text=True, timeout=120)
                self.assertEqual(p.returncode, code, p.stderr)
                self.assertRegex(p.stderr, "^cloudbake: .*" + pattern)
                self.assertEqual(os.listdir(folder), ["bad.json"], "%s: something was written" % what)
        # A scene: its animation section and a placed cloud's velocity are read the same way.
        self.write("t.json", cloud())
        scene = {"cloudbake": 1, "clouds": [{"template": "t.json", "velocity": [1, 2, 3, 4]}], "animation": {}}
        p = subprocess.run([ARGS.cloudbake, self.write("s.json", scene), "-o", self.path("s.vdb")], capture_output=True, text=True)
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertRegex(p.stderr, r"s\.json:1:\d+: /clouds/0/velocity: found .*expected an array of 3 numbers")
        src = self.write("ok.json", cloud())
        for flags, pattern, code in [
            (["--frames", "5-2"], r"--frames 5-2: the first frame is after the last", 2),
            (["--frames", "x"], r"--frames x: \"x\" is not a frame number", 2),
            (["--frames", "1-10000000"], r"--frames 1-10000000: 10000000 frames, refused", 4),
            (["--frames", "1-3", "--variations", "2"], r"--frames with --variations", 2),
        ]:
            with self.subTest(flags=flags):
                before = sorted(os.listdir(self.tmp))
                p = subprocess.run([ARGS.cloudbake, src, "-o", self.path("o.vdb"), *flags], capture_output=True, text=True)
                self.assertEqual(p.returncode, code, p.stderr)
                self.assertRegex(p.stderr, "^cloudbake: " + pattern)
                self.assertEqual(sorted(os.listdir(self.tmp)), before)
        # An animated template with --variations is refused too.
        src = self.write("anim.json", cloud({"frames": [1, 2]}))
        p = subprocess.run([ARGS.cloudbake, src, "-o", self.path("o.vdb"), "--variations", "2"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("--variations with an animated template", p.stderr)

    def test_output_fault(self):
        """A sequence whose frames cannot be written (a file-size limit below one frame): exit 5,
        no file at all (no partial frame, no temporary file), and the message lists the frames
        missing."""
        import resource

        def small_fsize():
            resource.setrlimit(resource.RLIMIT_FSIZE, (50_000, 50_000))
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

        src = self.write("full.json", cloud({"frames": [1, 6], "wind": [5, 0, 0]}))
        folder = self.path("full")
        os.mkdir(folder)
        p = subprocess.run([ARGS.cloudbake, src, "-o", os.path.join(folder, "c.vdb")], capture_output=True, text=True,
                           timeout=300, preexec_fn=small_fsize)
        self.assertEqual(p.returncode, 5, p.stderr)
        self.assertRegex(p.stderr, r"write failed.*\(frames written: none; missing: 1-6\)")
        self.assertEqual(os.listdir(folder), [])

    def test_interrupt(self):
        # Enough frames of a small-voxel cloud that SIGINT lands in the middle of the sequence.
        src = self.write("long.json", cloud({"frames": [1, 400], "fps": 24, "wind": [5, 0, 0], "evolution": 0.2},
                                            voxel_size=6.0))
        folder = self.path("out")
        os.mkdir(folder)
        out = os.path.join(folder, "c.vdb")
        p = subprocess.Popen([ARGS.cloudbake, src, "-o", out, "--quiet", "--threads", "2"], stderr=subprocess.PIPE, text=True)
        deadline = time.time() + 300
        while time.time() < deadline and p.poll() is None:
            if len([n for n in os.listdir(folder) if n.endswith(".vdb") and n.startswith("c_")]) >= 3:
                break
            time.sleep(0.02)
        self.assertIsNone(p.poll(), "the sequence ended before it could be interrupted")
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
        self.assertEqual(p.returncode, 130, err)
        names = sorted(os.listdir(folder))
        self.assertTrue(all(re.fullmatch(r"c_\d{4}\.vdb", n) for n in names), "leftovers: %s" % names)
        written = [int(n[2:6]) for n in names]
        self.assertGreaterEqual(len(written), 3)
        for n in names:  # every file left is a complete grid
            g = vdb.readAll(os.path.join(folder, n))[0][0]
            self.assertEqual(g["cloudbake_frame"], int(n[2:6]))
            self.assertGreater(g.activeVoxelCount(), 1000)
        m = re.search(r"^cloudbake: interrupted: frames written: (.*); missing: (.*)$", err, re.M)
        self.assertIsNotNone(m, err)

        def expand(text):
            out = set()
            for part in text.split(", "):
                a, _, b = part.partition("-")
                out.update(range(int(a), int(b or a) + 1))
            return out

        self.assertEqual(expand(m.group(1)), set(written), err)
        self.assertEqual(expand(m.group(2)), set(range(1, 401)) - set(written), err)


    def test_render(self):
        if not ARGS.cloudrender:
            self.skipTest("no cloudrender given")
        from OpenImageIO import ImageInput
        src = self.write("r.json", cloud({"frames": [1, 3], "fps": 0.1, "wind": [20, 0, 0]}))
        self.bake(src, self.path("r.vdb"))
        p = subprocess.run([ARGS.cloudrender, self.path("r_####.vdb"), "-o", self.path("img_####.png"), "--res", "96x64",
                            "--shadows", "off", "--transparent"], capture_output=True, text=True, timeout=300)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertRegex(p.stderr, r"rendered 3 frames .*img_0001\.png \.\.\. .*img_0003\.png")
        cols = []
        for f in (1, 2, 3):
            inp = ImageInput.open(self.path("img_%04d.png" % f))
            px = inp.read_image("float")
            inp.close()
            cloud_mask = px[:, :, 3] > 0.05
            self.assertGreater(cloud_mask.sum(), 50, "frame %d shows no cloud" % f)
            cols.append(np.nonzero(cloud_mask.any(axis=0))[0].mean())
        # One camera: the cloud, drifting +x by 200 m a frame, moves right across the image.
        self.assertLess(cols[0] + 2, cols[1])
        self.assertLess(cols[1] + 2, cols[2])
        # --frames picks frames; a missing frame, a single-file output and --export-pov are refused.
        p = subprocess.run([ARGS.cloudrender, self.path("r_####.vdb"), "-o", self.path("sub_####.png"), "--frames", "2-3",
                            "--quiet"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertTrue(os.path.exists(self.path("sub_0002.png")) and not os.path.exists(self.path("sub_0001.png")))
        for flags, code, pattern in [(["-o", self.path("one.png")], 2, r"expected an output pattern with #"),
                                     (["-o", self.path("m_####.png"), "--frames", "3-4"], 3, r"r_0004\.vdb"),
                                     (["--export-pov", self.path("x.pov"), "-o", self.path("x_##.png")], 2, r"--export-pov"),
                                     ]:
            with self.subTest(flags=flags):
                p = subprocess.run([ARGS.cloudrender, self.path("r_####.vdb"), *flags], capture_output=True, text=True)
                self.assertEqual(p.returncode, code, p.stderr)
                self.assertRegex(p.stderr, pattern)
        self.assertFalse(any(n.startswith(("one", "x_", "x.")) for n in os.listdir(self.tmp)))


def main():
    global ARGS
    ARGS = ctest_unittest.parse(["cloudbake"], ["cloudrender"])
    return ctest_unittest.main(ARGS.tests)


if __name__ == "__main__":
    sys.exit(main())
