#!/usr/bin/python3
"""Skies from a weather map: the coverage a baked grid shows from above follows the map.

Coverage seen from above: the fraction of voxel columns (x, z) of the area holding any density.
Each test writes its maps with OpenImageIO, bakes coarsely and reads the grid with pyopenvdb.

    weather_test.py --cloudbake B --examples DIR [Weather.test_NAME]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np
import OpenImageIO as oiio
import pyopenvdb as vdb

ARGS = None
AREA = (-15000.0, -15000.0, 15000.0, 15000.0)  # x0, z0, x1, z1


def write_map(path, red, green=None):
    """A map image [row = z from area min, column = x]; 8-bit PNG or float EXR by extension."""
    h, w = red.shape
    rgb = np.zeros((h, w, 3), np.float32)
    rgb[..., 0] = red
    if green is not None:
        rgb[..., 1] = green
    out = oiio.ImageOutput.create(path)
    out.open(path, oiio.ImageSpec(w, h, 3, oiio.FLOAT if path.endswith(".exr") else oiio.UINT8))
    out.write_image(rgb)
    out.close()


def columns(path):
    """Covered columns over AREA, [z, x] at the grid's voxel lattice, and the voxel size."""
    g = vdb.read(path, "density")
    vs = g.transform.voxelSize()[0]
    x0, z0, x1, z1 = AREA
    i = np.arange(int(np.ceil(x0 / vs)), int(np.floor(x1 / vs)) + 1)
    k = np.arange(int(np.ceil(z0 / vs)), int(np.floor(z1 / vs)) + 1)
    cov = np.zeros((len(k), len(i)), bool)
    if g.activeVoxelCount():
        (a0, b0, c0), (a1, b1, c1) = g.evalActiveVoxelBoundingBox()
        a = np.zeros((a1 - a0 + 1, b1 - b0 + 1, c1 - c0 + 1), np.float32)
        g.copyToArray(a, ijk=(a0, b0, c0))
        ii, kk = np.nonzero((a > 0).any(axis=1))
        ii, kk = ii + a0 - i[0], kk + c0 - k[0]
        keep = (ii >= 0) & (ii < len(i)) & (kk >= 0) & (kk < len(k))
        cov[kk[keep], ii[keep]] = True
    return cov, i * vs, k * vs


def map_at(red, xs, zs):
    """The map's value at each column (nearest pixel: a pixel is one constant cell)."""
    h, w = red.shape
    x0, z0, x1, z1 = AREA
    px = np.clip(np.floor((xs - x0) / (x1 - x0) * w).astype(int), 0, w - 1)
    pz = np.clip(np.floor((zs - z0) / (z1 - z0) * h).astype(int), 0, h - 1)
    return red[pz][:, px]


