"""cloudrender --lighting physical against converged references, over a matrix of clouds.

The matrix spans optical depths from about 1 to 200 (cubes, a slab, the examples at kappa
0.002 to 0.2, a field), the sun overhead, at the side, behind the camera and behind the
cloud, sky-lit and sun-lit. For each case the grid is made here (pyopenvdb cubes and slabs,
cloudbake bakes of the examples at a coarse voxel size), cloudrender renders a linear
transparent EXR at four times the reference's size (filtered down with the reference's own
pixel filter, Blackman-Harris 1.5 pixels wide), and inside the cloud
(alpha > 0.1 in both) the Rec. 709 luminance must agree with the reference: mean within
+-10 % and per-pixel Pearson correlation >= 0.9.

The references are made once with --make-references, by default with cloudrender's own
unbiased path tracer (--lighting reference, 512 samples per pixel), with --tracer cycles by
Blender Cycles (512 samples, 512 volume bounces), and stored small (float16 luminance and
alpha, tests/render/physical_refs/NAME.npz) so that CTest needs neither. The cases after
field_humilis_k02 were added after the method's constants were fixed (held out); those after
cube_t10_albedo09 before the forward peak and the thin edges were fixed (held out again).

    physical_matrix.py --cloudbake B --cloudrender R --examples DIR --work DIR
                       [--refs DIR] [--cases a,b] [--picture PNG] [--no-check]
                       [--make-references [--tracer cycles --blender BL --python-dir DIR]]
"""
import argparse
import json
import math
import os
import subprocess
import sys

import numpy as np

LUMA = np.array([0.2126, 0.7152, 0.0722])
BLUE = [0.45, 0.58, 0.85]
DIM = [0.03, 0.04, 0.06]
WIDTH, HEIGHT = 96, 64


def g_of_u(u):
    x = 5 / 9 * u + 125 / 729 * u ** 3 + math.sqrt(64 / 27 - 325 / 243 * u * u + 1250 / 2187 * u ** 4)
    return 5 / 9 * u - (4 / 3 - 25 / 81 * u * u) * x ** (-1 / 3) + x ** (1 / 3)


def cam(pos, look, fov):
    return {"position": pos, "look_at": look, "fov": fov}


