"""Helper of tests/bench/render: cloudrender vs vdb_render, medians of alternating runs."""
import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import pyopenvdb as vdb

RES = (540, 360)
FOV_V = 30.0  # vertical, degrees
RUNS = 5
SIGMAS = (0.32, 1.6)  # σ_t per voxel


def timed(cmd):
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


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
    for sigma in SIGMAS:
        kappa = sigma / voxel
        ours = [cloudrender, grid_path, "-o", os.path.join(tmp, "ours.png"), "--res", f"{RES[0]}x{RES[1]}",
                "--camera", fmt(cam), "--look-at", fmt(center), "--fov", str(FOV_V), "--kappa", f"{kappa:.9g}",
                "--step", "1", "--quiet"]
        absorb, scatter = 0.2 * sigma, 0.8 * sigma
        peer = ["vdb_render", grid_path, os.path.join(tmp, "peer.png"), "-res", f"{RES[0]}x{RES[1]}",
                "-translate", fmt(cam), "-lookat", fmt(center), "-up", "0,1,0", "-fov", f"{fov_h:.6g}",
                "-step", "1", "-absorb", fmt([absorb] * 3), "-scatter", fmt([scatter] * 3),
                "-light", "0.3,0.3,0,0.7,0.7,0.7", "-cpus", "0"]
        timed(ours), timed(peer)  # warm the page cache
        t_ours, t_peer = [], []
        for _ in range(RUNS):
            t_ours.append(timed(ours))
            t_peer.append(timed(peer))
        mo, mp = statistics.median(t_ours), statistics.median(t_peer)
        rows.append((sigma, kappa, mp, mo, mp / mo))

    print()
    print("| σ_t per voxel | κ per m | vdb_render (s) | cloudrender (s) | speed-up |")
    print("|---:|---:|---:|---:|---:|")
    for sigma, kappa, mp, mo, r in rows:
        print(f"| {sigma:g} | {kappa:.4g} | {mp:.3f} | {mo:.3f} | {r:.1f}x |")
    print()
    print("target: speed-up >= 5x at both σ_t")


if __name__ == "__main__":
    main()
