"""Helper of tests/bench/reference_noise: cloudrender --lighting reference against Cycles at
equal noise, side by side in one run.

For each scene (the light crosscheck's cases, tests/crosscheck/test_light_reference.py):
Cycles renders --cycles-samples samples with seeds 0 and 1; its noise is the RMS of the
Rec. 709 luminance difference of the two images inside the cloud (cloudrender's alpha > 0.1,
full resolution, no filter). cloudrender renders a pilot (--pilot spp, seeds 0 and 1), the
spp that reaches Cycles' noise is predicted from noise ~ 1/sqrt(spp), and that spp is rendered
with seeds 0 and 1. Times are CPU seconds (user + system of the child) per image; the ratio is
Cycles' CPU seconds over ours scaled to exactly Cycles' noise (t x (rms / rms_Cycles)^2).
With --peer EXE another cloudrender (e.g. an earlier commit's) is measured the same way, each
of its runs next to ours. Prints a Markdown table and the load average; writes
WORK/SCENE/side_by_side.png (ours at equal noise, Cycles; seed 0).
"""
import argparse
import math
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "crosscheck"))
import harness  # noqa: E402
import test_light_reference as tlr  # noqa: E402


def cpu_run(cmd):
    r, cpu = tlr.cpu_seconds(cmd)
    if r.returncode != 0:
        sys.exit("%s failed: %s" % (" ".join(cmd), r.stderr[-2000:]))
    return cpu


def rms_difference(a, b, mask):
    d = harness.luminance(a) - harness.luminance(b)
    return float(np.sqrt(np.mean(d[mask] ** 2)))


class Renderer:
    def __init__(self, exe, vdb, scene, work, tag, threads):
        self.exe, self.vdb, self.scene, self.work, self.tag, self.threads = exe, vdb, scene, work, tag, threads

    def render(self, spp, seed):
        out = os.path.join(self.work, "%s_%d_%d.exr" % (self.tag, spp, seed))
        cpu = cpu_run([self.exe, self.vdb, "--scene", self.scene, "--lighting", "reference", "--spp", str(spp),
                       "--seed", str(seed), "--transparent", "-o", out, "--threads", str(self.threads), "--quiet"])
        return harness.read_image(out), cpu

    def pair(self, spp):
        a, ca = self.render(spp, 0)
        b, cb = self.render(spp, 1)
        return a, b, 0.5 * (ca + cb)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--res", type=lambda s: tuple(int(v) for v in s.split("x")), default=(160, 107))
    ap.add_argument("--cycles-samples", type=int, default=512)
    ap.add_argument("--volume-bounces", type=int, default=512)
    ap.add_argument("--pilot", type=int, default=128)
    ap.add_argument("--case", action="append", help="a case of test_light_reference.py (default: congestus_front, cube_tau2, tall_thin)")
    ap.add_argument("--peer", help="another cloudrender, measured beside this one")
    ap.add_argument("--no-cycles", type=int, metavar="SPP",
                    help="no Cycles: ours (and --peer) at SPP, their noise, CPU seconds and efficiency 1 / (rms^2 x CPU s)")
    ap.add_argument("--work", help="folder for the grids and images (default: a temporary one)")
    a = ap.parse_args()
    cloudrender = os.path.join(a.build, "render", "cloudrender")
    cloudbake = os.path.join(a.build, "bake", "cloudbake")
    examples = os.path.join(a.root, "examples")
    python_dir = os.path.join(a.root, "python")
    work = a.work or tempfile.mkdtemp(prefix="reference_noise_")
    names = a.case or ["congestus_front", "cube_tau2", "tall_thin"]
    g = "%.6f" % harness.g_of_u(0.75)
    rows = []
    for name, source, kappa, overrides in tlr.CASES:
        if name not in names:
            continue
        cw = os.path.join(work, name)
        vdb, scene_path, scene = tlr.prepare_case(cw, examples, cloudbake, a.res, source, kappa, overrides)
        w, h = scene["camera"]["resolution"]
        renderers = [Renderer(cloudrender, vdb, scene_path, cw, "ours", a.threads)]
        if a.peer:
            renderers.append(Renderer(a.peer, vdb, scene_path, cw, "peer", a.threads))
        if a.no_cycles:
            pairs = [r.pair(a.no_cycles) for r in renderers]
            mask = pairs[0][0][..., 3] > 0.1
            effs = []
            for r, (fa, fb, cpu) in zip(renderers, pairs):
                rms = rms_difference(fa, fb, mask)
                effs.append(1.0 / (rms * rms * cpu))
                print("%s %s: %d spp %.2f s rms %.5f efficiency %.0f (%.2fx the first)"
                      % (name, r.tag, a.no_cycles, cpu, rms, effs[-1], effs[-1] / effs[0]), flush=True)
            continue
        cyc, cyc_cpu = [], []
        for seed in (0, 1):
            out = os.path.join(cw, "cycles_%d.exr" % seed)
            cyc_cpu.append(cpu_run([a.blender, "-b", "--factory-startup", "-P", os.path.join(python_dir, "blender_render.py"),
                                    "--", vdb, out, "--scene", scene_path, "--res", "%dx%d" % (w, h),
                                    "--samples", str(a.cycles_samples), "--volume-bounces", str(a.volume_bounces),
                                    "--anisotropy", g, "--albedo", "1", "--transparent", "--threads", str(a.threads),
                                    "--seed", str(seed)]))
            cyc.append(harness.read_image(out))
        # The pilots, side by side; the mask is our pilot's alpha.
        pilots = [r.pair(a.pilot) for r in renderers]
        mask = pilots[0][0][..., 3] > 0.1
        rms_c = rms_difference(cyc[0], cyc[1], mask)
        mean_c = 0.5 * float(harness.luminance(cyc[0])[mask].mean() + harness.luminance(cyc[1])[mask].mean())
        print("%s: Cycles %d samples, rms %.4f, mean luminance %.4f inside the cloud, relative noise %.4f"
              % (name, a.cycles_samples, rms_c, mean_c, rms_c / mean_c), flush=True)
        cyc_s = sum(cyc_cpu) / 2
        spps = []
        for (pa, pb, _) in pilots:
            rms_p = rms_difference(pa, pb, mask)
            spps.append(max(1, int(math.ceil(a.pilot * (rms_p / rms_c) ** 2))))
        finals = [r.pair(spp) for r, spp in zip(renderers, spps)]
        # Ours at equal noise beside Cycles (seed 0 of each), over the scene's sky.
        harness.side_by_side([finals[0][0], cyc[0]], os.path.join(cw, "side_by_side.png"))
        for r, spp, (fa, fb, cpu) in zip(renderers, spps, finals):
            rms = rms_difference(fa, fb, mask)
            equal = cpu * (rms / rms_c) ** 2
            rows.append((name, "%dx%d" % (w, h), r.tag, spp, cpu, rms, a.cycles_samples, cyc_s, rms_c, cyc_s / equal))
            print("%s %s: %d spp %.2f s rms %.4f; Cycles %.2f s rms %.4f; %.2fx" % (name, r.tag, spp, cpu, rms, cyc_s, rms_c,
                                                                                    cyc_s / equal), flush=True)
    if rows:
        print("\n| scene | size | build | spp | CPU s | rms | Cycles samples | Cycles CPU s | Cycles rms | ratio at equal noise |")
        print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
        for row in rows:
            print("| %s | %s | %s | %d | %.2f | %.4f | %d | %.2f | %.4f | %.2fx |" % row)
    print("\nload average: %.1f %.1f %.1f; work: %s" % (os.getloadavg() + (work,)))


if __name__ == "__main__":
    main()
