#!/usr/bin/python3
"""Limits are checked before anything is allocated.

Voxel estimates past --max-voxels or the machine's memory, image sides past 65536,
w·h past 32 bits, absurd octave, field and variation counts, absurd ray steps: each
refused (exit 4, or 2 for a flag out of its documented range) with the estimate in the
message, no file left. "Before allocation" is proved, not timed: outside the sanitizer
build every run has RLIMIT_AS = 2 GiB (`ulimit -v`), so an attempted allocation of the
refused size would fail with "out of memory" instead of the estimate; and each run's
peak RSS (wait4) must stay under 512 MiB. Seconds are printed, never asserted.
"""
import json
import os
import re
import resource
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import robust  # noqa: E402

GIB = 1 << 30
RSS_LIMIT_KIB = 512 * 1024
ESTIMATE = r"\d[\d,.']*\s*(k|M|G|T|P|E|thousand|million|billion)?\b"


def limits(args):
    return {} if args.sanitized else {resource.RLIMIT_AS: 2 * GIB}


def environment(args):
    """ASan reserves terabytes of address space, so RLIMIT_AS cannot be used under it:
    its own hard RSS limit stands in (the process dies with an ASan report past 2 GiB)."""
    if not args.sanitized:
        return None
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = (env.get("ASAN_OPTIONS", "") + ":hard_rss_limit_mb=2048").lstrip(":")
    return env


def huge_template(t):
    t["voxel_size"] = 1.0
    t["ellipsoids"] = [{"center": [0, 0, 0], "radii": [1e6, 1e5, 1e6]}]


def memory_template(t):
    # ~2e12 voxels inside the leaf boxes: below --max-voxels 2^50, ~30 TB at 16 B a voxel.
    t["voxel_size"] = 1.0
    t["ellipsoids"] = [{"center": [0, 0, 0], "radii": [1e4, 5e3, 1e4]}]


