#!/usr/bin/python3
"""Bake variations of a template in a loop with the cloudbake Python module and put their
renders side by side in one picture (docs/python.md).

    PYTHONPATH=build/python scripts/python-variations.py [TEMPLATE] [-o OUT.png]
        [--seeds 1-5] [--voxel-size 16] [--tile 240x200] [--threads 0]

Each seed is one bake (eq. 2.50-2.55 redraw the template's ellipsoids) and one render,
framed alike: the same camera for every tile, from the union of the grids' boxes, so the
sizes compare. Nothing is written but OUT.png.
"""
import argparse
import os
import sys
import time

import numpy as np

import cloudbake

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("template", nargs="?", default=os.path.join(ROOT, "examples", "cumulus_mediocris.json"))
    ap.add_argument("-o", "--output", default=os.path.join(ROOT, "docs", "images", "python_variations.png"))
    ap.add_argument("--seeds", default="1-5", help="first-last")
    ap.add_argument("--voxel-size", type=float, default=16.0)
    ap.add_argument("--tile", default="240x200", help="WxH of each render")
    ap.add_argument("--threads", type=int, default=0)
    a = ap.parse_args()
    first, last = (int(s) for s in a.seeds.split("-"))
    w, h = (int(v) for v in a.tile.split("x"))

    t0 = time.perf_counter()
    grids = []
    for seed in range(first, last + 1):
        grid = cloudbake.bake(a.template, voxel_size=a.voxel_size, seed=seed, threads=a.threads)
        grids.append(grid)
        print("seed %d: %d active voxels, index box %s" % (seed, grid.active_voxel_count, grid.active_bbox))

    # One camera for all: framed on the union of the boxes (in metres), from +z, as
    # cloudrender frames a grid by default.
    lo = np.min([np.array(g.active_bbox[0]) for g in grids], axis=0) * a.voxel_size
    hi = np.max([np.array(g.active_bbox[1]) for g in grids], axis=0) * a.voxel_size
    centre = (lo + hi) / 2
    extent = max(hi[0] - lo[0], (hi[1] - lo[1]) * w / h)
    distance = 1.1 * extent / (2 * np.tan(np.radians(15)) * w / h) + (hi[2] - lo[2]) / 2
    camera = [float(centre[0]), float(centre[1]), float(centre[2] + distance)]
    tiles = [cloudbake.render(g, res=(w, h), camera=camera, look_at=[float(c) for c in centre], fov=30.0,
                              threads=a.threads) for g in grids]
    gap = np.ones((h, 4, 4), np.float32)  # a white line between the tiles
    strip = np.concatenate(sum(([t, gap] for t in tiles), [])[:-1], axis=1)
    cloudbake.write_image(strip, a.output)
    print("wrote %s: %d variations, %dx%d, in %.1f s" % (a.output, len(tiles), strip.shape[1], strip.shape[0],
                                                          time.perf_counter() - t0))


if __name__ == "__main__":
    sys.exit(main())
