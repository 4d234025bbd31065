"""Integration tests of the real cloudrender on real files (issue 3 item 7, issue 4 item 3,
issue 5's render side). Each case is one CTest test:

    render_cli_test.py --case NAME --cloudrender EXE [--cloudbake EXE] [--examples DIR]
                       [--golden DIR] [--update-golden]

Inputs are made here: pyopenvdb grids (odd transforms, half floats), a vdb_tool fog sphere,
a Blender Mantaflow smoke cache, examples baked by the real cloudbake. Images are read back
with OpenImageIO. Exit 77 = skipped (a tool is not installed).
"""
import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np
import OpenImageIO as oiio
import pyopenvdb as vdb

HERE = os.path.dirname(os.path.abspath(__file__))
SKIP = 77


class Failure(Exception):
    pass


def check(cond, what):
    if not cond:
        raise Failure(what)


def run(args, expect=0, timeout=120):
    p = subprocess.run(args, capture_output=True, text=True, timeout=timeout)
    if expect is not None and p.returncode != expect:
        raise Failure(f"{' '.join(map(str, args))}: exit {p.returncode}, expected {expect}\nstderr: {p.stderr}")
    return p


def read_image(path):
    buf = oiio.ImageBuf(path)
    px = buf.get_pixels(oiio.FLOAT)
    check(px is not None and not buf.has_error, f"cannot read {path}: {buf.geterror()}")
    return np.asarray(px), buf.spec()


def alpha_mask(path, threshold=0.1):
    px, _ = read_image(path)
    check(px.shape[2] == 4, f"{path}: expected RGBA, found {px.shape[2]} channels")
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

class Ctx:
    def __init__(self, a):
        self.a = a
        self.exe = a.cloudrender
        self.tmp = tempfile.mkdtemp(prefix=f"render_{a.case}_")

    def path(self, name):
        return os.path.join(self.tmp, name)

    def render(self, vdb_path, out, *flags, expect=0):
        return run([self.exe, vdb_path, "-o", out, "--quiet", *flags], expect=expect)


def case_odd_transforms(c):
    """The same world-space ellipsoid in a plain grid and in a rotated, non-uniformly scaled,
    translated grid stored as half floats covers the same pixels with the same opacity."""
    center, radii = (120.0, -35.0, 14.0), (9.0, 6.0, 5.0)
    plain = fog_grid()
    plain.transform = vdb.createLinearTransform(voxelSize=0.5)
    fill_world_ellipsoid(plain, center, radii)
    odd = fog_grid()
    odd.transform = odd_transform()
    odd.saveFloatAsHalf = True
    fill_world_ellipsoid(odd, center, radii)
    vdb.write(c.path("plain.vdb"), grids=[plain])
    vdb.write(c.path("odd.vdb"), grids=[odd])
    flags = ["--res", "96x72", "--camera", "150,-20,60", "--look-at", "120,-35,14", "--fov", "35",
             "--kappa", "0.4", "--transparent"]
    c.render(c.path("plain.vdb"), c.path("plain.png"), *flags)
    c.render(c.path("odd.vdb"), c.path("odd.png"), *flags)
    a, b = alpha_mask(c.path("plain.png")), alpha_mask(c.path("odd.png"))
    check(a.sum() > 300, f"plain grid covers only {a.sum()} pixels")
    check(iou(a, b) >= 0.95, f"odd-transform grid covers other pixels: IoU {iou(a, b):.3f}")
    pa, _ = read_image(c.path("plain.png"))
    pb, _ = read_image(c.path("odd.png"))
    diff = np.abs(pa[..., 3] - pb[..., 3])
    check(diff.mean() < 0.02, f"alpha differs by {diff.mean():.4f} on average")
    # The grids' own voxel sizes differ by up to 2x: the same opacity shows κ is per world unit.


def case_vdb_tool_sphere(c):
    """vdb_tool's fog sphere renders as a centred disc of the projected radius; its level set
    (without -ls2fog) is refused, naming the grid's class."""
    if not shutil.which("vdb_tool"):
        return SKIP
    fog, ls = c.path("fog.vdb"), c.path("ls.vdb")
    run(["vdb_tool", "-sphere", "r=20", "center=0,0,0", "dim=96", "-ls2fog", "-write", fog])
    run(["vdb_tool", "-sphere", "r=20", "center=0,0,0", "dim=96", "-write", ls])
    info = run([c.exe, ls, "-o", c.path("ls.png")], expect=3).stderr
    check("level set" in info and ls in info, f"level-set refusal message: {info}")
    out = c.path("fog.png")
    c.render(fog, out, "--res", "80x80", "--camera", "0,0,100", "--look-at", "0,0,0", "--fov", "30",
             "--kappa", "1", "--transparent")
    m = alpha_mask(out, 0.5)
    cx, cy = centroid(m)
    check(abs(cx - 40) < 1 and abs(cy - 40) < 1, f"sphere centred at ({cx:.1f}, {cy:.1f}), expected (40, 40)")
    # Projected radius of a sphere of radius 20 seen from 100: tan⁻¹ of the tangent cone.
    half = math.tan(math.radians(15))
    r_px = (math.tan(math.asin(20 / 100)) / half) * 40
    r_meas = math.sqrt(m.sum() / math.pi)
    check(abs(r_meas - r_px) < 2.5, f"disc radius {r_meas:.1f} px, expected {r_px:.1f} px")