# name: (grid, kappa, camera, sun direction or None (sky only), sun strength, background
#        [, shading overrides: albedo, anisotropy_u])
# grid: ("box", (sx, sy, sz) metres, voxel m) or ("bake", template, voxel m[, seed]).
SUN_5_DEG = [0.6, 0.0872, 0.795]  # elevation asin(0.0872 / |v|) = 5 degrees
SUN_10_DEG_BEHIND = [0.1, 0.1772, -1]  # 10 degrees above the horizon, behind the clouds
CASES = {
    "cube_t2_top_dim": (("box", (40, 40, 40), 1.0), 0.05, cam([0, 25, 150], [0, 0, 0], 25), [0.05, 1, 0.02], 4.0, DIM),
    "slab_t1_top_dim": (("box", (160, 8, 160), 1.0), 0.125, cam([0, 90, 260], [0, 0, 0], 40), [0.05, 1, 0.1], 4.0, DIM),
    "cube_t20_side_blue": (("box", (40, 40, 40), 1.0), 0.5, cam([0, 25, 150], [0, 0, 0], 25), [1, 0.2, 0.1], 4.0, BLUE),
    "cube_t200_behind_dim": (("box", (40, 40, 40), 1.0), 5.0, cam([40, 25, 150], [0, 0, 0], 25), [0.3, 0.3, 1], 4.0, DIM),
    "cube_t10_skyonly": (("box", (40, 40, 40), 1.0), 0.25, cam([0, 25, 150], [0, 0, 0], 25), None, 0.0, BLUE),
    "congestus_k01_blue": (("bake", "cumulus_congestus.json", 50), 0.01, cam([0, 2500, 12000], [0, 2500, 0], 22), [0.5, 0.8, 0.6], 4.0, BLUE),
    "congestus_k05_behind": (("bake", "cumulus_congestus.json", 25), 0.05, cam([0, 2500, 12000], [0, 2500, 0], 22), [0.25, 0.35, 1], 4.0, BLUE),
    "congestus_k05_backlit": (("bake", "cumulus_congestus.json", 25), 0.05, cam([0, 2500, 12000], [0, 2500, 0], 22), [0.3, 0.4, -1], 4.0, BLUE),
    "congestus_k1_side": (("bake", "cumulus_congestus.json", 25), 0.1, cam([0, 2500, 12000], [0, 2500, 0], 22), [1, 0.3, 0.1], 4.0, BLUE),
    "mediocris_k2_top": (("bake", "cumulus_mediocris.json", 25), 0.2, cam([0, 1700, 7000], [0, 1600, 0], 22), [0.1, 1, 0.2], 4.0, BLUE),
    "humilis_k002_blue": (("bake", "cumulus_humilis.json", 25), 0.002, cam([0, 1300, 6000], [0, 1300, 0], 25), [0.4, 1, 0.5], 4.0, BLUE),
    "field_humilis_k02": (("bake", "field_humilis.json", 40), 0.02, cam([0, 2500, 14000], [0, 900, 0], 40), [0.4, 1, 0.5], 4.0, BLUE),
    # Held out: added after the method's constants were fixed, never tuned on.
    "towering_k05_side": (("bake", "cumulus_towering.json", 50), 0.05, cam([0, 3200, 17000], [0, 3200, 0], 26), [1, 0.4, 0.3], 4.0, BLUE),
    "cumulonimbus_k02_top": (("bake", "cumulonimbus.json", 100), 0.02, cam([0, 5000, 36000], [0, 5000, 0], 30), [0.3, 1, 0.4], 4.0, BLUE),
    "stratocumulus_k02_below": (("bake", "stratocumulus.json", 40), 0.02, cam([0, 100, 5000], [0, 1200, 0], 60), [0.2, 1, 0.3], 4.0, BLUE),
    "fractus_k05_lowsun": (("bake", "cumulus_fractus.json", 10), 0.05, cam([0, 1160, 3000], [0, 1160, 0], 25), SUN_5_DEG, 4.0, BLUE),
    "field_congestus_k03": (("bake", "field_congestus.json", 80), 0.03, cam([0, 1200, 20000], [0, 2200, 0], 35), [0.4, 1, 0.5], 4.0, BLUE),
    "figure_4_3_k05": (("bake", "thesis/figure_4_3.json", 100), 0.05, cam([0, 25, 0], [0, 2200, -10000], 40), [0.55, 0.55, 0.6], 4.0, BLUE),
    "congestus_k1_silver": (("bake", "cumulus_congestus.json", 25), 0.1, cam([0, 2500, 12000], [0, 2500, 0], 22), [0.03, 0.12, -1], 4.0, BLUE),
    "slab_t1_below_dim": (("box", (160, 8, 160), 1.0), 0.125, cam([0, -90, 260], [0, 0, 0], 40), [0.05, 1, 0.1], 4.0, DIM),
    "cube_t20_black_sun": (("box", (40, 40, 40), 1.0), 0.5, cam([0, 25, 150], [0, 0, 0], 25), [0.6, 0.5, 0.6], 4.0, [0, 0, 0]),
    "cube_t20_u05_side": (("box", (40, 40, 40), 1.0), 0.5, cam([0, 25, 150], [0, 0, 0], 25), [1, 0.2, 0.1], 4.0, BLUE, {"anisotropy_u": 0.5}),
    "cube_t10_u09_backlit": (("box", (40, 40, 40), 1.0), 0.25, cam([0, 25, 150], [0, 0, 0], 25), [0.3, 0.4, -1], 4.0, BLUE, {"anisotropy_u": 0.9}),
    "cube_t10_albedo09": (("box", (40, 40, 40), 1.0), 0.25, cam([0, 25, 150], [0, 0, 0], 25), [0.3, 0.6, 1], 4.0, BLUE, {"albedo": 0.9}),
    # Held out a second time: written and their figures recorded before the silver lining's
    # and figure 4.3's fixes were worked on, never tuned on.
    "mediocris_s7_k05_side": (("bake", "cumulus_mediocris.json", 25, 7), 0.05, cam([0, 1700, 7000], [0, 1600, 0], 22), [1, 0.3, 0.2], 4.0, BLUE),
    "humilis_k2_side": (("bake", "cumulus_humilis.json", 25), 0.2, cam([0, 1300, 6000], [0, 1300, 0], 25), [1, 0.5, 0.3], 4.0, BLUE),
    "congestus_k002_top": (("bake", "cumulus_congestus.json", 50), 0.002, cam([0, 2500, 12000], [0, 2500, 0], 22), [0.1, 1, 0.2], 4.0, BLUE),
    "field_humilis_s3_overhead": (("bake", "field_humilis.json", 40, 3), 0.03, cam([0, 2500, 14000], [0, 900, 0], 40), [0, 1, 0], 4.0, BLUE),
    "slab_t10_skyonly_below": (("box", (160, 8, 160), 1.0), 1.25, cam([0, -90, 260], [0, 0, 0], 40), None, 0.0, BLUE),
    "field_humilis_backlit10": (("bake", "field_humilis.json", 40), 0.05, cam([0, 2500, 14000], [0, 900, 0], 40), SUN_10_DEG_BEHIND, 4.0, BLUE),
    "cube_t20_albedo099_u06": (("box", (40, 40, 40), 1.0), 0.5, cam([0, 25, 150], [0, 0, 0], 25), [0.6, 0.5, 1], 4.0, BLUE,
                               {"albedo": 0.99, "anisotropy_u": 0.6}),
}

