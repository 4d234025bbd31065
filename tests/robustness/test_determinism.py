#!/usr/bin/python3
"""Issue 5 case 9: bake and render twice each at --threads 1, 2 and 8: the same bytes every time.

Bakes: a template (.vdb), the same with --half, a NanoVDB file (.nvdb), and a field scene.
Renders: PNG and EXR of a baked grid, and of a grid made with pyopenvdb with an odd
transform. Every output's SHA-256 must be identical across the six runs.
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import robust  # noqa: E402

THREADS = (1, 2, 8)


def main():
    args = robust.parse_args()
    table = robust.Table("determinism across --threads (issue 5 case 9)", args)
    scratch = robust.Scratch(args, "robust-determinism-")
    timeout = 600 if args.sanitized else 180

    def same_bytes(name, argv_for, ext):
        if not table.wanted(name):
            return None
        hashes, last, first_out = [], None, None
        problems = []
        for threads in THREADS:
            for rep in (1, 2):
                target = os.path.join(scratch.sub("out%d" % len(table.rows)), "t%d_r%d%s" % (threads, rep, ext))
                r = robust.run(argv_for(target) + ["--threads", str(threads)], timeout=timeout)
                last = r
                if r.rc != 0 or not os.path.exists(target):
                    problems.append("--threads %d run %d: exit %s %s" % (threads, rep, r.describe(),
                                                                         robust.excerpt(r.err, 80)))
                    break
                hashes.append((threads, rep, robust.sha256(target)))
                first_out = first_out or target
            if problems:
                break
        distinct = sorted({h for _, _, h in hashes})
        if len(distinct) > 1:
            groups = ["--threads %d #%d: %s" % (t, k, h[:12]) for t, k, h in hashes]
            problems.append("%d different outputs: %s" % (len(distinct), "; ".join(groups)))
        note = "%d runs, sha256 %s" % (len(hashes), distinct[0][:16] if len(distinct) == 1 else "DIFFER")
        table.add(name, last, problems, note=note)
        return first_out if not problems else None

    try:
        grid = None
        if args.cloudbake:
            tpl = scratch.write("in/t.json", robust.small_template(voxel_size=25.0, extra=lambda t: t.__setitem__(
                "variation", {"seed": 4, "position": 0.5, "radius": 0.1})))
            grid = same_bytes("bake template -> .vdb", lambda o: [args.cloudbake, tpl, "-o", o, "--quiet"], ".vdb")
            same_bytes("bake template --half -> .vdb", lambda o: [args.cloudbake, tpl, "-o", o, "--quiet", "--half"],
                       ".vdb")
            same_bytes("bake template -> .nvdb", lambda o: [args.cloudbake, tpl, "-o", o, "--quiet"], ".nvdb")
            scene = {"cloudbake": 1, "name": "det field", "voxel_size": 60.0,
                     "fields": [{"template": "t.json", "count": 6, "area": {"min": [-6000, -6000], "max": [6000, 6000]},
                                 "altitude": 0.0, "min_spacing": 2500.0, "scale": [0.7, 1.3], "seed": 11}]}
            sc = scratch.write("in/scene.json", json.dumps(scene))
            same_bytes("bake field scene -> .vdb", lambda o: [args.cloudbake, sc, "-o", o, "--quiet"], ".vdb")
        if args.cloudrender:
            if grid is None:
                grid = robust.make_fog_vdb(os.path.join(scratch.sub("in"), "fog.vdb"), dim=24)
            for ext in (".png", ".exr"):
                same_bytes("render baked grid -> %s" % ext,
                           lambda o: [args.cloudrender, grid, "-o", o, "--quiet", "--res", "160x107"], ext)
            import pyopenvdb as vdb
            g = vdb.FloatGrid()
            g.name = "smoke"
            g.fill((0, 0, 0), (20, 9, 14), 0.8, True)
            acc = g.getAccessor()
            for i in range(0, 20, 3):
                acc.setValueOn((i, 4, 7), 2.0)
            t = vdb.createLinearTransform(voxelSize=0.25)
            t.rotate(0.4, vdb.Axis.Y)
            t.scale((1.0, 2.0, 0.5))
            t.translate((3.0, -1.0, 2.0))
            g.transform = t
            odd = os.path.join(scratch.sub("in"), "odd.vdb")
            vdb.write(odd, grids=[g])
            same_bytes("render rotated, non-uniform grid -> .png",
                       lambda o: [args.cloudrender, odd, "-o", o, "--quiet", "--res", "160x107", "--transparent"],
                       ".png")
        if not args.cloudbake and not args.cloudrender:
            print("skipped: neither executable is built")
            sys.exit(robust.SKIP)
    finally:
        scratch.close()
    table.finish()


if __name__ == "__main__":
    main()
