"""What the cloudrender integration tests share: the inputs they make (pyopenvdb grids,
odd transforms), image measures, and a test case that runs the real executables in a
temporary folder kept after a failure. `main()` parses the shared flags into ARGS."""
import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import numpy as np
import OpenImageIO as oiio
import pyopenvdb as vdb

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None  # set by main()


ARGS = None  # set by main()


def read_image(path):
    buf = oiio.ImageBuf(path)
    px = buf.get_pixels(oiio.FLOAT)
    if px is None or buf.has_error:
        raise AssertionError(f"cannot read {path}: {buf.geterror()}")
    return np.asarray(px), buf.spec()


def alpha_mask(path, threshold=0.1):
    px, _ = read_image(path)
    if px.shape[2] != 4:
        raise AssertionError(f"{path}: expected RGBA, found {px.shape[2]} channels")
    return px[..., 3] > threshold


def iou(a, b):
    union = (a | b).sum()
    return (a & b).sum() / union if union else 1.0


def centroid(mask):
    ys, xs = np.nonzero(mask)
    return xs.mean() + 0.5, ys.mean() + 0.5


# ----------------------------------------------------------------------------- grids

def fog_grid(name="density"):
    g = vdb.FloatGrid(0.0)
    g.name = name
    g.gridClass = vdb.GridClass.FOG_VOLUME
    return g


def fill_world_ellipsoid(grid, center, radii, rho=1.0):
    """Set every voxel of `grid` whose world position lies inside the ellipsoid to a smooth
    density ρ·(1 − r²), whatever the grid's transform."""
    xf = grid.transform
    corners = [(center[0] + sx * radii[0], center[1] + sy * radii[1], center[2] + sz * radii[2])
               for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    idx = np.array([xf.worldToIndex(c) for c in corners])
    lo = np.floor(idx.min(axis=0)).astype(int) - 1
    hi = np.ceil(idx.max(axis=0)).astype(int) + 1
    acc = grid.getAccessor()
    for i in range(lo[0], hi[0] + 1):
        for j in range(lo[1], hi[1] + 1):
            for k in range(lo[2], hi[2] + 1):
                w = xf.indexToWorld((i, j, k))
                r2 = sum(((w[a] - center[a]) / radii[a]) ** 2 for a in range(3))
                if r2 < 1.0:
                    acc.setValueOn((i, j, k), float(rho * (1.0 - r2)))


def odd_transform():
    """Non-uniform scale (0.9, 0.45, 0.7), a rotation about a tilted axis, a translation
    (row-vector matrix, as OpenVDB stores it)."""
    s = np.diag([0.9, 0.45, 0.7])
    a, b = 0.6, -0.45
    rz = np.array([[math.cos(a), math.sin(a), 0], [-math.sin(a), math.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, math.cos(b), math.sin(b)], [0, -math.sin(b), math.cos(b)]])
    m3 = s @ rz @ rx
    m = np.eye(4)
    m[:3, :3] = m3
    m[3, :3] = [120.0, -35.0, 14.0]
    return vdb.createLinearTransform(m.tolist())


def blob_cloud():
    """A small deterministic cloud: a few overlapping ellipsoids, voxel 1 m."""
    g = fog_grid()
    g.transform = vdb.createLinearTransform(voxelSize=1.0)
    for c, r, rho in (((0, 0, 0), (14, 7, 9), 1.0), ((8, 5, 2), (8, 7, 7), 0.9), ((-9, 3, -1), (7, 6, 6), 1.2)):
        fill_world_ellipsoid(g, c, r, rho)
    return g


# ----------------------------------------------------------------------------- cases




class RenderCliCase(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix=f"render_{self._testMethodName[5:]}_")

    def tearDown(self):
        # Kept after a failure, for a look at the images.
        if getattr(self._outcome, "success", True):
            shutil.rmtree(self.tmp, ignore_errors=True)
        else:
            print(f"(files kept in {self.tmp})")

    def path(self, name):
        return os.path.join(self.tmp, name)

    def tool(self, args, expect=0, timeout=120):
        """Run a program; with `expect` set, its exit status must be that."""
        p = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
        if expect is not None:
            self.assertEqual(p.returncode, expect,
                             f"{' '.join(map(str, args))}: exit status\nstderr: {p.stderr}")
        return p

    def render(self, vdb_path, out, *flags, expect=0):
        return self.tool([ARGS.cloudrender, vdb_path, "-o", out, "--quiet", *flags], expect=expect)



def main(description):
    global ARGS
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--cloudrender", required=True)
    ap.add_argument("--cloudbake", default="")
    ap.add_argument("--examples", default=os.path.join(HERE, "..", "..", "examples"))
    ap.add_argument("--golden", default=os.path.join(HERE, "golden"))
    ap.add_argument("--update-golden", action="store_true")
    ap.add_argument("tests", nargs="*", help="a class or Class.test_NAME (default: all)")
    ARGS = ap.parse_args()
    return ctest_unittest.main(ARGS.tests)
