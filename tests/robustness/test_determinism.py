#!/usr/bin/python3
"""Bake and render twice each at --threads 1, 2 and 8: the same bytes every time.

Bakes: a template (.vdb), the same with --half, a NanoVDB file (.nvdb), and a field scene.
Renders: PNG and EXR of a baked grid, and of a grid made with pyopenvdb with an odd
transform. Every output's SHA-256 must be identical across the six runs. A different
--seed must change the bytes of the template and of the field scene (so the seed reaches
the output, and equal hashes are not equal by accident).
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import robust  # noqa: E402

THREADS = (1, 2, 8)


class Determinism(robust.RobustCase):
    title = "determinism across --threads"
    scratch_prefix = "robust-determinism-"

    def test_same_bytes_for_any_thread_count(self):
        args, scratch = self.args, self.scratch
        timeout = 600 if args.sanitized else 180
        if not args.cloudbake and not args.cloudrender:
            self.skipTest("neither executable is built")

        def same_bytes(name, argv_for, ext):
            """Six runs (--threads 1, 2, 8, twice each): the same SHA-256. Returns the first output."""
            if not self.wanted(name):
                return None
            with self.case(name):
                hashes, last, first_out = [], None, None
                problems = []
                for threads in THREADS:
                    for rep in (1, 2):
                        target = os.path.join(scratch.sub("out%d" % len(self.rows)), "t%d_r%d%s" % (threads, rep, ext))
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
                self.add(name, last, problems, note=note)
                return first_out
            return None

        def other_seed(name, argv, reference):
            """--seed 99 gives other bytes than the default seed's `reference` output."""
            if not self.wanted(name) or reference is None:
                return
            with self.case(name):
                target = os.path.join(scratch.sub("seed%d" % len(self.rows)), "s" + os.path.splitext(reference)[1])
                r = robust.run(argv + ["-o", target, "--quiet", "--seed", "99"], timeout=timeout)
                problems = []
                if r.rc != 0 or not os.path.exists(target):
                    problems.append("exit %s %s" % (r.describe(), robust.excerpt(r.err, 80)))
                elif robust.sha256(target) == robust.sha256(reference):
                    problems.append("--seed 99 wrote the same bytes as the default seed")
                self.add(name, r, problems, note="compared with %s" % os.path.basename(reference))

        grid = None
        if args.cloudbake:
            tpl = scratch.write("in/t.json", robust.small_template(voxel_size=25.0, extra=lambda t: t.__setitem__(
                "variation", {"seed": 4, "position": 0.5, "radius": 0.1})))
            grid = same_bytes("bake template -> .vdb", lambda o: [args.cloudbake, tpl, "-o", o, "--quiet"], ".vdb")
            other_seed("bake template --seed 99 -> other bytes", [args.cloudbake, tpl], grid)
            same_bytes("bake template --half -> .vdb", lambda o: [args.cloudbake, tpl, "-o", o, "--quiet", "--half"],
                       ".vdb")
            same_bytes("bake template -> .nvdb", lambda o: [args.cloudbake, tpl, "-o", o, "--quiet"], ".nvdb")
            scene = {"cloudbake": 1, "name": "det field", "voxel_size": 60.0,
                     "fields": [{"template": "t.json", "count": 6, "area": {"min": [-6000, -6000], "max": [6000, 6000]},
                                 "altitude": 0.0, "min_spacing": 2500.0, "scale": [0.7, 1.3], "seed": 11}]}
            sc = scratch.write("in/scene.json", json.dumps(scene))
            field = same_bytes("bake field scene -> .vdb", lambda o: [args.cloudbake, sc, "-o", o, "--quiet"], ".vdb")
            other_seed("bake field scene --seed 99 -> other bytes", [args.cloudbake, sc], field)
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


if __name__ == "__main__":
    robust.main()