def case_smoke_cache(c):
    """A Blender Mantaflow smoke cache (OpenVDB format, half floats, a vector velocity grid)."""
    if not shutil.which("blender"):
        return SKIP
    cache = c.path("cache")
    run(["blender", "-b", "--factory-startup", "-P", os.path.join(HERE, "make_smoke_cache.py"), "--", cache, "3"],
        timeout=300)
    vdbf = os.path.join(cache, "data", "fluid_data_0003.vdb")
    check(os.path.exists(vdbf), f"Blender wrote no {vdbf}")
    out = c.path("smoke.png")
    c.render(vdbf, out, "--res", "64x64", "--kappa", "20", "--transparent")
    m = alpha_mask(out)
    check(m.sum() > 50, f"smoke covers only {m.sum()} pixels")
    # Default choice is `density`; --grid picks another float grid; a vector grid is refused.
    c.render(vdbf, c.path("flame.png"), "--grid", "flame", "--res", "32x32")
    err = run([c.exe, vdbf, "-o", c.path("vel.png"), "--grid", "velocity"], expect=3).stderr
    for word in ("velocity", "vec3s", "density", "flame", "temperature", "shadow"):
        check(word in err, f"refusal of --grid velocity does not list '{word}': {err}")
    check(not os.path.exists(c.path("vel.png")), "an output was left after a refusal")


def case_golden(c):
    """64x48 renders of a deterministic pyopenvdb cloud against committed golden PNGs."""
    g = blob_cloud()
    vdb.write(c.path("blobs.vdb"), grids=[g])
    worst = []
    for name, flags in (("blobs_sky", []), ("blobs_transparent", ["--transparent"])):
        out = c.path(name + ".png")
        c.render(c.path("blobs.vdb"), out, "--res", "64x48", "--kappa", "0.15", *flags)
        golden = os.path.join(c.a.golden, name + ".png")
        if c.a.update_golden:
            shutil.copy(out, golden)
            continue
        a, sa = read_image(out)
        b, sb = read_image(golden)
        check(a.shape == b.shape, f"{name}: shape {a.shape} vs golden {b.shape}")
        d = np.abs(a - b)
        worst.append((name, d.max(), d.mean()))
        # Tolerances: 3/255 per channel anywhere (compiler/libm differences), 0.3/255 on average.
        check(d.max() <= 3 / 255 + 1e-6 and d.mean() <= 0.3 / 255, f"{name}: max diff {d.max()*255:.2f}/255, mean {d.mean()*255:.3f}/255")
    print("golden:", worst)


def case_threads(c):
    """Byte-identical PNG and EXR for --threads 1 and 2 (and 8)."""
    vdb.write(c.path("blobs.vdb"), grids=[blob_cloud()])
    for ext in ("png", "exr"):
        outs = []
        for t in ("1", "2", "8"):
            out = c.path(f"t{t}.{ext}")
            c.render(c.path("blobs.vdb"), out, "--res", "97x61", "--threads", t, "--kappa", "0.2")
            outs.append(open(out, "rb").read())
        check(outs[0] == outs[1] == outs[2], f"{ext}: outputs differ between --threads 1/2/8")


def case_exr(c):
    """EXR: linear half RGBA; alpha is the opacity with --transparent, colour premultiplied."""
    vdb.write(c.path("blobs.vdb"), grids=[blob_cloud()])
    c.render(c.path("blobs.vdb"), c.path("a.exr"), "--res", "48x32", "--kappa", "0.15", "--transparent")
    c.render(c.path("blobs.vdb"), c.path("a.png"), "--res", "48x32", "--kappa", "0.15", "--transparent")
    px, spec = read_image(c.path("a.exr"))
    check(spec.nchannels == 4 and list(spec.channelnames) == ["R", "G", "B", "A"], f"channels {spec.channelnames}")
    check(spec.format == oiio.HALF, f"EXR pixel type {spec.format}, expected half")
    check(np.isfinite(px).all(), "non-finite EXR pixels")
    # Premultiplied: no colour where nothing covers the pixel. (Thin cloud may be brighter
    # than its opacity: the Hermite weights of eq. 3.16 need not sum to o.)
    clear = px[..., 3] == 0
    check(clear.any() and (px[clear][:, :3] == 0).all(), "EXR colour where alpha is 0: not premultiplied")
    png, _ = read_image(c.path("a.png"))
    check(np.abs(png[..., 3] - px[..., 3]).max() <= 1 / 255 + 1e-3, "EXR and PNG alpha disagree")
    check(px[..., 3].max() > 0.8 and px[0, 0, 3] == 0.0, "alpha range")