# Held-out cases the method does not yet meet on correlation, still run and reported: below
# 0.9 they pass as XFAIL with the reason; inside the bounds they fail as XPASS, so that the
# entry is removed once the method holds there. Their mean must still hold (+-10 %): a
# regression of it fails as in any other case.
XFAIL = {
    "figure_4_3_k05": "correlation 0.89: the thin edges of the many small far clouds (reference alpha 0.1-0.5, "
                      "a tenth of the pixels) get about 19 % too much light per unit of opacity (their opacity "
                      "agrees within 1 %); 96 % of that light is the field's, whose cells of 2.7 voxels and "
                      "smoothing account for some (1.8-voxel cells unsmoothed: 12 % too much, but correlation "
                      "0.73 from photon noise); the rest is not found",
    "slab_t10_skyonly_below": "correlation 0.87 at a mean of 0.998: inside the slab the reference is flat "
                              "(pixel-to-pixel 0.04 % of the mean) and the physical image carries the light "
                              "field's photon noise (3.5 % pixel to pixel), which is most of what varies there",
}


def shading_of(name):
    """The case's albedo and anisotropy_u: 1 and 0.75 unless the case overrides them."""
    over = CASES[name][6] if len(CASES[name]) > 6 else {}
    return over.get("albedo", 1.0), over.get("anisotropy_u", 0.75)


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError("%s failed: %s" % (" ".join(cmd), r.stderr[-2000:]))
    return r


