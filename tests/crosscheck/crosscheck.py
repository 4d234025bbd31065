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

A unittest suite (one subTest per case, view, renderer or pair): exit 0 when every
check holds, 1 otherwise, 77 (CTest: skipped) when Blender or POV-Ray is missing; the
table of numbers is printed either way.
"""
import json
import math
import os
import shutil
import subprocess
import sys
import time
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import harness  # noqa: E402

import numpy as np  # noqa: E402
import pyopenvdb as vdb  # noqa: E402  (Debian's python3-openvdb)

RES = (160, 107)
FOV = 30.0
ALPHA_THRESHOLD = 0.1
MIN_IOU = 0.9            # least intersection over union of the masks, every pair of renderers
MAX_BBOX_DIFF = 2        # pixels, each side of the masks' bounding boxes
BBOX_TOL_VOXELS = 1e-3   # Blender's bounding box vs the expected one, in voxels
LEAF = 8                 # OpenVDB leaf size: Blender's bound_box is leaf-aligned
# Summed alpha against cloudrender's, relative. Measured here: Blender 0.998-1.002
# (16 samples); POV-Ray 1.020-1.041 (its adaptive media sampling, method 3 with 40-80
# samples per interval, and the 16-bit df3 quantize the optical depth).
OPACITY_TOL = {"blender": 0.02, "povray": 0.06}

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
    """(alpha mask, mask bbox (x0, y0, x1, y1) or None, summed alpha) of an RGBA PNG."""
    px = harness.read_image(path)
    h, w, c = px.shape
    if (w, h) != RES:
        raise RuntimeError("%s: %dx%d, expected %dx%d" % (path, w, h, RES[0], RES[1]))
    if c not in (2, 4):
        raise RuntimeError("%s: no alpha channel (%d channels)" % (path, c))
    alpha = px[:, :, c - 1].astype(np.float64)
    m = alpha > ALPHA_THRESHOLD
    total = float(alpha.sum())
    if not m.any():
        return m, None, total
    ys, xs = np.nonzero(m)
    return m, (int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())), total


def mask_problem(k, m, bb):
    """Why a renderer's mask is unusable, or None."""
    if bb is None:
        return "%s mask is empty" % k
    if m.sum() < 0.01 * RES[0] * RES[1]:
        return "%s mask covers only %d pixels" % (k, m.sum())
    if bb[0] == 0 or bb[1] == 0 or bb[2] == RES[0] - 1 or bb[3] == RES[1] - 1:
        return "%s mask touches the image border (bbox %s)" % (k, bb)
    return None


def pairs(stats):
    """Pairwise (a, b, px a, px b, IoU, bbox difference) of non-empty masks."""
    keys = list(stats)
    out = []
    for i in range(len(keys)):
        for j in range(i + 1, len(keys)):
            a, b = keys[i], keys[j]
            (ma, ba, _), (mb, bb_, _) = stats[a], stats[b]
            if ba is None or bb_ is None:
                continue
            iou = float((ma & mb).sum()) / float((ma | mb).sum())
            dbb = max(abs(p - q) for p, q in zip(ba, bb_))
            out.append((a, b, int(ma.sum()), int(mb.sum()), iou, dbb, ba, bb_))
    return out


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
    """The problems of Blender's import of one case (a list of messages)."""
    problems = []
    fail = problems.append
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
    return problems


def fmtv(v):
    return "(%s)" % ", ".join("%.1f" % x for x in v)


