#!/usr/bin/python3
"""Cross-renderer check: cloudrender, Blender (Cycles) and POV-Ray put one cloud on the
same pixels.

For each case (a template baked with the real `cloudbake`, or a VDB given as is) and
each view (front, oblique, and cloudrender's default framing), render at 160x107:

  * cloudrender IN.vdb -o cr.png --transparent  [camera flags]
  * Blender: python/blender_render.py with the same flags (all views of one cloud in one
    Blender process, see blender_views.py), --transparent
  * POV-Ray: cloudrender IN.vdb --export-pov v.pov [same flags]; povray +Iv.pov +UA -D

and compare the alpha masks (alpha > 0.1) pairwise: intersection over union >= 0.9 and
mask bounding boxes within 2 pixels on every side; the summed alpha of each image (the
extinction, independent of the threshold) matches cloudrender's (OPACITY_TOL). It also
checks that Blender sees a
`density` grid and that the imported object's world bounding box is the baked grid's,
converted to z-up (see check_import).

Exit 0 when every check holds, 1 otherwise; the table of numbers is printed either way.
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import pngread  # noqa: E402

import pyopenvdb as vdb  # noqa: E402  (Debian's python3-openvdb)

RES = (160, 107)
FOV = 30.0
ALPHA_THRESHOLD = 0.1
MIN_IOU = 0.9            # issue 4: intersection over union of every pair
MAX_BBOX_DIFF = 2        # pixels, each side of the masks' bounding boxes
BBOX_TOL_VOXELS = 1e-3   # Blender's bounding box vs the expected one, in voxels
LEAF = 8                 # OpenVDB leaf size: Blender's bound_box is leaf-aligned
# Summed alpha against cloudrender's, relative. Measured here: Blender 0.998-1.002
# (16 samples); POV-Ray 1.020-1.041 (its adaptive media sampling, method 3 with 40-80
# samples per interval, and the 16-bit df3 quantize the optical depth).
OPACITY_TOL = {"blender": 0.02, "povray": 0.06}

failures = []


def fail(msg):
    failures.append(msg)
    print("FAIL: " + msg, flush=True)


def run(cmd, cwd=None, what=None):
    t0 = time.time()
    p = subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       universal_newlines=True)
    dt = time.time() - t0
    if p.returncode != 0:
        tail = [line for line in p.stdout.splitlines() if not line.startswith("Fra:")][-12:]
        raise RuntimeError("%s failed (exit %d): %s\n    %s" % (
            what or cmd[0], p.returncode, " ".join(cmd), "\n    ".join(tail)))
    return dt, p.stdout


def grid_info(path):
    """Active box of the density grid: index box, voxel size, world box of voxel centres."""
    grids = vdb.readAllGridMetadata(path)
    names = [g.name for g in grids]
    if "density" not in names:
        raise RuntimeError("%s: no density grid (grids: %s)" % (path, names))
    g = vdb.read(path, "density")
    (lo, hi) = g.evalActiveVoxelBoundingBox()
    vs = g.transform.voxelSize()
    if not (abs(vs[0] - vs[1]) < 1e-9 * vs[0] and abs(vs[0] - vs[2]) < 1e-9 * vs[0]):
        raise RuntimeError("%s: non-uniform voxels %s" % (path, vs))
    wlo = g.transform.indexToWorld(lo)
    whi = g.transform.indexToWorld(hi)
    return {"index_min": lo, "index_max": hi, "voxel": vs[0], "world_min": wlo,
            "world_max": whi, "active": g.activeVoxelCount(),
            "cloudbake": "cloudbake_version" in g.metadata,
            "translation": g.transform.indexToWorld((0, 0, 0))}


def views(info):
    """Camera flags per view, in the VDB's y-up world (metres)."""
    lo, hi = info["world_min"], info["world_max"]
    c = [0.5 * (a + b) for a, b in zip(lo, hi)]
    r = 0.5 * math.sqrt(sum((b - a) ** 2 for a, b in zip(lo, hi)))
    half_v = math.radians(FOV) / 2
    half_h = math.atan(math.tan(half_v) * RES[0] / RES[1])
    d = 1.15 * r / math.sin(min(half_v, half_h))
    fmt = lambda v: ",".join("%.4f" % x for x in v)  # noqa: E731
    oblique = [0.55, 0.35, 0.76]
    n = math.sqrt(sum(x * x for x in oblique))
    return {
        "front": ["--camera", fmt([c[0], c[1], c[2] + d]), "--look-at", fmt(c),
                  "--fov", "%g" % FOV],
        "oblique": ["--camera", fmt([c[i] + d * oblique[i] / n for i in range(3)]),
                    "--look-at", fmt(c), "--fov", "%g" % FOV],
        # No camera flags: every renderer frames the active box from +z by itself.
        "default": ["--fov", "%g" % FOV],
    }


