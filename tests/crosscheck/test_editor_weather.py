#!/usr/bin/python3
"""A sky painted in Blender: the editor's weather plane (editor/weather.py) baked headless in
a real Blender (editor_weather_checks.py), then its grid checked here with pyopenvdb: the
painted half (coverage 0.5, the image's top: cloudbake's −z) is covered 0.5 ± 0.1 seen from
above, the clear half has no density at all (so the image's rows land where cloudbake reads them).
    test_editor_weather.py --blender BLENDER --cloudbake CLOUDBAKE --examples DIR --work DIR
Exit 0 / 1, or 77 (CTest: skipped) without Blender.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pyopenvdb as vdb

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--cloudbake", required=True)
    ap.add_argument("--examples", required=True)
    ap.add_argument("--work", required=True)
    a = ap.parse_args()
    if not shutil.which(a.blender):
        print("no blender: skipped")
        return 77
    shutil.rmtree(a.work, ignore_errors=True)
    os.makedirs(a.work)
    job = {"python_dir": os.path.normpath(os.path.join(HERE, "..", "..", "python")),
           "cloudbake": os.path.abspath(a.cloudbake), "work": a.work,
           "template": os.path.join(os.path.abspath(a.examples), "cumulus_humilis.json")}
    with open(os.path.join(a.work, "job.json"), "w") as f:
        json.dump(job, f)
    p = subprocess.run([a.blender, "-b", "--factory-startup", "--python-exit-code", "1", "-P",
                        os.path.join(HERE, "editor_weather_checks.py"), "--", os.path.join(a.work, "job.json")],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, universal_newlines=True, timeout=600)
    if p.returncode != 0 or not os.path.exists(os.path.join(a.work, "weather.json")):
        print(p.stdout[-6000:])
        print("FAIL: the Blender side failed")
        return 1
    info = json.load(open(os.path.join(a.work, "weather.json")))
    g = vdb.read(info["vdb"], "density")
    vs = g.transform.voxelSize()[0]
    x0, z0, x1, z1 = info["area"]
    (i0, j0, k0), (i1, j1, k1) = g.evalActiveVoxelBoundingBox()
    arr = np.zeros((i1 - i0 + 1, j1 - j0 + 1, k1 - k0 + 1), np.float32)
    g.copyToArray(arr, ijk=(i0, j0, k0))
    cols = (arr > 0).any(axis=1)  # [i, k]
    ii, kk = np.nonzero(cols)
    zs = (kk + k0) * vs
    failed = False
    if (zs > 0).any():
        print("FAIL: %d columns with density in the clear half (z > 0, the image's bottom)" % int((zs > 0).sum()))
        failed = True
    ni = int(round((x1 - x0) / vs))
    nk = int(round((0 - z0) / vs))
    cov = len(set(zip(ii[(zs <= 0) & ((ii + i0) * vs >= x0) & ((ii + i0) * vs < x1)],
                      kk[(zs <= 0) & ((ii + i0) * vs >= x0) & ((ii + i0) * vs < x1)]))) / float(ni * nk)
    print("painted half: coverage %.3f (map 0.5); clear half: %d columns with density" % (cov, int((zs > 0).sum())))
    if abs(cov - 0.5) > 0.1:
        print("FAIL: the painted half's coverage %.3f is not 0.5 +- 0.1" % cov)
        failed = True
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
