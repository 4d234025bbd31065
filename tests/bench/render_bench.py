"""Helper of tests/bench/render: cloudrender vs vdb_render, medians of alternating runs."""
import argparse
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

import pyopenvdb as vdb

RES = (540, 360)
FOV_V = 30.0  # vertical, degrees
RUNS = 3
SHADOW_STEP = 3  # voxels: vdb_render's default -shadowstep, given to both
LIGHT = (0.3, 0.3, 0.0)  # vdb_render's default light direction, cloudrender --sun
SIGMAS = (0.32, 1.6)  # σ_t per voxel


def timed(cmd):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return time.perf_counter() - t0, p.stdout + p.stderr


def seconds(text):
    """'253 ms' or '1.20 s' -> seconds."""
    v, unit = text.split()
    return float(v) / 1000 if unit == "ms" else float(v)


def phase_ours(log):
    """Light + render phases from cloudrender's summary: '... (read X, light L and M for ..., render Y, write Z)'."""
    light = re.search(r"light ([0-9.]+ m?s)", log)
    return seconds(re.search(r"render ([0-9.]+ m?s)", log).group(1)) + (seconds(light.group(1)) if light else 0.0)


def phase_peer(log):
    """Ray-tracing phase from vdb_render -v: 'ray-tracing ...' then '...completed in X sec'."""
    m = re.search(r"ray-tracing[^\n]*\n[^\n]*completed in ([0-9.]+) sec", log)
    return float(m.group(1))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True)
    ap.add_argument("--root", required=True)
    a = ap.parse_args()
    cloudbake = os.path.join(a.build, "bake", "cloudbake")
    cloudrender = os.path.join(a.build, "render", "cloudrender")
    for exe in (cloudbake, cloudrender):
        if not os.access(exe, os.X_OK):
            sys.exit(f"bench/render: {exe} not built (cmake --build {a.build})")
    tmp = tempfile.mkdtemp(prefix="bench_render_")
    grid_path = os.path.join(tmp, "congestus.vdb")
    subprocess.run([cloudbake, os.path.join(a.root, "examples", "cumulus_congestus.json"), "-o", grid_path, "--quiet"], check=True)

    grid = vdb.read(grid_path, "density")
    voxel = grid.transform.voxelSize()[0]
    lo, hi = grid.evalActiveVoxelBoundingBox()
    wlo = grid.transform.indexToWorld(lo)
    whi = grid.transform.indexToWorld(hi)
    center = [(p + q) / 2 for p, q in zip(wlo, whi)]
    ext = [q - p for p, q in zip(wlo, whi)]
    aspect = RES[0] / RES[1]
    t = math.tan(math.radians(FOV_V) / 2)
    dist = max(0.55 * ext[1] / t, 0.55 * ext[0] / (t * aspect))
    cam = [center[0], center[1], whi[2] + dist]
    fov_h = math.degrees(2 * math.atan(t * aspect))  # vdb_render's -fov is horizontal
    fmt = lambda v: ",".join(f"{x:.6g}" for x in v)

    print(f"grid: cumulus_congestus.json baked by cloudbake: {grid.activeVoxelCount()} active voxels, "
          f"voxel {voxel:g} m; {RES[0]}x{RES[1]}, primary step 1 voxel, {RUNS} alternating runs each, "
          f"{os.cpu_count()} cores")
    rows = []
    modes = (("ontogenetic, no shadows", ["--shadows", "off"]),
             ("ontogenetic + cast shadows", ["--shadows", "on", "--sun", fmt(LIGHT), "--shadow-step", str(SHADOW_STEP)]),
             ("physical", ["--lighting", "physical", "--sun", fmt(LIGHT), "--shadow-step", str(SHADOW_STEP)]))
    for sigma in SIGMAS:
        kappa = sigma / voxel
        absorb, scatter = 0.2 * sigma, 0.8 * sigma
        peer = ["vdb_render", grid_path, os.path.join(tmp, "peer.png"), "-res", f"{RES[0]}x{RES[1]}",
                "-translate", fmt(cam), "-lookat", fmt(center), "-up", "0,1,0", "-fov", f"{fov_h:.6g}",
                "-step", "1", "-shadowstep", str(SHADOW_STEP), "-absorb", fmt([absorb] * 3), "-scatter", fmt([scatter] * 3),
                "-light", fmt(LIGHT) + ",0.7,0.7,0.7", "-cpus", "0", "-v"]
        for mode, flags in modes:
            ours = [cloudrender, grid_path, "-o", os.path.join(tmp, "ours.png"), "--res", f"{RES[0]}x{RES[1]}",
                    "--camera", fmt(cam), "--look-at", fmt(center), "--fov", str(FOV_V), "--kappa", f"{kappa:.9g}",
                    "--step", "1", "--samples", "1"] + flags
            timed(ours), timed(peer)  # warm the page cache
            t_ours, t_peer, r_ours, r_peer = [], [], [], []
            for _ in range(RUNS):
                t, log = timed(ours)
                t_ours.append(t)
                r_ours.append(phase_ours(log))
                t, log = timed(peer)
                t_peer.append(t)
                r_peer.append(phase_peer(log))
            med = statistics.median
            rows.append((mode, sigma, kappa, med(t_peer), med(t_ours), med(t_peer) / med(t_ours), med(r_peer), med(r_ours),
                         med(r_peer) / med(r_ours)))
            print("  %s at σ_t %g: vdb_render %.3f s, cloudrender %.3f s" % (mode, sigma, med(t_peer), med(t_ours)), flush=True)

    print()
    print("| cloudrender mode | σ_t per voxel | κ per m | vdb_render (s) | cloudrender (s) | speed-up | vdb_render ray-tracing (s) | cloudrender light + render (s) | render speed-up |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for mode, sigma, kappa, mp, mo, r, rp, ro, rr in rows:
        print(f"| {mode} | {sigma:g} | {kappa:.4g} | {mp:.3f} | {mo:.3f} | {r:.1f}x | {rp:.3f} | {ro:.3f} | {rr:.1f}x |")
    print()
    print("whole processes (start-up, read, light, render, write), medians; the last three columns are each")
    print("tool's own timing of its render phase (vdb_render -v; cloudrender's light + render from its summary).")
    print(f"vdb_render always traces shadow rays to its light (step {SHADOW_STEP} voxels); cloudrender's light pass")
    print(f"uses the same direction and --shadow-step {SHADOW_STEP}. Both trace one ray per pixel (cloudrender")
    print("--samples 1; its default anti-aliasing adds rays at edges, which vdb_render does not have).")
    print("targets: physical >= 2x at both σ_t; ontogenetic with cast shadows >= 3x")
    cycles_ratio(a, cloudbake, cloudrender, tmp)


def cycles_ratio(a, cloudbake, cloudrender, tmp):
    """Physical mode against Cycles at the settings of the crosscheck (tests/crosscheck/test_light_physical.py)."""
    import shutil
    blender = shutil.which("blender")
    if not blender:
        print("\n(no blender: physical vs Cycles not measured)")
        return
    scene = os.path.join(tmp, "scene.json")
    import json
    with open(scene, "w") as f:
        json.dump({"cloudbake": 1, "clouds": [{"template": os.path.join(a.root, "examples", "cumulus_congestus.json")}],
                   "camera": {"position": [0, 1400, 9000], "look_at": [0, 1400, 0], "fov": 30,
                                              "resolution": [160, 107]},
                   "sun": {"direction": [0.5, 0.8, 0.6], "strength": 4.0}, "background": {"color": [0.45, 0.58, 0.85]},
                   "shading": {"model": "physical"}}, f)
    grid = os.path.join(tmp, "congestus.vdb")
    ours = [cloudrender, grid, "--scene", scene, "-o", os.path.join(tmp, "p.exr"), "--transparent"]
    g = "0.691786"  # g(0.75), eq. 3.14-3.15
    cyc = [blender, "-b", "--factory-startup", "-P", os.path.join(a.root, "python", "blender_render.py"), "--", grid,
           os.path.join(tmp, "c.exr"), "--scene", scene, "--samples", "256", "--volume-bounces", "32",
           "--anisotropy", g, "--albedo", "0.99", "--transparent"]
    timed(ours)
    t_ours = statistics.median([timed(ours)[0] for _ in range(RUNS)])
    t_cyc = timed(cyc)[0]
    print()
    print("| physical vs Cycles (160x107, 256 samples, 32 volume bounces, one Cycles run) | cloudrender (s) | Cycles (s) | ratio |")
    print("|---|---:|---:|---:|")
    print(f"| cumulus_congestus (voxel 12 m), whole processes | {t_ours:.3f} | {t_cyc:.2f} | {t_cyc / t_ours:.0f}x |")


if __name__ == "__main__":
    main()