def mask_stats(path):
    """(mask set, mask bbox or None, summed alpha) of an RGBA PNG."""
    w, h, c, rows = pngread.read_png(path)
    if (w, h) != RES:
        raise RuntimeError("%s: %dx%d, expected %dx%d" % (path, w, h, RES[0], RES[1]))
    if c not in (2, 4):
        raise RuntimeError("%s: no alpha channel (%d channels)" % (path, c))
    alpha = [[row[x * c + c - 1] for x in range(w)] for row in rows]
    m = {(x, y) for y in range(h) for x in range(w) if alpha[y][x] > ALPHA_THRESHOLD}
    total = sum(map(sum, alpha))
    if not m:
        return m, None, total
    xs = [p[0] for p in m]
    ys = [p[1] for p in m]
    return m, (min(xs), min(ys), max(xs), max(ys)), total


def compare(case, view, images):
    """Pairwise IoU and bounding-box differences; records failures; returns rows."""
    masks, totals = {}, {}
    for k, path in images.items():
        m, bb, totals[k] = mask_stats(path)
        masks[k] = (m, bb)
        if not m:
            fail("%s/%s: %s mask is empty" % (case, view, k))
        elif len(m) < 0.01 * RES[0] * RES[1]:
            fail("%s/%s: %s mask covers only %d pixels" % (case, view, k, len(m)))
        elif bb[0] == 0 or bb[1] == 0 or bb[2] == RES[0] - 1 or bb[3] == RES[1] - 1:
            fail("%s/%s: %s mask touches the image border (bbox %s)" % (case, view, k, bb))
    # Summed alpha = sum over pixels of 1 - exp(-tau): the same extinction kappa gives
    # the same total, independent of where the mask threshold falls.
    for k, tol in OPACITY_TOL.items():
        if k in totals and totals["cloudrender"] > 0:
            ratio = totals[k] / totals["cloudrender"]
            print("%s/%s: summed alpha %s / cloudrender = %.3f" % (case, view, k, ratio))
            if abs(ratio - 1.0) > tol:
                fail("%s/%s: %s's summed alpha is %.3f x cloudrender's (tolerance %.2f): "
                     "the extinction does not match kappa" % (case, view, k, ratio, tol))
    rows = []
    keys = list(images)
    for i in range(len(keys)):
        for j in range(i + 1, len(keys)):
            a, b = keys[i], keys[j]
            (ma, ba), (mb, bb_) = masks[a], masks[b]
            if not ma or not mb:
                continue
            iou = len(ma & mb) / len(ma | mb)
            dbb = max(abs(p - q) for p, q in zip(ba, bb_))
            ok = iou >= MIN_IOU and dbb <= MAX_BBOX_DIFF
            rows.append((case, view, "%s-%s" % (a, b), len(ma), len(mb), iou, dbb, ok))
            if not ok:
                fail("%s/%s %s vs %s: IoU %.3f (>= %.2f), bbox diff %d px (<= %d); "
                     "bboxes %s %s" % (case, view, a, b, iou, MIN_IOU, dbb, MAX_BBOX_DIFF,
                                       ba, bb_))
    return rows


def expected_blender_bbox(info):
    """World box Blender 3.4 reports for the imported object.

    Blender's bound_box of a volume is the box of the tree's leaf nodes in index space
    (from the first leaf's origin to the last leaf's origin + 7, measured here), mapped
    by the grid transform, then by the object: -1/2 voxel shift, R_x(+90) for cloudbake
    grids (VDB (x, y, z) -> Blender (x, -z, y)), scale 1.
    """
    vs = info["voxel"]
    t = info["translation"]
    lo = [math.floor(v / LEAF) * LEAF for v in info["index_min"]]
    hi = [math.floor(v / LEAF) * LEAF + LEAF - 1 for v in info["index_max"]]
    # The importer's default (half_voxel AUTO) shifts cloudbake grids only.
    shift = 0.5 if info["cloudbake"] else 0.0
    wlo = [t[i] + vs * (lo[i] - shift) for i in range(3)]
    whi = [t[i] + vs * (hi[i] - shift) for i in range(3)]
    if not info["cloudbake"]:
        return wlo, whi
    # (x, y, z) -> (x, -z, y): the z range flips sign.
    return [wlo[0], -whi[2], wlo[1]], [whi[0], -wlo[2], whi[1]]