def run_case(args, case, times):
    """Bake (or take) one cloud, render every view three ways.
    -> (name, grid info, Blender's report, {view: {renderer: png}})."""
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
    info["path"] = vdb_path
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
        # Alpha masks only: one volume bounce (scattering does not change alpha) keeps it quick.
        jobs.append([vdb_path, out, "--transparent", "--samples", str(args.samples), "--volume-bounces", "1",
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
    with open(spec_path, "w") as f:
        json.dump(spec, f)
    times["blender"] += run([args.blender, "-b", "--factory-startup", "--python-exit-code",
                             "1", "-P", os.path.join(HERE, "blender_views.py"), "--",
                             spec_path], what="blender")[0]
    with open(spec["report"]) as f:
        rep = json.load(f)
    return name, info, rep, images


# The sea: the first case's cloud over a calm-ish sea, seen from 20 m above the
# water looking 8 degrees down, so that the sea fills most of the picture and mirrors the
# cloud; the sun behind the camera (cloudrender's sky has no sun disc: no glitter to compare,
# and the shadows fall away from the view). Every renderer renders the same sea (cloudrender's
# tile: POV-Ray's height map, Blender's slope image); the check correlates the luminance of the
# near sea (rows SEA_ROWS of the picture, each row's mean taken out: what is left is the ripple
# pattern) between every pair, and against cloudrender's sea of another seed (the negative
# control: the same statistics, other crests). Measured here (docs/blender.md): same sea
# 0.59-0.77, another seed 0.03-0.05.
SEA_RES = (240, 150)
SEA_FOV = 40.0
SEA_PITCH_DEG = 8.0
SEA_ROWS = (0.45, 1.0)    # fractions of the height: the horizon is at 0.31
SEA_OCEAN = {"altitude": 0, "wind_speed": 4, "wind_direction": [1, -0.6], "seed": 1, "resolution": 512,
             "visibility": 0}
SEA_OTHER_SEED = 2
MIN_SEA_CORRELATION = 0.45   # same sea, every renderer pair
MAX_CONTROL_CORRELATION = 0.2  # another seed's sea against each renderer (absolute value)
LUMA = np.array([0.2126, 0.7152, 0.0722])


def sea_scene(info, path, seed):
    """A scene file for the sea check around the grid `info` (y-up metres)."""
    lo, hi = info["world_min"], info["world_max"]
    c = [0.5 * (a + b) for a, b in zip(lo, hi)]
    r = 0.5 * math.sqrt(sum((b - a) ** 2 for a, b in zip(lo, hi)))
    d = 6.0 * r
    eye = [c[0], 20.0, c[2] + d]
    look = [c[0], 20.0 - d * math.tan(math.radians(SEA_PITCH_DEG)), c[2]]
    doc = {"cloudbake": 1, "clouds": [{"template": "unused.json"}],
           "camera": {"position": eye, "look_at": look, "fov": SEA_FOV, "resolution": list(SEA_RES)},
           "sun": {"direction": [0.3, 0.8, 1.0]},
           "ocean": dict(SEA_OCEAN, seed=seed)}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
    return path


def sea_ripples(path):
    """The near sea's ripple pattern of a picture: luminance in SEA_ROWS, each row's mean
    taken out (the sky's reflection darkens and Fresnel brightens with distance)."""
    px = harness.read_image(path)[..., :3].astype(np.float64)
    h, w, _ = px.shape
    if (w, h) != SEA_RES:
        raise RuntimeError("%s: %dx%d, expected %dx%d" % (path, w, h, SEA_RES[0], SEA_RES[1]))
    lum = px @ LUMA
    band = lum[int(SEA_ROWS[0] * h):int(SEA_ROWS[1] * h)]
    return band - band.mean(axis=1, keepdims=True)


def correlation(a, b):
    return float(np.corrcoef(a.ravel(), b.ravel())[0, 1])


def run_sea(args, vdb_path, info, times):
    """The three renderers over one sea, and cloudrender over another seed's.
    -> {renderer: png} (cloudrender, blender, povray, control)."""
    res = "%dx%d" % SEA_RES
    common = ["--kappa", "%g" % args.kappa]
    images = {}
    stem = os.path.join(args.work, "sea")
    scene = sea_scene(info, stem + ".json", SEA_OCEAN["seed"])
    other = sea_scene(info, stem + "_control.json", SEA_OTHER_SEED)
    for key, sc in (("cloudrender", scene), ("control", other)):
        out = "%s_%s.png" % (stem, key)
        # No cast shadows: the other renderers' water is its own light, unshadowed.
        times["cloudrender"] += run([args.cloudrender, vdb_path, "--scene", sc, "-o", out, "--shadows", "off",
                                     "--threads", str(args.threads), "--quiet"] + common, what="cloudrender (sea)")[0]
        images[key] = out
    out = stem + "_blender.png"
    times["blender"] += run([args.blender, "-b", "--factory-startup", "--python-exit-code", "1", "-P",
                             os.path.join(os.path.abspath(args.python_dir), "blender_render.py"), "--", vdb_path, out,
                             "--scene", scene, "--samples", str(args.samples), "--threads", str(args.threads)] + common,
                            what="blender (sea)")[0]
    images["blender"] = out
    if not args.no_pov:
        pov = stem + ".pov"
        times["pov-export"] += run([args.cloudrender, vdb_path, "--scene", scene, "--export-pov", pov, "--quiet"] + common,
                                   what="cloudrender --export-pov (sea)")[0]
        out = stem + "_povray.png"
        times["povray"] += run([args.povray, "+I" + os.path.basename(pov), "+O" + os.path.basename(out),
                                "+W%d" % SEA_RES[0], "+H%d" % SEA_RES[1], "-D", "+WT%d" % args.threads, "-V"],
                               cwd=args.work, what="povray (sea)")[0]
        images["povray"] = out
    return images


def options(ap):
    ap.add_argument("--cloudbake", required=True)
    ap.add_argument("--cloudrender", required=True)
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--povray", default="povray")
    ap.add_argument("--python-dir", default=os.path.join(HERE, "..", "..", "python"))
    ap.add_argument("--work", required=True, help="scratch folder (emptied first)")
    ap.add_argument("--case", action="append", required=True,
                    help="NAME=TEMPLATE.json[@VOXEL_SIZE] (baked) or NAME=FILE.vdb")
    ap.add_argument("--kappa", type=float, default=0.01)
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--no-pov", action="store_true", help="skip the POV-Ray leg")
    ap.add_argument("--keep", action="store_true", help="keep the work folder")
    ap.add_argument("--no-sea", action="store_true", help="skip the sea check")


class CrossRenderers(unittest.TestCase):
    """Every case rendered once (setUpClass), then checked by the tests below."""

    @classmethod
    def setUpClass(cls):
        args = cls.args = harness.args
        args.blender = harness.need_program(args.blender, "blender")
        if not args.no_pov:
            args.povray = harness.need_program(args.povray, "povray")
        if os.path.isdir(args.work):
            shutil.rmtree(args.work)
        os.makedirs(args.work)
        cls.times = {"cloudbake": 0.0, "cloudrender": 0.0, "blender": 0.0,
                     "pov-export": 0.0, "povray": 0.0}
        cls.cases, cls.errors, cls.rows = [], {}, []
        t_start = time.time()
        for case in args.case:
            try:
                cls.cases.append(run_case(args, case, cls.times))
            except (RuntimeError, OSError, ValueError) as e:
                cls.errors[case.partition("=")[0]] = str(e)
        cls.sea = {}
        if not args.no_sea and cls.cases:
            info = cls.cases[0][1]
            try:
                images = run_sea(args, info["path"], info, cls.times)
                cls.sea = {k: sea_ripples(p) for k, p in images.items()}
            except (RuntimeError, OSError, ValueError) as e:
                cls.errors["sea"] = str(e)
        cls.sea_rows = []
        cls.stats = {}
        for name, _, _, images in cls.cases:
            for view, renders in images.items():
                for k, path in renders.items():
                    try:
                        cls.stats[name, view, k] = mask_stats(path)
                    except (RuntimeError, OSError) as e:
                        cls.errors["%s/%s/%s" % (name, view, k)] = str(e)
        cls.elapsed = time.time() - t_start
        harness.on_success(lambda: None if args.keep else shutil.rmtree(args.work, True))

    @classmethod
    def tearDownClass(cls):
        print("\n%-10s %-8s %-22s %7s %7s %6s %5s %s" % ("cloud", "view", "pair", "px a",
                                                         "px b", "IoU", "dbb", "ok"))
        for r in cls.rows:
            print("%-10s %-8s %-22s %7d %7d %6.3f %5d %s" % r)
        if cls.sea_rows:
            print("\nsea (rows %.2f-%.2f of %dx%d, luminance less each row's mean): correlation" % (SEA_ROWS + SEA_RES))
            for r in cls.sea_rows:
                print("%-36s %6.3f %s" % r)
        print("\ntimes (s): " + ", ".join("%s %.1f" % kv for kv in cls.times.items())
              + ", total %.1f" % cls.elapsed)
        if cls.args.no_pov:
            print("note: POV-Ray leg skipped (--no-pov)")

    def views(self):
        for name, _, _, images in self.cases:
            for view, renders in images.items():
                yield name, view, {k: self.stats[name, view, k] for k in renders
                                   if (name, view, k) in self.stats}

    def test_renders(self):
        """Every bake and render ran and wrote a readable RGBA image of the right size."""
        for where in [c.partition("=")[0] for c in self.args.case] + sorted(self.errors):
            with self.subTest(where):
                self.assertNotIn(where, self.errors, self.errors.get(where))

    def test_import(self):
        """Blender's import: density grid, bounding box, precision, kappa, rotation."""
        for name, info, rep, _ in self.cases:
            with self.subTest(case=name):
                self.assertEqual(check_import(name, info, rep, self.args.kappa), [])

    def test_masks(self):
        """Each mask covers at least 1% of the image and stays off its border."""
        for name, view, stats in self.views():
            for k, (m, bb, _) in stats.items():
                with self.subTest(case=name, view=view, renderer=k):
                    self.assertIsNone(mask_problem(k, m, bb))

    def test_opacity(self):
        """Summed alpha = sum over pixels of 1 - exp(-tau): the same extinction kappa
        gives the same total, independent of where the mask threshold falls."""
        for name, view, stats in self.views():
            ref = stats.get("cloudrender", (None, None, 0.0))[2]
            for k, tol in OPACITY_TOL.items():
                if k not in stats or not ref > 0:
                    continue
                ratio = stats[k][2] / ref
                print("%s/%s: summed alpha %s / cloudrender = %.3f" % (name, view, k, ratio))
                with self.subTest(case=name, view=view, renderer=k):
                    self.assertLessEqual(
                        abs(ratio - 1.0), tol, "%s's summed alpha is %.3f x cloudrender's "
                        "(tolerance %.2f): the extinction does not match kappa"
                        % (k, ratio, tol))

    def test_sea(self):
        """The same sea in every renderer: the near sea's ripple patterns correlate at least
        MIN_SEA_CORRELATION pairwise; another seed's sea (cloudrender) at most
        MAX_CONTROL_CORRELATION against each, so a sea with the right statistics but other
        crests fails."""
        if self.args.no_sea:
            self.skipTest("--no-sea")
        self.assertNotIn("sea", self.errors, self.errors.get("sea"))
        keys = [k for k in ("cloudrender", "blender", "povray") if k in self.sea]
        for i in range(len(keys)):
            for j in range(i + 1, len(keys)):
                c = correlation(self.sea[keys[i]], self.sea[keys[j]])
                ok = c >= MIN_SEA_CORRELATION
                self.sea_rows.append(("%s-%s" % (keys[i], keys[j]), c, "yes" if ok else "NO"))
                with self.subTest(pair="%s-%s" % (keys[i], keys[j])):
                    self.assertGreaterEqual(c, MIN_SEA_CORRELATION, "the seas differ")
        for k in keys:
            c = correlation(self.sea["control"], self.sea[k])
            ok = abs(c) <= MAX_CONTROL_CORRELATION
            self.sea_rows.append(("control (seed %d)-%s" % (SEA_OTHER_SEED, k), c, "yes" if ok else "NO"))
            with self.subTest(pair="control-%s" % k):
                self.assertLessEqual(abs(c), MAX_CONTROL_CORRELATION, "another seed's sea correlates")

    def test_pairs(self):
        """Pairwise IoU >= MIN_IOU and mask bounding boxes within MAX_BBOX_DIFF px."""
        for name, view, stats in self.views():
            for a, b, na, nb, iou, dbb, ba, bb_ in pairs(stats):
                ok = iou >= MIN_IOU and dbb <= MAX_BBOX_DIFF
                self.rows.append((name, view, "%s-%s" % (a, b), na, nb, iou, dbb,
                                  "yes" if ok else "NO"))
                with self.subTest(case=name, view=view, pair="%s-%s" % (a, b)):
                    self.assertTrue(ok, "IoU %.3f (>= %.2f), bbox diff %d px (<= %d); "
                                    "bboxes %s %s" % (iou, MIN_IOU, dbb, MAX_BBOX_DIFF,
                                                      ba, bb_))


if __name__ == "__main__":
    harness.main(options)