def case_errors(c):
    """Render-side refusals (issue 5): exit codes, messages with the path, no output left."""
    good = c.path("good.vdb")
    vdb.write(good, grids=[blob_cloud()])
    raw = open(good, "rb").read()
    cases = {
        "empty.vdb": b"",
        "text.vdb": b"this is not a vdb file\n" * 10,
        "png.vdb": open(os.path.join(c.a.golden, "blobs_sky.png"), "rb").read(),
        "random.vdb": np.random.default_rng(7).integers(0, 256, 4096, dtype=np.uint8).tobytes(),
    }
    for cut in (4, 12, 30, 100, len(raw) // 3, len(raw) // 2, len(raw) - 7):
        cases[f"trunc{cut}.vdb"] = raw[:cut]
    rng = np.random.default_rng(11)
    for n in range(6):
        b = bytearray(raw)
        for pos in rng.integers(0, len(b), 8):
            b[pos] = int(rng.integers(0, 256))
        cases[f"mut{n}.vdb"] = bytes(b)
    for name, data in cases.items():
        p = c.path(name)
        open(p, "wb").write(data)
        out = c.path(name + ".png")
        t0 = time.monotonic()
        r = run([c.exe, p, "-o", out], expect=None, timeout=60)
        dt = time.monotonic() - t0
        if name.startswith("mut") and r.returncode == 0:
            continue  # a mutation in padding or a value may leave a valid file
        check(r.returncode == 3, f"{name}: exit {r.returncode}, expected 3: {r.stderr}")
        check(p in r.stderr, f"{name}: message does not name the path: {r.stderr}")
        check(not os.path.exists(out), f"{name}: output left behind")
        check(dt < 10, f"{name}: took {dt:.1f} s")
    # A missing --grid lists the file's grids.
    err = run([c.exe, good, "-o", c.path("x.png"), "--grid", "nope"], expect=3).stderr
    check("'density'" in err and "Tree_float_5_4_3" in err, f"missing --grid message: {err}")
    # Limits before allocation: refused at once, with the size in the message.
    for res, code in (("70000x10", 4), ("65536x65536", 4), ("0x10", 2), ("10", 2)):
        t0 = time.monotonic()
        err = run([c.exe, good, "-o", c.path("x.png"), "--res", res], expect=code).stderr
        check(time.monotonic() - t0 < 1.0, f"--res {res} not refused at once")
        if code == 4:
            check(res in err, f"--res {res}: message lacks the size: {err}")
    # Output equal to the input (another spelling of it too) is refused; the input survives.
    same = c.path("same.png")
    shutil.copy(good, same)
    before = open(same, "rb").read()
    run([c.exe, same, "-o", same], expect=5)
    run([c.exe, same, "-o", os.path.join(c.tmp, ".", "same.png")], expect=5)
    check(open(same, "rb").read() == before, "input changed")
    # Missing output folder; unknown extension; bad flags.
    run([c.exe, good, "-o", c.path("no/such/dir/x.png")], expect=5)
    run([c.exe, good, "-o", c.path("x.tif")], expect=2)
    run([c.exe, good, "-o", c.path("x.png"), "--camera", "1,2"], expect=2)
    run([c.exe, good, "-o", c.path("x.png"), "--fov", "200"], expect=2)
    run([c.exe, good], expect=2)
    run([c.exe, c.path("does-not-exist.vdb"), "-o", c.path("x.png")], expect=3)
    left = [f for f in os.listdir(c.tmp) if ".tmp-" in f]
    check(not left, f"temporary files left: {left}")


def case_regressions(c):
    """Inputs that once crashed, leaked or aborted the reader under libFuzzer (kept in
    vdb_regressions/): each is refused with exit 3 and the path, nothing is written."""
    folder = os.path.join(HERE, "vdb_regressions")
    names = sorted(os.listdir(folder))
    check(names, "no regression inputs")
    for name in names:
        p = os.path.join(folder, name)
        out = c.path(name + ".png")
        r = run([c.exe, p, "-o", out], expect=3, timeout=60)
        check(p in r.stderr, f"{name}: message lacks the path: {r.stderr}")
        check(not os.path.exists(out), f"{name}: output written")


def case_examples(c):
    """The three examples baked by the real cloudbake render as centred clouds."""
    if not c.a.cloudbake or not os.access(c.a.cloudbake, os.X_OK):
        return SKIP
    for name in ("cumulus_humilis", "cumulus_mediocris", "cumulus_congestus"):
        v = c.path(name + ".vdb")
        run([c.a.cloudbake, os.path.join(c.a.examples, name + ".json"), "-o", v, "--quiet"], timeout=300)
        out = c.path(name + ".png")
        c.render(v, out, "--res", "90x60", "--transparent")
        m = alpha_mask(out)
        cx, cy = centroid(m)
        check(m.sum() > 300, f"{name}: covers only {m.sum()} pixels")
        check(abs(cx - 45) < 8 and abs(cy - 30) < 8, f"{name}: centroid ({cx:.1f}, {cy:.1f}) far from the centre")
        px, _ = read_image(out)
        # Thick white cumulus: the opaque core is bright (sRGB > 0.6) with default shading.
        core = px[..., 3] > 0.95
        check(core.sum() > 50, f"{name}: no opaque core with the default kappa")
        check(px[core][:, :3].mean() > 0.6, f"{name}: core not white ({px[core][:, :3].mean():.2f})")


def case_pov(c):
    """--export-pov: POV-Ray renders the same cloud into the same pixels as cloudrender
    --transparent (alpha masks, IoU >= 0.9), for a front and an oblique camera."""
    if not shutil.which("povray"):
        return SKIP
    g = blob_cloud()
    vdb.write(c.path("blobs.vdb"), grids=[g])
    for view, cam in (("front", []), ("oblique", ["--camera", "60,35,70", "--look-at", "0,2,0"])):
        pov = c.path(f"{view}.pov")
        ours = c.path(f"{view}_ours.png")
        run([c.exe, c.path("blobs.vdb"), "-o", ours, "--export-pov", pov, "--res", "96x64", "--kappa", "0.15",
             "--transparent", "--quiet", *cam])
        check(os.path.exists(pov[:-4] + ".df3"), "no df3 written")
        theirs = c.path(f"{view}_pov.png")
        # Run from another folder: the .pov must find its df3 anyway.
        run(["povray", f"+I{pov}", f"+O{theirs}", "+W96", "+H64", "+UA", "-D", "-V", "+FN"], timeout=120, expect=0)
        a, b = alpha_mask(ours), alpha_mask(theirs)
        check(a.sum() > 200, f"{view}: cloudrender mask has {a.sum()} pixels")
        score = iou(a, b)
        print(f"pov {view}: IoU {score:.3f} ({a.sum()} vs {b.sum()} pixels)")
        check(score >= 0.9, f"{view}: POV-Ray and cloudrender masks differ: IoU {score:.3f}")
    # Without --transparent the .pov has a sky and no +UA alpha hole.
    run([c.exe, c.path("blobs.vdb"), "--export-pov", c.path("sky.pov"), "--res", "48x32", "--quiet"])
    text = open(c.path("sky.pov")).read()
    check("sky_sphere" in text and "right <-" in text, "sky or mirrored camera missing from the .pov")
    # The df3: big-endian sizes = active box + 2 (padding), values scaled to 65535 at most.
    df3 = open(c.path("front.df3"), "rb").read()
    nx, ny, nz = (int.from_bytes(df3[i:i + 2], "big") for i in (0, 2, 4))
    lo, hi = g.evalActiveVoxelBoundingBox()
    check((nx, ny, nz) == tuple(h - l + 3 for l, h in zip(lo, hi)), f"df3 size {nx}x{ny}x{nz} for box {lo}..{hi}")
    vals = np.frombuffer(df3[6:], dtype=">u2").reshape(nz, ny, nx)
    check(vals.max() == 65535 and vals[0].max() == 0 and vals[-1].max() == 0 and vals[:, :, 0].max() == 0,
          "df3 not scaled to 65535 or not padded")


CASES = {n[5:]: f for n, f in globals().items() if n.startswith("case_")}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", required=True, choices=sorted(CASES))
    ap.add_argument("--cloudrender", required=True)
    ap.add_argument("--cloudbake", default="")
    ap.add_argument("--examples", default=os.path.join(HERE, "..", "..", "examples"))
    ap.add_argument("--golden", default=os.path.join(HERE, "golden"))
    ap.add_argument("--update-golden", action="store_true")
    a = ap.parse_args()
    c = Ctx(a)
    try:
        rc = CASES[a.case](c)
    except Failure as e:
        print(f"FAIL {a.case}: {e}", file=sys.stderr)
        print(f"(files kept in {c.tmp})", file=sys.stderr)
        return 1
    shutil.rmtree(c.tmp, ignore_errors=True)
    if rc == SKIP:
        print(f"SKIP {a.case}: a required tool is not installed")
        return SKIP
    print(f"PASS {a.case}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