class Limits(robust.RobustCase):
    title = "limits before allocation"
    scratch_prefix = "robust-limits-"

    def test_refused_before_allocation(self):
        args, scratch = self.args, self.scratch
        if not args.cloudbake and not args.cloudrender:
            self.skipTest("neither executable is built")
        out = scratch.sub("out")
        timeout = 120 if args.sanitized else 60
        self.cases(args, scratch, out, timeout)

    def cases(self, args, scratch, out, timeout):
        """Every case: refused (or accepted) as documented, under RLIMIT_AS and 512 MiB peak RSS."""
        def case(name, program, argv, codes, words=(), regex=(), expect_ok=False):
            if not self.wanted(name):
                return
            with self.case(name):
                one(name, program, argv, codes, words, regex, expect_ok)

        def one(name, program, argv, codes, words, regex, expect_ok):
            exe = self.executable(name, program)
            r = robust.run([exe] + argv, timeout=timeout, limits=limits(args), env=environment(args))
            if expect_ok:
                problems = [] if r.rc == 0 else ["exit %s, expected 0 (%s)" % (r.describe(), robust.excerpt(r.err))]
                if r.crashed():
                    problems = ["crash/hang: %s" % r.describe()]
            else:
                problems = robust.check_error(r, codes, program, words, regex)
                if "out of memory" in r.err.lower():
                    problems.append("an allocation was attempted (out of memory under RLIMIT_AS) instead of an estimate")
            if r.maxrss_kib > RSS_LIMIT_KIB:
                problems.append("peak RSS %d MiB > 512 MiB" % (r.maxrss_kib // 1024))
            left = robust.listing(out)
            if expect_ok:
                for n in left:
                    os.unlink(os.path.join(out, n))
                left = []
            elif left:
                problems.append("left in output folder: %s" % left)
                for n in left:
                    os.unlink(os.path.join(out, n))
            note = "%.2f s, %d MiB peak; %s" % (r.seconds, r.maxrss_kib // 1024, robust.excerpt(r.err, 90))
            self.add(name, r, problems, files_left=",".join(left) or "none", note=note)

        small = scratch.write("in/small.json", robust.small_template())
        huge = scratch.write("in/huge.json", robust.small_template(extra=huge_template))
        vdb = os.path.join(out, "x.vdb")

        # --- baker ---------------------------------------------------------------------
        case("bake: 1e6 m cloud at 1 m voxels (default --max-voxels)", "cloudbake", [huge, "-o", vdb], (4,),
             ["max-voxels"], [ESTIMATE])
        # Fails as of 2026-12-14 (bake): an explicit --max-voxels above what the machine can
        # hold is trusted; the bake starts and dies "out of memory" after ~40 s under RLIMIT_AS.
        mem = scratch.write("in/memory.json", robust.small_template(extra=memory_template))
        case("bake: 2e12-voxel cloud with --max-voxels 2^50 (past the machine's memory)", "cloudbake",
             [mem, "-o", vdb, "--max-voxels", str(1 << 50)], (4,), ["memory"],
             [ESTIMATE, r"need about [0-9.]+ [KMGTP]iB, more than half of the memory"])
        case("bake: --max-voxels 1000", "cloudbake", [small, "-o", vdb, "--max-voxels", "1000"], (4,),
             ["1000"], [ESTIMATE, r"an estimated [0-9.e+]+ active voxels .* exceeds --max-voxels 1000"])
        case("bake: --voxel-size 0.01 on a 1.4 km cloud", "cloudbake", [small, "-o", vdb, "--voxel-size", "0.01"],
             (4,), ["max-voxels"], [ESTIMATE])
        case("bake: --voxel-size 2e-5 (below the documented 1e-4)", "cloudbake", [small, "-o", vdb, "--voxel-size", "2e-5"],
             (2,), [], [re.escape("--voxel-size: found voxel size 2e-05, expected at least 1e-4")])
        case("bake: --voxel-size 1e-300", "cloudbake", [small, "-o", vdb, "--voxel-size", "1e-300"], (2,),
             ["voxel"], [re.escape("--voxel-size: found voxel size 1e-300, too small")])
        case("bake: --max-voxels 0", "cloudbake", [small, "-o", vdb, "--max-voxels", "0"], (2,), ["max-voxels"])
        case("bake: --max-voxels 2^64", "cloudbake", [small, "-o", vdb, "--max-voxels", str(1 << 64)], (2,),
             ["max-voxels"])
        case("bake: --variations 1000000000", "cloudbake", [small, "-o", vdb, "--variations", "1000000000"], (2, 4),
             ["variations"])
        case("bake: --variations 0", "cloudbake", [small, "-o", vdb, "--variations", "0"], (2,), ["variations"])
        case("bake: --threads 1000000", "cloudbake", [small, "-o", vdb, "--threads", "1000000"], (2,), ["threads"])

        def octaves(n):
            return lambda t: t["noise"].__setitem__("octaves", n)
        for n in (31, 1000000, 2 ** 40):
            p = scratch.write("in/octaves_%d.json" % n, robust.small_template(extra=octaves(n)))
            case("bake: octaves %d" % n, "cloudbake", [p, "-o", vdb], (2, 4), ["octaves"])

        # Derived octave counts: a noise domain where one voxel is 1e-300 long would ask for
        # ~1000 octaves; float noise cannot use more than ~30. Refused or capped, never a hang.
        def tiny_scale(t):
            t["noise"]["scale"] = 1e300
        p = scratch.write("in/scale_1e300.json", robust.small_template(extra=tiny_scale))
        case("bake: noise.scale 1e300 (derived octaves ~1000)", "cloudbake", [p, "-o", vdb, "--quiet"], (2, 4),
             ["scale"])

        def world_feature(t):
            t["noise"] = {"seed": 0, "space": "world", "feature_size": 1e300}
        p = scratch.write("in/feature_1e300.json", robust.small_template(extra=world_feature))
        case("bake: world feature_size 1e300 (derived octaves ~1000)", "cloudbake", [p, "-o", vdb, "--quiet"],
             (2, 4), ["feature_size"])

        # Scene limits: absurd field counts, a field that cannot be packed.
        tdir = os.path.dirname(small)

        def field_scene(name, count, spacing=100.0, area=8000):
            s = {"cloudbake": 1, "name": name, "fields": [
                {"template": "small.json", "count": count, "area": {"min": [-area, -area], "max": [area, area]},
                 "altitude": 0.0, "min_spacing": spacing, "seed": 7}]}
            return scratch.write("in/%s.json" % name, json.dumps(s))
        case("scene: field count 10^9", "cloudbake", [field_scene("count_1e9", 10 ** 9), "-o", vdb], (2, 4),
             ["count"], [ESTIMATE])
        case("scene: field count 2^31", "cloudbake", [field_scene("count_2p31", 2 ** 31), "-o", vdb], (2, 4),
             ["count"])
        case("scene: 1000 clouds 5 km apart in a 2 km square", "cloudbake",
             [field_scene("unpackable", 1000, spacing=5000, area=1000), "-o", vdb], (2, 4), ["count"])
        assert tdir

        # --- renderer ------------------------------------------------------------------
        fog = os.path.join(scratch.sub("vdb"), "fog.vdb")
        robust.make_fog_vdb(fog)
        png = os.path.join(out, "x.png")
        side = ["65536"]
        for res, codes, words, rx in [
            ("65537x100", (2, 4), side, []),
            ("100x65537", (2, 4), side, []),
            ("65536x65536", (4,), [], [r"4294967296|4[.,]29\s*G|GiB|TiB"]),   # w·h = 2^32: overflows 32 bits
            ("46341x46341", (4,), [], [r"2147488281|2[.,]15\s*G|GiB"]),       # w·h just past 2^31
            ("60000x60000", (4,), [], [r"3600000000|3[.,]6\d*\s*G|GiB"]),
            ("4294967297x1", (2, 4), [], []),                                  # 2^32+1 wraps to 1 in 32 bits
            ("0x100", (2,), ["res"], []),
            ("-1x100", (2,), ["res"], []),
            ("100x", (2,), ["res"], []),
            ("x100", (2,), ["res"], []),
            ("10.5x10", (2,), ["res"], []),
            ("100x100x3", (2,), ["res"], []),
            ("abc", (2,), ["res"], []),
        ]:
            case("render: --res %s" % res, "cloudrender", [fog, "-o", png, "--res", res], codes, words, rx)
        case("render: --res 65536x1 (largest side, few pixels) is accepted", "cloudrender",
             [fog, "-o", png, "--res", "65536x1", "--quiet"], (0,), expect_ok=True)
        for flag, value in [("--step", "0"), ("--step", "-1"), ("--step", "nan"), ("--fov", "0"), ("--fov", "180"),
                            ("--fov", "nan"), ("--kappa", "-1"), ("--kappa", "nan"), ("--kappa", "inf"),
                            ("--threads", "-1"), ("--camera", "nan,0,0"), ("--camera", "1,2"),
                            ("--up", "0,0,0")]:
            case("render: %s %s" % (flag, value), "cloudrender", [fog, "-o", png, "--res", "64x48", flag, value], (2,),
                 [flag.lstrip("-")])
        case("render: --step 1e-9 (10^10 samples per ray)", "cloudrender",
             [fog, "-o", png, "--res", "64x48", "--step", "1e-9"], (2, 4), ["step"])
        case("render: camera at the look-at point", "cloudrender",
             [fog, "-o", png, "--res", "64x48", "--camera", "1,2,3", "--look-at", "1,2,3"], (2,), ["camera"])
        case("render: up parallel to the view", "cloudrender",
             [fog, "-o", png, "--res", "64x48", "--camera", "0,100,0", "--look-at", "0,0,0", "--up", "0,1,0"], (2,),
             ["up"])


if __name__ == "__main__":
    robust.main()
