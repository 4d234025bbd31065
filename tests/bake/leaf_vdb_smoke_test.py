#!/usr/bin/env python3
"""The lean .vdb writer from an executable without OpenVDB (leaf_vdb_smoke.cpp): the
executable needs no libopenvdb (readelf), and its files, full and half floats, read back with
pyopenvdb as the grid leaf_vdb_smoke.cpp describes."""
import os
import subprocess
import sys
import tempfile

import pyopenvdb as vdb


def expected():
    voxels = {}
    for i in range(40):
        o = (8 * i - 160, 4096 * (i % 3) - 4096, -8 * ((7 * i) % 23))
        for n in range(512):
            if i != 0 and (n + i) % 3 == 0:
                continue
            x, y, z = o[0] + n // 64, o[1] + (n // 8) % 8, o[2] + n % 8
            voxels[(x, y, z)] = 0.25 + ((31 * x + 17 * y + 7 * z) % 101) / 64.0
    return voxels


def main():
    smoke = sys.argv[1]
    needed = subprocess.run(["readelf", "-d", smoke], check=True, capture_output=True, text=True).stdout
    libs = [l for l in needed.splitlines() if "NEEDED" in l]
    if any("openvdb" in l.lower() for l in libs):
        print("leaf_vdb_smoke needs libopenvdb:\n" + "\n".join(libs))
        return 1
    want = expected()
    with tempfile.TemporaryDirectory() as d:
        for half in (False, True):
            path = os.path.join(d, "smoke_half.vdb" if half else "smoke.vdb")
            subprocess.run([smoke, path] + (["half"] if half else []), check=True)
            grid = vdb.read(path, "density")
            meta = grid.metadata
            checks = [
                (grid.gridClass, vdb.GridClass.FOG_VOLUME),
                (grid.activeVoxelCount(), len(want)),
                (grid.leafCount(), 41),
                (meta["cloudbake_name"], "smoke"),
                (meta["is_saved_as_half_float"], half),
                (tuple(grid.transform.voxelSize()), (0.5, 0.5, 0.5)),
                (meta["file_voxel_count"], len(want)),
            ]
            for got, exp in checks:
                if got != exp:
                    print(f"{path}: got {got!r}, expected {exp!r}")
                    return 1
            acc = grid.getConstAccessor()
            for ijk, v in want.items():
                got, on = acc.probeValue(ijk)
                if not on or got != v:
                    print(f"{path}: voxel {ijk} is {got} (active {on}), expected {v}")
                    return 1
            lo, hi = grid.evalActiveVoxelBoundingBox()
            if tuple(meta["file_bbox_min"]) != tuple(lo) or tuple(meta["file_bbox_max"]) != tuple(hi):
                print(f"{path}: file_bbox {meta['file_bbox_min']} {meta['file_bbox_max']}, grid {lo} {hi}")
                return 1
    print("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
