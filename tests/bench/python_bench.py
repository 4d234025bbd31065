#!/usr/bin/python3
"""Benchmark: cloudbake through Python (the cloudbake module) against the executables, for the
same grid and image (docs/PERFORMANCE.md, "Python"). Not run by CTest.

    tests/bench/python [BUILD_DIR]

Bake: the congestus example at 6 m (about 12 M active voxels), `cloudbake ... -o OUT.vdb -q`
against `python3 -c "cloudbake.bake(...).write(OUT.vdb)"`, whole processes (Python's start-up
and `import cloudbake` included), alternated, median of RUNS. Render: that grid at 540x360,
`cloudrender OUT.vdb -o OUT.exr -q` against `cloudbake.render(OUT.vdb)` + write_image(OUT.exr),
likewise. Also each Python run's time inside the calls (without start-up and import), and
both processes' CPU time (user + system: less sensitive to a shared machine's load). The
outputs are compared byte for byte: a faster run of something else would not count.
"""
import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

BAKE = """
import sys, time
t0 = time.perf_counter()
import cloudbake
t1 = time.perf_counter()
cloudbake.bake(sys.argv[1], voxel_size=float(sys.argv[2])).write(sys.argv[3])
print(time.perf_counter() - t1, t1 - t0)
"""
RENDER = """
import sys, time
t0 = time.perf_counter()
import cloudbake
t1 = time.perf_counter()
cloudbake.write_image(cloudbake.render(sys.argv[1], res=(540, 360)), sys.argv[2])
print(time.perf_counter() - t1, t1 - t0)
"""


def timed(cmd, env=None):
    """(wall seconds, CPU seconds (user + system), stdout) of one run."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, universal_newlines=True, env=env)
    elapsed = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        sys.exit("failed (%d): %s\n%s" % (p.returncode, " ".join(cmd), p.stderr))
    return elapsed, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), p.stdout


def read(path):
    with open(path, "rb") as f:
        return f.read()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--voxel", type=float, default=6.0)
    a = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=os.path.join(a.build, "python"))
    cloudbake = os.path.join(a.build, "bake", "cloudbake")
    cloudrender = os.path.join(a.build, "render", "cloudrender")
    example = os.path.join(a.root, "examples", "cumulus_congestus.json")
    rows = []
    with tempfile.TemporaryDirectory(prefix="cloudbake-bench-") as d:
        cli_vdb, py_vdb = os.path.join(d, "cli.vdb"), os.path.join(d, "py.vdb")
        cli_exr, py_exr = os.path.join(d, "cli.exr"), os.path.join(d, "py.exr")
        timed([cloudbake, example, "--voxel-size", str(a.voxel), "-o", cli_vdb, "-q"])  # warm the page cache
        cases = [
            ("bake congestus %g m" % a.voxel,
             [cloudbake, example, "--voxel-size", str(a.voxel), "-o", cli_vdb, "-q"],
             ["/usr/bin/python3", "-c", BAKE, example, str(a.voxel), py_vdb], cli_vdb, py_vdb),
            ("render 540x360 (EXR)", [cloudrender, cli_vdb, "-o", cli_exr, "-q"],
             ["/usr/bin/python3", "-c", RENDER, cli_vdb, py_exr], cli_exr, py_exr),
        ]
        for name, cli, py, cli_out, py_out in cases:
            t_cli, t_py, t_in, t_import, c_cli, c_py = [], [], [], [], [], []
            for _ in range(a.runs):
                t, c, _ = timed(cli)
                t_cli.append(t)
                c_cli.append(c)
                t, c, out = timed(py, env)
                inside, imported = (float(v) for v in out.split())
                t_py.append(t)
                c_py.append(c)
                t_in.append(inside)
                t_import.append(imported)
            if read(cli_out) != read(py_out):
                sys.exit("%s: the Python run's file differs from the executable's" % name)
            m = statistics.median
            rows.append((name, m(t_cli), m(t_py), m(t_in), m(t_import), m(c_cli), m(c_py)))
    print("| what | executable (s) | Python, whole process (s) | ratio | Python, inside the calls (s) | ratio "
          "| import cloudbake (s) | executable CPU (s) | Python CPU (s) | CPU ratio |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, c, p, i, imp, cc, cp in rows:
        print("| %s | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |"
              % (name, c, p, p / c, i, i / c, imp, cc, cp, cp / cc))
    print("(median of %d alternated runs; identical output files)" % a.runs)


if __name__ == "__main__":
    main()
