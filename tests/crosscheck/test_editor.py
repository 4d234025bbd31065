#!/usr/bin/python3
"""The cloud editor in a real Blender (editor_checks.py inside it), then the grid it baked
checked here with pyopenvdb: its active voxels lie inside the exported ellipsoids' boxes
(y-up metres, one voxel of slack) and fill most of the box of their union.
    test_editor.py --blender BLENDER --cloudbake CLOUDBAKE --cloudrender CLOUDRENDER --examples DIR --work DIR
Exit 0 / 1, or 77 (CTest: skipped) without Blender.
"""
import argparse
import glob
import json
import os
import shutil
import subprocess
import sys

import pyopenvdb as vdb

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--cloudbake", required=True)
    ap.add_argument("--cloudrender", required=True)
    ap.add_argument("--examples", required=True)
    ap.add_argument("--work", required=True)
    a = ap.parse_args()
    if not shutil.which(a.blender):
        print("no blender: skipped")
        return 77
    shutil.rmtree(a.work, ignore_errors=True)
    os.makedirs(a.work)
    examples = sorted(p for p in glob.glob(os.path.join(a.examples, "*.json"))
                      if any(json.load(open(p)).get(k) is not None for k in ("ellipsoids", "meshes")))
    job = {"python_dir": os.path.normpath(os.path.join(HERE, "..", "..", "python")),
           "cloudbake": os.path.abspath(a.cloudbake), "cloudrender": os.path.abspath(a.cloudrender), "examples": examples, "work": a.work,
           "results": os.path.join(a.work, "results.json")}
    with open(os.path.join(a.work, "job.json"), "w") as f:
        json.dump(job, f)
    p = subprocess.run([a.blender, "-b", "--factory-startup", "--python-exit-code", "1", "-P",
                        os.path.join(HERE, "editor_checks.py"), "--", os.path.join(a.work, "job.json")],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, universal_newlines=True, timeout=600)
    print(p.stdout[-6000:])
    failed = p.returncode != 0
    if os.path.exists(job["results"]):
        for name, outcome, detail in json.load(open(job["results"])):
            print("%-70s %s" % (name, outcome))
            if outcome != "ok":
                print(detail)
    else:
        failed = True
        print("editor_checks.py wrote no results")
    baked = os.path.join(a.work, "bake.json")
    if os.path.exists(baked):
        info = json.load(open(baked))
        grid = vdb.read(info["vdb"], "density")
        voxel = grid.transform.voxelSize()[0]
        lo_i, hi_i = grid.evalActiveVoxelBoundingBox()
        lo = grid.transform.indexToWorld(lo_i)
        hi = grid.transform.indexToWorld(hi_i)
        boxes = [[(c - r) for c, r in zip(e["center"], e["radii"])] + [(c + r) for c, r in zip(e["center"], e["radii"])]
                 for e in info["ellipsoids"]]
        ulo = [min(b[k] for b in boxes) for k in range(3)]
        uhi = [max(b[k + 3] for b in boxes) for k in range(3)]
        print("baked active box %s .. %s; ellipsoids' box %s .. %s (voxel %g)" % (lo, hi, ulo, uhi, voxel))
        for k in range(3):
            if lo[k] < ulo[k] - voxel or hi[k] > uhi[k] + voxel:
                failed = True
                print("FAIL: axis %d: active voxels outside the ellipsoids' box" % k)
            if (hi[k] - lo[k]) < 0.5 * (uhi[k] - ulo[k]):
                failed = True
                print("FAIL: axis %d: the active box covers under half of the ellipsoids' box" % k)
    else:
        failed = True
        print("no bake.json: the bake test did not run")
    # The template of an ellipsoid and a mesh: the grid lies within the union of the two
    # shapes' boxes and reaches into each of them.
    baked = os.path.join(a.work, "bake_mesh.json")
    if os.path.exists(baked):
        info = json.load(open(baked))
        grid = vdb.read(info["vdb"], "density")
        voxel = grid.transform.voxelSize()[0]
        lo_i, hi_i = grid.evalActiveVoxelBoundingBox()
        lo, hi = grid.transform.indexToWorld(lo_i), grid.transform.indexToWorld(hi_i)
        e = info["ellipsoids"][0]
        elo = [c - r for c, r in zip(e["center"], e["radii"])]
        ehi = [c + r for c, r in zip(e["center"], e["radii"])]
        mlo, mhi = info["mesh_box"]
        print("mesh template: active box %s .. %s; ellipsoid %s .. %s; mesh %s .. %s" % (lo, hi, elo, ehi, mlo, mhi))
        for k in range(3):
            if lo[k] < min(elo[k], mlo[k]) - voxel or hi[k] > max(ehi[k], mhi[k]) + voxel:
                failed = True
                print("FAIL: mesh template, axis %d: active voxels outside both shapes' boxes" % k)
        # The mesh reaches furthest in -x, the ellipsoid in +x: the grid spans both.
        if lo[0] > mlo[0] + 0.25 * (mhi[0] - mlo[0]) or hi[0] < ehi[0] - 0.5 * e["radii"][0]:
            failed = True
            print("FAIL: mesh template: the grid does not cover both the mesh and the ellipsoid along x")
    else:
        failed = True
        print("no bake_mesh.json: the mesh template test did not run")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