def check_import(case, info, rep, kappa):
    imp = rep["import"]
    if "density" not in imp["grids"]:
        fail("%s: Blender sees grids %s, no density" % (case, imp["grids"]))
    elo, ehi = expected_blender_bbox(info)
    vs = info["voxel"]
    err = max(max(abs(a - b) for a, b in zip(elo, imp["world_bbox_min"])),
              max(abs(a - b) for a, b in zip(ehi, imp["world_bbox_max"]))) / vs
    print("%s: Blender world bbox %s .. %s, expected %s .. %s (max error %.2g voxel)"
          % (case, fmtv(imp["world_bbox_min"]), fmtv(imp["world_bbox_max"]), fmtv(elo),
             fmtv(ehi), err))
    if err > BBOX_TOL_VOXELS:
        fail("%s: imported object's world bbox is off by %.3g voxels" % (case, err))
    # The active voxels' centres (z-up) lie inside Blender's box, give or take the
    # half-voxel shift, and less than a leaf from each side.
    alo, ahi = list(info["world_min"]), list(info["world_max"])
    if info["cloudbake"]:
        alo, ahi = [alo[0], -ahi[2], alo[1]], [ahi[0], -alo[2], ahi[1]]
    bmin, bmax = imp["world_bbox_min"], imp["world_bbox_max"]
    for i in range(3):
        inside = bmin[i] <= alo[i] + (0.5 + 1e-6) * vs and ahi[i] <= bmax[i] + (0.5 + 1e-6) * vs
        near = alo[i] - bmin[i] < LEAF * vs and bmax[i] - ahi[i] < LEAF * vs
        if not (inside and near):
            fail("%s: active voxel centres %s..%s not inside Blender's box %s..%s within a "
                 "leaf on axis %d" % (case, fmtv(alo), fmtv(ahi), fmtv(bmin), fmtv(bmax), i))
    if imp["precision"] != "FULL":
        fail("%s: render precision %s, expected FULL" % (case, imp["precision"]))
    if abs(imp["density"] - kappa) > 1e-6 * kappa:
        fail("%s: density multiplier %g, expected kappa %g" % (case, imp["density"], kappa))
    if imp["density_attribute"] != "density":
        fail("%s: material reads %r, expected 'density'" % (case, imp["density_attribute"]))
    if info["cloudbake"] and abs(imp["rotation_euler"][0] - math.pi / 2) > 1e-6:
        fail("%s: cloudbake grid not rotated upright: %s" % (case, imp["rotation_euler"]))


def fmtv(v):
    return "(%s)" % ", ".join("%.1f" % x for x in v)