def make_box(path, size, voxel):
    import pyopenvdb as vdb
    n = [int(round(s / voxel)) for s in size]
    g = vdb.FloatGrid()
    g.name = "density"
    g.gridClass = vdb.GridClass.FOG_VOLUME
    g.transform = vdb.createLinearTransform(voxelSize=voxel)
    # Centred on the origin: voxel i sits at (i + offset)·voxel.
    lo = [-(k // 2) for k in n]
    g.fill(tuple(lo), tuple(lo[i] + n[i] - 1 for i in range(3)), 1.0, True)
    # A cloudbake grid for both renderers' conventions (y up).
    g["cloudbake_version"] = "physical_matrix"
    vdb.write(path, grids=[g])


def read_exr(path):
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(path)
    a = buf.get_pixels(oiio.FLOAT)
    if a.shape[2] == 3:
        a = np.concatenate([a, np.ones(a.shape[:2] + (1,), np.float32)], axis=2)
    return a


# The reference's pixel filter: a Blackman-Harris window 1.5 pixels wide (cloudrender
# --lighting reference, as Cycles' film). The image compared with it is rendered at SUPER
# times its size, one ray per pixel, and filtered the same way: a 2x2 box instead made the
# thin edges' alpha 20-25 % higher than the reference's and the next ring's 8 % lower, which
# was no error of the light.
SUPER = 4
FILTER_WIDTH = 1.5


def pixel_filter(img, f=SUPER, width=FILTER_WIDTH):
    """img at f times the size, filtered down with the reference's window (separable)."""
    off = (np.arange(-2 * f, 2 * f) + 0.5) / f  # sub-pixel centres about the pixel's centre
    t = off / width + 0.5
    w = np.where(np.abs(off) < width / 2, 0.35875 - 0.48829 * np.cos(2 * np.pi * t) + 0.14128 * np.cos(4 * np.pi * t)
                 - 0.01168 * np.cos(6 * np.pi * t), 0.0)
    w = np.maximum(w, 0.0) / np.maximum(w, 0.0).sum()
    h, wd = img.shape[0] // f, img.shape[1] // f
    # Pixel i's centre is between samples i*f + f/2 - 1 and i*f + f/2: tap k is sample i*f + f/2 - 2f + k.
    pad = np.pad(img, ((2 * f, 2 * f), (2 * f, 2 * f), (0, 0)), mode="edge")
    rows = sum(w[k] * pad[f // 2 + k:f // 2 + k + h * f:f] for k in range(len(w)) if w[k] > 0)
    return sum(w[k] * rows[:, f // 2 + k:f // 2 + k + wd * f:f] for k in range(len(w)) if w[k] > 0)


def prepare(name, args):
    spec, kappa, camera, sun, strength, bg = CASES[name][:6]
    albedo, u = shading_of(name)
    work = os.path.join(args.work, name)
    os.makedirs(work, exist_ok=True)
    vdb = os.path.join(work, "grid.vdb")
    if not os.path.exists(vdb):
        if spec[0] == "box":
            make_box(vdb, spec[1], spec[2])
        else:
            seed = ["--seed", str(spec[3])] if len(spec) > 3 else []
            run([args.cloudbake, os.path.join(args.examples, spec[1]), "-o", vdb, "--voxel-size", str(spec[2]), "--quiet"] + seed)
    # The scene file's schema wants clouds; the renderers read the grid given instead.
    template = os.path.abspath(os.path.join(args.examples, spec[1] if spec[0] == "bake" else "cumulus_humilis.json"))
    scene = {"cloudbake": 1, "clouds": [{"template": template}], "camera": dict(camera, resolution=[WIDTH, HEIGHT]),
             "sun": {"direction": sun or [0, 1, 0], "strength": strength, "color": [1, 1, 1]},
             "background": {"color": bg},
             "shading": {"model": "physical", "kappa": kappa, "albedo": albedo, "anisotropy_u": u}}
    path = os.path.join(work, "scene.json")
    with open(path, "w") as f:
        json.dump(scene, f, indent=1)
    return work, vdb, path, kappa


def save_reference(name, args, img):
    os.makedirs(args.refs, exist_ok=True)
    np.savez_compressed(os.path.join(args.refs, name + ".npz"), lum=(img[..., :3] @ LUMA).astype(np.float16),
                        alpha=img[..., 3].astype(np.float16))


def make_reference(name, args):
    work, vdb, scene, kappa = prepare(name, args)
    if args.tracer == "cloudrender":
        # cloudrender's own unbiased path tracer (--lighting reference), converged.
        out = os.path.join(work, "reference.exr")
        r = run([args.cloudrender, vdb, "--scene", scene, "--res", "%dx%d" % (WIDTH, HEIGHT), "--transparent", "-o", out,
                 "--lighting", "reference", "--spp", str(args.samples), "--threads", str(args.threads)])
        save_reference(name, args, read_exr(out))
        print("%s: %s" % (name, r.stderr.strip().splitlines()[-1][:200]), flush=True)
        return
    out = os.path.join(work, "cycles.exr")
    albedo, u = shading_of(name)
    r = run([args.blender, "-b", "--factory-startup", "-P", os.path.join(args.python_dir, "blender_render.py"), "--",
             vdb, out, "--scene", scene, "--kappa", repr(kappa), "--res", "%dx%d" % (WIDTH, HEIGHT),
             "--samples", str(args.samples), "--volume-bounces", "512", "--anisotropy", "%.6f" % g_of_u(u),
             "--albedo", repr(albedo), "--transparent", "--threads", str(args.threads)])
    save_reference(name, args, read_exr(out))
    secs = next((float(t.split(" in ")[1].split()[0]) for t in r.stdout.splitlines() if t.startswith("blender_render: wrote")), float("nan"))
    print("%s: reference in %.1f s" % (name, secs), flush=True)


def compare(name, args, extra):
    work, vdb, scene, kappa = prepare(name, args)
    ref = np.load(os.path.join(args.refs, name + ".npz"))
    out = os.path.join(work, "cloudrender.exr")
    res = "%dx%d" % (SUPER * WIDTH, SUPER * HEIGHT)
    r = run([args.cloudrender, vdb, "--scene", scene, "--res", res, "--transparent",
             "-o", out, "--threads", str(args.threads), "--samples", "1"] + extra)
    secs = float(r.stderr.split(" in ")[1].split()[0].rstrip("s")) if " in " in r.stderr else float("nan")
    if os.environ.get("CLOUDBAKE_PHYSICAL_THREADS_CHECK"):
        # Deterministic: the same bytes for one thread as for several.
        one = os.path.join(work, "cloudrender_1thread.exr")
        run([args.cloudrender, vdb, "--scene", scene, "--res", res, "--transparent",
             "-o", one, "--threads", "1", "--samples", "1"] + extra)
        if not np.array_equal(read_exr(one), read_exr(out)):
            raise AssertionError("%s: --threads 1 and --threads %d differ" % (name, args.threads))
    A = pixel_filter(read_exr(out))
    la_img = A[..., :3] @ LUMA
    lb_img = ref["lum"].astype(np.float64)
    mask = (A[..., 3] > 0.1) & (ref["alpha"].astype(np.float64) > 0.1)
    la, lb = la_img[mask], lb_img[mask]
    ratio = la.mean() / lb.mean()
    corr = float(np.corrcoef(la, lb)[0, 1])
    # One row of --picture: physical, reference, three times their difference, grey.
    scale = float(np.quantile(lb, 0.99)) or 1.0
    row = np.concatenate([la_img, lb_img, 3 * np.abs(la_img - lb_img)], axis=1) / scale
    return ratio, corr, int(mask.sum()), secs, np.clip(row, 0, 1) ** (1 / 2.2)


def write_picture(path, rows):
    import OpenImageIO as oiio
    img = np.repeat(np.repeat(np.concatenate(rows, axis=0), 2, axis=0), 2, axis=1).astype(np.float32)
    buf = oiio.ImageBuf(oiio.ImageSpec(img.shape[1], img.shape[0], 1, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), img[..., None])
    tmp = path + ".tmp.png"
    if not buf.write(tmp, "uint8"):
        raise RuntimeError("%s: %s" % (path, buf.geterror()))
    os.replace(tmp, path)


def main():
    p = argparse.ArgumentParser()
    here = os.path.dirname(os.path.abspath(__file__))
    p.add_argument("--cloudbake", required=True)
    p.add_argument("--cloudrender", required=True)
    p.add_argument("--examples", required=True)
    p.add_argument("--work", required=True)
    p.add_argument("--refs", default=os.path.join(here, "physical_refs"))
    p.add_argument("--cases", default="")
    p.add_argument("--make-references", action="store_true")
    p.add_argument("--blender", default="blender")
    p.add_argument("--tracer", choices=["cycles", "cloudrender"], default="cloudrender",
                   help="--make-references with Blender Cycles or cloudrender --lighting reference")
    p.add_argument("--python-dir", default=os.path.join(here, "..", "..", "python"))
    p.add_argument("--samples", type=int, default=512)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--no-check", action="store_true", help="print the table, do not fail")
    p.add_argument("--picture", help="also write PNG: per case physical | reference | 3x difference")
    p.add_argument("extra", nargs="*", help="more cloudrender flags (after --)")
    args = p.parse_args()
    names = [c for c in args.cases.split(",") if c] or list(CASES)
    if args.make_references:
        for n in names:
            make_reference(n, args)
        return 0
    failed, rows = [], []
    print("| case | pixels | mean ratio | correlation | cloudrender s |")
    print("|---|---:|---:|---:|---:|")
    for n in names:
        ratio, corr, px, secs, row = compare(n, args, args.extra)
        rows.append(row)
        mean_ok = 0.9 <= ratio <= 1.1
        ok = mean_ok and corr >= 0.9
        if n in XFAIL and not mean_ok:
            mark = " FAIL (mean outside +-10 %: an XFAIL entry excuses its correlation only)"
            failed.append(n)
        elif n in XFAIL:
            mark = " XPASS (listed in XFAIL but inside the bounds)" if ok else " XFAIL: " + XFAIL[n]
            if ok:
                failed.append(n)
        else:
            mark = "" if ok else " FAIL"
            if not ok:
                failed.append(n)
        print("| %s | %d | %.3f | %.3f | %.2f |%s" % (n, px, ratio, corr, secs, mark), flush=True)
    if args.picture:
        write_picture(args.picture, rows)
    if failed and not args.no_check:
        print("physical_matrix: outside +-10 %% / 0.9 (or XPASS): %s" % ", ".join(failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
