#!/usr/bin/python3
"""NaN and Inf never reach a grid or an image.

Baker: extreme but syntactically valid templates (density_scale up to 1e300, falloff
1e300, boundaries 0 and 1e300, a 1e-300 radius, noise coordinates near 5e11, world-space
feature sizes 1e-300 / 1e-10, ...). Each is either refused (exit 2 or 4, with a message)
or baked; a baked grid is read back with pyopenvdb: every active value finite and > 0,
background 0, class fog volume.

Renderer: grids made with pyopenvdb whose voxels hold NaN, +Inf, -Inf, negative, 1e38
and denormal values, a NaN background, a 1e30 voxel size, and extreme --kappa values,
rendered to EXR (and PNG): every EXR pixel finite (read with OpenImageIO's Python
bindings), colours >= 0, alpha in [0, 1]; or the input refused with exit 3.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import robust  # noqa: E402


def grid_problems(path):
    import pyopenvdb as vdb
    problems = []
    grids = vdb.readAll(path)[0]
    dens = [g for g in grids if g.name == "density"]
    if not dens:
        return ["no density grid in %s" % [g.name for g in grids]], "no grid"
    g = dens[0]
    if g.background != 0.0:
        problems.append("background %r" % g.background)
    if g.gridClass != vdb.GridClass.FOG_VOLUME:
        problems.append("class %s" % g.gridClass)
    n = bad = nonpos = 0
    for item in g.citerOnValues():
        n += 1
        v = item.value
        if not math.isfinite(v):
            bad += 1
        elif v <= 0.0:
            nonpos += 1
    if bad:
        problems.append("%d non-finite active values" % bad)
    if nonpos:
        problems.append("%d active values <= 0" % nonpos)
    lo, hi = g.evalMinMax() if n else (0.0, 0.0)
    return problems, "%d active, values in [%.3g, %.3g]" % (g.activeVoxelCount(), lo, hi)


def image_problems(path):
    import numpy as np
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(path)
    if inp is None:
        return ["OpenImageIO cannot open it: %s" % oiio.geterror()], ""
    spec = inp.spec()
    px = inp.read_image("float")
    inp.close()
    px = np.asarray(px, dtype=np.float64).reshape(spec.height, spec.width, spec.nchannels)
    problems = []
    nonfinite = int((~np.isfinite(px)).sum())
    if nonfinite:
        problems.append("%d non-finite channel values" % nonfinite)
    finite = np.where(np.isfinite(px), px, 0.0)
    if (finite[..., :3] < 0).any():
        problems.append("negative colour")
    if spec.nchannels >= 4 and ((finite[..., 3] < 0) | (finite[..., 3] > 1)).any():
        problems.append("alpha outside [0, 1]")
    return problems, "%dx%dx%d, max %.3g" % (spec.width, spec.height, spec.nchannels, float(finite.max()))


def judge(r, target, out, check, refused_codes, program=None):
    """Classify one run: a crash, a clean output (checked by `check`), a refusal with one of
    `refused_codes`, or anything else; then remove what was left in `out`.
    Returns (problems, note, left)."""
    problems, note = [], ""
    if r.crashed():
        problems.append("crash/hang: %s" % r.describe())
    elif r.rc == 0:
        if not os.path.exists(target):
            problems.append("exit 0 but no output")
        else:
            problems, note = check(target)
            os.unlink(target)
    elif r.rc in refused_codes:
        note = "refused: " + robust.excerpt(r.err, 90)
        if program and not r.err.startswith(program + ":"):
            problems.append("message does not start with '%s:'" % program)
    else:
        problems.append("exit %s" % r.describe())
    left = robust.listing(out)
    if left:
        problems.append("left: %s" % left)
        for n in left:
            os.unlink(os.path.join(out, n))
    return problems, note, left


class Numbers(robust.RobustCase):
    title = "numbers: NaN/Inf never reach a grid or an image"
    scratch_prefix = "robust-numbers-"

    def test_no_nan_or_inf_in_grids_and_images(self):
        args, scratch = self.args, self.scratch
        timeout = 300 if args.sanitized else 120
        if not args.cloudbake and not args.cloudrender:
            self.skipTest("neither executable is built")
        if args.cloudbake:
            def t_set(path, value):
                def f(t):
                    node = t
                    for k in path[:-1]:
                        node = node[k]
                    node[path[-1]] = value
                return f

            def ell(center, radii):
                return lambda t: t.__setitem__("ellipsoids", [{"center": center, "radii": radii}])

            def compose(*fs):
                def f(t):
                    for g in fs:
                        g(t)
                return f
            world = lambda fs: t_set(["noise"], {"seed": 0, "space": "world", "feature_size": fs})  # noqa: E731
            cases = [
                ("density_scale 1e38", t_set(["density_scale"], 1e38)),
                ("density_scale 3e38 (2x over FLT_MAX)", t_set(["density_scale"], 3e38)),
                ("density_scale 1e300", t_set(["density_scale"], 1e300)),
                ("density_scale 1e-300", t_set(["density_scale"], 1e-300)),
                ("falloff 1e300", t_set(["threshold", "falloff"], 1e300)),
                ("falloff 0, boundary 0", compose(t_set(["threshold", "falloff"], 0.0),
                                                  t_set(["threshold", "boundary"], 0.0))),
                ("boundary 1e300 (nothing passes)", t_set(["threshold", "boundary"], 1e300)),
                ("radius 1e-300", ell([0, 1200, 0], [1e-300, 350, 500])),
                ("centre at x = 5e11, 1 km voxels", compose(ell([5e11, 0, 0], [1e5, 5e4, 1e5]),
                                                            t_set(["voxel_size"], 1000.0))),
                ("centre at 9.9e11 (just inside the 1e12 limit)", compose(ell([9.9e11, 0, 0], [1e5, 5e4, 1e5]),
                                                                          t_set(["voxel_size"], 1000.0))),
                ("noise.scale 1e-300", t_set(["noise", "scale"], 1e-300)),
                ("noise.scale 1e6", t_set(["noise", "scale"], 1e6)),
                ("world feature_size 1e-300", world(1e-300)),
                ("world feature_size 1e-10 (noise at 1e13)", world(1e-10)),
                ("variation radius 0.9, position 1e6", t_set(["variation"], {"seed": 3, "position": 1e6,
                                                                             "radius": 0.9})),
                ("octaves 30", t_set(["noise", "octaves"], 30)),
                ("noise seed -2^53", t_set(["noise", "seed"], -(2 ** 53))),
            ]
            out = scratch.sub("bake")
            for name, edit in cases:
                name = "bake: " + name
                if not self.wanted(name):
                    continue
                with self.case(name):
                    tpl = scratch.write("in/%d.json" % len(self.rows), robust.small_template(voxel_size=40.0, extra=edit))
                    target = os.path.join(out, "c.vdb")
                    r = robust.run([args.cloudbake, tpl, "-o", target, "--quiet"], timeout=timeout)
                    problems, note, left = judge(r, target, out, grid_problems, (2, 4), program="cloudbake")
                    self.add(name, r, problems, files_left=",".join(left) or "none", note=note)

        if args.cloudrender:
            import pyopenvdb as vdb
            out = scratch.sub("render")

            def grid_with(values, background=0.0, voxel=10.0):
                g = vdb.FloatGrid(background)
                g.name = "density"
                g.gridClass = vdb.GridClass.FOG_VOLUME
                g.fill((0, 0, 0), (15, 15, 15), 0.5, True)
                acc = g.getAccessor()
                for i, v in enumerate(values):
                    for j in range(4):
                        acc.setValueOn((4 + i % 8, 4 + j, 4 + (i * 3) % 8), v)
                g.transform = vdb.createLinearTransform(voxelSize=voxel)
                return g
            nan, inf = float("nan"), float("inf")
            grids = [
                ("NaN voxels", grid_with([nan] * 6), []),
                ("+Inf voxels", grid_with([inf] * 6), []),
                ("-Inf voxels", grid_with([-inf] * 6), []),
                ("NaN, Inf, -Inf, -1, 1e38, 1e-40 voxels", grid_with([nan, inf, -inf, -1.0, 1e38, 1e-40]), []),
                ("every voxel 1e38", grid_with([1e38] * 64), []),
                ("NaN background", grid_with([], background=nan), []),
                ("Inf background", grid_with([], background=inf), []),
                ("voxel size 1e30", grid_with([1.0], voxel=1e30), []),
                ("voxel size 1e-4", grid_with([1.0], voxel=1e-4), []),   # OpenVDB refuses to make smaller ones
                ("--kappa 1e30", grid_with([1.0]), ["--kappa", "1e30"]),
                ("--kappa 1e-30", grid_with([1.0]), ["--kappa", "1e-30"]),
                ("--kappa 0", grid_with([1.0]), ["--kappa", "0"]),
                ("NaN voxels, --transparent", grid_with([nan] * 6), ["--transparent"]),
                ("Inf voxels, --step 0.25", grid_with([inf] * 6), ["--step", "0.25"]),
            ]
            for name, g, extra in grids:
                name = "render: " + name
                if not self.wanted(name):
                    continue
                p = os.path.join(scratch.sub("vdb"), "%d.vdb" % len(self.rows))
                vdb.write(p, grids=[g])
                for ext in (".exr", ".png"):
                    with self.case("%s -> %s" % (name, ext)):
                        target = os.path.join(out, "img" + ext)
                        r = robust.run([args.cloudrender, p, "-o", target, "--quiet", "--res", "48x32"] + extra,
                                       timeout=timeout)
                        problems, note, left = judge(r, target, out, image_problems, (2, 3))
                        self.add("%s -> %s" % (name, ext), r, problems, files_left=",".join(left) or "none", note=note)


if __name__ == "__main__":
    robust.main()