def run_case(args, case, rows, times):
    """Bake (or take) one cloud, render every view three ways, compare; records failures."""
    res = "%dx%d" % RES
    python_dir = os.path.abspath(args.python_dir)
    name, _, src = case.partition("=")
    src, _, voxel = src.partition("@")
    if src.endswith(".vdb"):
        vdb_path = os.path.abspath(src)
    else:
        vdb_path = os.path.join(args.work, name + ".vdb")
        cmd = [args.cloudbake, src, "-o", vdb_path, "--quiet"]
        if voxel:
            cmd += ["--voxel-size", voxel]
        times["cloudbake"] += run(cmd, what="cloudbake")[0]
    info = grid_info(vdb_path)
    print("%s: %s, %d active voxels, voxel %g m, world box %s .. %s"
          % (name, os.path.basename(vdb_path), info["active"], info["voxel"],
             fmtv(info["world_min"]), fmtv(info["world_max"])), flush=True)
    vs = views(info)
    common = ["--res", res, "--kappa", "%g" % args.kappa]
    images = {v: {} for v in vs}
    jobs = []
    for view, flags in vs.items():
        stem = os.path.join(args.work, "%s_%s" % (name, view))
        # cloudrender
        out = stem + "_cloudrender.png"
        times["cloudrender"] += run([args.cloudrender, vdb_path, "-o", out, "--transparent",
                                     "--threads", str(args.threads), "--quiet"]
                                    + common + flags, what="cloudrender")[0]
        images[view]["cloudrender"] = out
        # Blender: queued, one process per cloud below
        out = stem + "_blender.png"
        jobs.append([vdb_path, out, "--transparent", "--samples", str(args.samples),
                     "--threads", str(args.threads), "--tile", "32"] + common + flags)
        images[view]["blender"] = out
        # POV-Ray through cloudrender's exporter
        if not args.no_pov:
            pov = stem + ".pov"
            times["pov-export"] += run([args.cloudrender, vdb_path, "--export-pov", pov,
                                        "--transparent",
                                        "--quiet"] + common + flags,
                                       what="cloudrender --export-pov")[0]
            out = stem + "_povray.png"
            times["povray"] += run([args.povray, "+I" + os.path.basename(pov),
                                    "+O" + os.path.basename(out),
                                    "+W%d" % RES[0], "+H%d" % RES[1], "+UA", "-D",
                                    "+WT%d" % args.threads, "-V"],
                                   cwd=args.work, what="povray")[0]
            images[view]["povray"] = out
    spec = {"python_dir": python_dir, "jobs": jobs, "import": vdb_path,
            "report": os.path.join(args.work, name + "_blender.json")}
    spec_path = os.path.join(args.work, name + "_jobs.json")
    json.dump(spec, open(spec_path, "w"))
    times["blender"] += run([args.blender, "-b", "--factory-startup", "--python-exit-code",
                             "1", "-P", os.path.join(HERE, "blender_views.py"), "--",
                             spec_path], what="blender")[0]
    rep = json.load(open(spec["report"]))
    check_import(name, info, rep, args.kappa)
    for view in vs:
        rows += compare(name, view, images[view])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cloudbake", required=True)
    ap.add_argument("--cloudrender", required=True)
    ap.add_argument("--blender", default=shutil.which("blender") or "blender")
    ap.add_argument("--povray", default=shutil.which("povray") or "povray")
    ap.add_argument("--python-dir", default=os.path.join(HERE, "..", "..", "python"))
    ap.add_argument("--work", required=True, help="scratch folder (emptied first)")
    ap.add_argument("--case", action="append", required=True,
                    help="NAME=TEMPLATE.json[@VOXEL_SIZE] (baked) or NAME=FILE.vdb")
    ap.add_argument("--kappa", type=float, default=0.01)
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--no-pov", action="store_true", help="skip the POV-Ray leg")
    ap.add_argument("--keep", action="store_true", help="keep the work folder")
    args = ap.parse_args()

    for tool, path in (("blender", args.blender), ("povray", args.povray)):
        if tool == "povray" and args.no_pov:
            continue
        if not (os.path.isfile(path) and os.access(path, os.X_OK)) and not shutil.which(path):
            print("FAIL: %s not found (%s); scripts/install-deps.sh installs it" % (tool, path))
            return 1
    if os.path.isdir(args.work):
        shutil.rmtree(args.work)
    os.makedirs(args.work)
    rows, times = [], {"cloudbake": 0.0, "cloudrender": 0.0, "blender": 0.0,
                       "pov-export": 0.0, "povray": 0.0}
    t_start = time.time()
    for case in args.case:
        try:
            run_case(args, case, rows, times)
        except (RuntimeError, OSError, ValueError) as e:
            fail("%s: %s" % (case.partition("=")[0], e))
    print("\n%-10s %-8s %-22s %7s %7s %6s %5s %s" % ("cloud", "view", "pair", "px a",
                                                      "px b", "IoU", "dbb", "ok"))
    for r in rows:
        print("%-10s %-8s %-22s %7d %7d %6.3f %5d %s" % (r[0], r[1], r[2], r[3], r[4], r[5],
                                                        r[6], "yes" if r[7] else "NO"))
    print("\ntimes (s): " + ", ".join("%s %.1f" % kv for kv in times.items())
          + ", total %.1f" % (time.time() - t_start))
    if args.no_pov:
        print("note: POV-Ray leg skipped (--no-pov)")
    if not args.keep and not failures:
        shutil.rmtree(args.work)
    if failures:
        print("\n%d failure(s)" % len(failures))
        return 1
    print("\nall cross-renderer checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
