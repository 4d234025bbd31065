"""Helper of tests/bench/physical_vs_reference: cloudrender --lighting physical against the
reference path tracer's time to a converged image of the same scene, at the sizes users render.

Scenes: the congestus at kappa 0.05 with the sun behind the camera (test_light_reference.py's
congestus_front) and figure 4.3 (examples/thesis/figure_4_3.json, baked here). Sizes: --sizes
(default 640x360 and 1920x1080).
 - Physical: one run per size (after one warm-up at the first size), wall and CPU seconds of
   the whole process, --threads --threads.
 - The reference's converged noise: the relative noise (RMS luminance difference of two seeds
   inside the cloud over the mean luminance there) --target-rel, by default Cycles' at 512
   samples on the congestus as tests/bench/reference_noise measures it. The spp that reaches it
   is found at --pilot-size (two seeds at --pilot spp, noise ~ 1/sqrt(spp)).
 - The reference's time: one run at --ref-spp at the smallest size, its render phase scaled by
   spp and by pixel count to each size, plus its fixed phases (read, write). Scaled, not run:
   the table says so.
"""
import argparse
import math
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "crosscheck"))
import harness  # noqa: E402
import test_light_reference as tlr  # noqa: E402


def run(cmd):
    before = os.times()
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = os.times()
    if r.returncode != 0:
        sys.exit("%s failed: %s" % (" ".join(cmd), r.stderr[-2000:]))
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    return wall, cpu, r.stdout + r.stderr


def seconds(log, name):
    m = re.search(r"%s ([0-9.]+) (ms|s)\b" % name, log)
    if not m:
        return 0.0
    return float(m.group(1)) / (1000 if m.group(2) == "ms" else 1)


def size(s):
    w, h = s.split("x")
    return int(w), int(h)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--sizes", type=lambda s: [size(v) for v in s.split(",")], default=[(640, 360), (1920, 1080)])
    ap.add_argument("--pilot-size", type=size, default=(160, 90))
    ap.add_argument("--pilot", type=int, default=128)
    ap.add_argument("--ref-spp", type=int, default=16)
    ap.add_argument("--target-rel", type=float, required=True,
                    help="relative noise of the converged image (tests/bench/reference_noise: Cycles' rms / mean L)")
    ap.add_argument("--work")
    a = ap.parse_args()
    cloudrender = os.path.join(a.build, "render", "cloudrender")
    cloudbake = os.path.join(a.build, "bake", "cloudbake")
    work = a.work or tempfile.mkdtemp(prefix="physical_vs_reference_")
    os.makedirs(work, exist_ok=True)
    scenes = []
    for name, source, kappa, overrides in tlr.CASES:
        if name == "congestus_front":
            vdb, scene_path, _ = tlr.prepare_case(os.path.join(work, name), os.path.join(a.root, "examples"), cloudbake,
                                                  (160, 107), source, kappa, overrides)
            scenes.append(("congestus, kappa 0.05, sun behind the camera", vdb, scene_path))
    fig = os.path.join(a.root, "examples", "thesis", "figure_4_3.json")
    fig_vdb = os.path.join(work, "figure_4_3.vdb")
    if not os.path.exists(fig_vdb):
        run([cloudbake, fig, "-o", fig_vdb, "--quiet"])
    scenes.append(("figure 4.3 (32 congestus over the sea, kappa 0.01)", fig_vdb, fig))
    rows = []
    for label, vdb, scene in scenes:
        base = [cloudrender, vdb, "--scene", scene, "--threads", str(a.threads), "--quiet"]
        # The spp of the converged noise, at the pilot size.
        pw, ph = a.pilot_size
        imgs = []
        for seed in (0, 1):
            out = os.path.join(work, "pilot_%d.exr" % seed)
            run(base + ["--lighting", "reference", "--spp", str(a.pilot), "--seed", str(seed), "--transparent",
                        "--res", "%dx%d" % (pw, ph), "-o", out])
            imgs.append(harness.read_image(out))
        mask = imgs[0][..., 3] > 0.1
        la, lb = harness.luminance(imgs[0]), harness.luminance(imgs[1])
        rel = float(np.sqrt(np.mean((la - lb)[mask] ** 2)) / (0.5 * (la[mask].mean() + lb[mask].mean())))
        spp = max(1, int(math.ceil(a.pilot * (rel / a.target_rel) ** 2)))
        # The reference at --ref-spp at the smallest size: its render phase per sample and pixel.
        w0, h0 = a.sizes[0]
        _, cpu_r, log = run(base[:-1] + ["--lighting", "reference", "--spp", str(a.ref_spp), "--res", "%dx%d" % (w0, h0),
                                         "-o", os.path.join(work, "ref.png")])
        render = seconds(log, "render")
        fixed = seconds(log, "read") + seconds(log, "write")
        per = render / (a.ref_spp * w0 * h0)
        cpu_per = max(0.0, cpu_r - fixed * a.threads) / (a.ref_spp * w0 * h0)
        run(base + ["--lighting", "physical", "--res", "%dx%d" % (w0, h0), "-o", os.path.join(work, "warm.png")])
        for (w, h) in a.sizes:
            wall, cpu, _ = run(base + ["--lighting", "physical", "--res", "%dx%d" % (w, h), "-o", os.path.join(work, "phys.png")])
            ref_wall = fixed + per * spp * w * h
            ref_cpu = cpu_per * spp * w * h
            rows.append((label, "%dx%d" % (w, h), wall, cpu, spp, ref_wall, ref_cpu, ref_wall / wall, ref_cpu / cpu))
            print("%s %dx%d: physical %.2f s wall %.2f s cpu; reference %d spp ~%.0f s wall ~%.0f s cpu (scaled); %.0fx wall %.0fx cpu"
                  % ((label, w, h, wall, cpu, spp, ref_wall, ref_cpu, ref_wall / wall, ref_cpu / cpu)), flush=True)
    print("\n| scene | size | physical wall s | physical CPU s | reference spp | reference wall s (scaled) | "
          "reference CPU s (scaled) | ratio wall | ratio CPU |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print("| %s | %s | %.2f | %.2f | %d | %.0f | %.0f | %.0fx | %.0fx |" % r)
    print("\nload average: %.1f %.1f %.1f; target relative noise %.4f; reference measured at %d spp %dx%d; work: %s"
          % (os.getloadavg() + (a.target_rel, a.ref_spp) + a.sizes[0] + (work,)))


if __name__ == "__main__":
    main()