def regions(n_z, n_x):
    """Regions of a tenth of the area or more: ten strips along x, ten along z, the quadrants, the whole."""
    out = []
    for q in range(10):
        out.append(("x strip %d" % q, slice(None), slice(q * n_x // 10, (q + 1) * n_x // 10)))
        out.append(("z strip %d" % q, slice(q * n_z // 10, (q + 1) * n_z // 10), slice(None)))
    for a in range(2):
        for b in range(2):
            out.append(("quadrant %d%d" % (a, b), slice(a * n_z // 2, (a + 1) * n_z // 2), slice(b * n_x // 2, (b + 1) * n_x // 2)))
    out.append(("whole", slice(None), slice(None)))
    return out


def read_bytes(path):
    with open(path, "rb") as f:
        return f.read()


class Weather(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name

    def tearDown(self):
        self.tmp.cleanup()

    def scene(self, weather, name="sky.json", voxel=60):
        doc = {"cloudbake": 1, "voxel_size": voxel,
               "weather": dict({"area": {"min": list(AREA[:2]), "max": list(AREA[2:])},
                                "templates": [os.path.join(ARGS.examples, "cumulus_humilis.json")]}, **weather)}
        path = os.path.join(self.dir, name)
        with open(path, "w") as f:
            json.dump(doc, f)
        return path

    def bake(self, scene, out="sky.vdb", *flags):
        path = os.path.join(self.dir, out)
        r = subprocess.run([ARGS.cloudbake, scene, "-o", path] + [str(f) for f in flags], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("weather: placed", r.stderr)
        return path

    def check_follows(self, red, green=None, templates=None):
        write_map(os.path.join(self.dir, "map.png"), red, green)
        red = np.round(red * 255) / 255  # as the PNG stores it
        w = {"map": "map.png", "seed": 4}
        if templates:
            w["templates"] = templates
        cov, xs, zs = columns(self.bake(self.scene(w)))
        target = map_at(red, xs, zs)
        self.assertEqual(int((cov & (target == 0)).sum()), 0, "columns with density where the map is 0")
        for name, sz, sx in regions(*cov.shape):
            c, t = cov[sz, sx].mean(), target[sz, sx].mean()
            self.assertLessEqual(abs(c - t), 0.1, "%s: coverage %.3f, map %.3f" % (name, c, t))
        return cov

    def test_coverage_follows_gradient(self):
        u = (np.arange(32) + 0.5) / 32
        red = np.tile(np.where(u < 0.125, 0.0, 0.1 + 0.6 * u), (32, 1))  # clear in the west, 0.7 in the east
        cov = self.check_follows(red)
        self.assertGreater(cov[:, -cov.shape[1] // 5:].mean(), cov[:, cov.shape[1] // 5:2 * cov.shape[1] // 5].mean() + 0.2)

    def test_coverage_follows_island(self):
        u = (np.arange(48) + 0.5) / 48
        x, z = np.meshgrid(u - 0.5, u - 0.6)
        red = np.where(np.hypot(x, z * 1.3) < 0.3, 0.65, 0.0)  # land under cloud, sea clear
        self.check_follows(red)

    def test_procedural_coverage(self):
        for coverage in (0.2, 0.5):
            cov, _, _ = columns(self.bake(self.scene({"coverage": coverage, "feature_size": 12000, "seed": 2})))
            self.assertLessEqual(abs(cov.mean() - coverage), 0.1, "coverage %.3f for %.2f" % (cov.mean(), coverage))
        cov0, _, _ = columns(self.bake(self.scene({"coverage": 0.0})))
        self.assertEqual(int(cov0.sum()), 0)

    def test_deterministic(self):
        u = (np.arange(16) + 0.5) / 16
        write_map(os.path.join(self.dir, "map.png"), np.tile(0.5 * u, (16, 1)))
        scene = self.scene({"map": "map.png", "seed": 9})
        a = read_bytes(self.bake(scene, "a.vdb", "--threads", 1))
        b = read_bytes(self.bake(scene, "b.vdb", "--threads", 2))
        self.assertEqual(a, b, "the same seed baked on 1 and 2 threads differs")
        c = read_bytes(self.bake(scene, "c.vdb", "--seed", 1))
        self.assertNotEqual(a, c, "another seed gives the same sky")

    def test_type_channel_selects_templates(self):
        u = (np.arange(16) + 0.5) / 16
        write_map(os.path.join(self.dir, "map.png"), np.full((16, 16), 0.3), np.tile((u >= 0.5).astype(float), (16, 1)))
        hum, con = (os.path.join(ARGS.examples, n) for n in ("cumulus_humilis.json", "cumulus_congestus.json"))
        scene = self.scene({"map": "map.png", "templates": [hum, con]})
        r = subprocess.run([ARGS.cloudbake, scene, "--print-instances"], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        inst = json.loads(r.stdout)["instances"]
        left = [i["template"] for i in inst if i["translate"][0] < 0]
        right = [i["template"] for i in inst if i["translate"][0] >= 0]
        self.assertGreater(len(left), 5)
        self.assertGreater(len(right), 5)
        self.assertEqual(set(left), {hum}, "type 0 (the left half) picked another template")
        self.assertEqual(set(right), {con}, "type 1 (the right half) picked another template")


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--cloudbake", required=True)
    p.add_argument("--examples", required=True)
    ARGS, rest = p.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
