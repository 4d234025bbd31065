#!/usr/bin/python3
"""Benchmark: cloudbake through Python (the cloudbake module) against the executables, for the
same grids and images (docs/PERFORMANCE.md, "Python"). Not run by CTest.

    tests/bench/python [BUILD_DIR] [--runs N] [--voxels 13,6,3.5]

For each voxel size of the congestus example (default 13, 6 and 3.5 m: about 1.2, 12 and
62 M active voxels), whole processes alternated, median of RUNS:
- bake: `cloudbake ... -o OUT.vdb -q` against `python3 -c "cloudbake.bake(...).write(OUT.vdb)"`
  (Python's start-up and `import cloudbake` included);
- render: that grid at 540x360, `cloudrender OUT.vdb -o OUT.exr -q` against
  `cloudbake.render(OUT.vdb, output=OUT.exr)`, and against
  `cloudbake.write_image(cloudbake.render(OUT.vdb), OUT.exr)` (an array: NumPy imported).
Then the loop the docs show: 10 variations (seeds 1-10 of the humilis template at 16 m), each
baked, written and rendered to PNG, in one Python process against 20 executable runs.

Columns: wall seconds of each whole process; the Python run's time inside the calls (after
`import cloudbake`), against the executable's whole run and against the executable's run less
its own start-up (`cloudbake --version` / `cloudrender --version`, the dynamic loading of the
same libraries: the like-for-like figure); CPU seconds (user + system) of each process, less
sensitive to a shared machine's load; page faults of each. Every output file is compared byte
for byte: a faster run of something else would not count.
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
cloudbake.render(sys.argv[1], res=(540, 360), output=sys.argv[2])
print(time.perf_counter() - t1, t1 - t0)
"""
RENDER_ARRAY = """
import sys, time
t0 = time.perf_counter()
import cloudbake
t1 = time.perf_counter()
cloudbake.write_image(cloudbake.render(sys.argv[1], res=(540, 360)), sys.argv[2])
print(time.perf_counter() - t1, t1 - t0)
"""
LOOP = """
import os, sys, time
t0 = time.perf_counter()
import cloudbake
t1 = time.perf_counter()
for seed in range(1, 11):
    grid = cloudbake.bake(sys.argv[1], voxel_size=16, seed=seed)
    grid.write(os.path.join(sys.argv[2], "%d.vdb" % seed))
    cloudbake.write_image(cloudbake.render(grid, res=(240, 200)), os.path.join(sys.argv[2], "%d.png" % seed))
print(time.perf_counter() - t1, t1 - t0)
"""


def timed(cmds, env=None):
    """(wall seconds, CPU seconds (user + system), minor page faults, last stdout) of commands run one after another."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    out = ""
    for cmd in cmds:
        p = subprocess.run(cmd, capture_output=True, universal_newlines=True, env=env)
        if p.returncode != 0:
            sys.exit("failed (%d): %s\n%s" % (p.returncode, " ".join(cmd), p.stderr))
        out = p.stdout
    elapsed = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (elapsed, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), r1.ru_minflt - r0.ru_minflt, out)


def read(path):
    with open(path, "rb") as f:
        return f.read()


def startup(exe, runs):
    return statistics.median(timed([[exe, "--version"]])[0] for _ in range(max(5, runs)))


def compare(name, cli_cmds, py_cmd, outputs, runs, env, cli_startup):
    """One row: the executable's commands and the Python command alternated `runs` times."""
    cols = {k: [] for k in ("cli", "py", "inside", "import", "ccpu", "pcpu", "cflt", "pflt")}
    for _ in range(runs):
        t, c, f, _ = timed(cli_cmds)
        cols["cli"].append(t), cols["ccpu"].append(c), cols["cflt"].append(f)
        t, c, f, out = timed([py_cmd], env)
        inside, imported = (float(v) for v in out.split())
        cols["py"].append(t), cols["pcpu"].append(c), cols["pflt"].append(f)
        cols["inside"].append(inside), cols["import"].append(imported)
    for a, b in outputs:
        if read(a) != read(b):
            sys.exit("%s: the Python run's %s differs from the executable's" % (name, os.path.basename(b)))
    m = {k: statistics.median(v) for k, v in cols.items()}
    work = m["cli"] - cli_startup * len(cli_cmds)
    return ("| %s | %.3f | %.3f | **%.3f** | %.3f | %.3f | **%.3f** | %.3f | %.2f | %.2f | %.3f | %d | %d |"
            % (name, m["cli"], m["py"], m["py"] / m["cli"], m["inside"], m["inside"] / m["cli"], m["inside"] / work,
               m["import"], m["ccpu"], m["pcpu"], m["pcpu"] / m["ccpu"], m["cflt"], m["pflt"]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--voxels", default="13,6,3.5", help="voxel sizes of the congestus, metres")
    ap.add_argument("--no-loop", action="store_true", help="skip the loop of 10 variations")
    a = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=os.path.join(a.build, "python"))
    cloudbake = os.path.join(a.build, "bake", "cloudbake")
    cloudrender = os.path.join(a.build, "render", "cloudrender")
    example = os.path.join(a.root, "examples", "cumulus_congestus.json")
    humilis = os.path.join(a.root, "examples", "cumulus_humilis.json")
    load0 = os.getloadavg()
    t0 = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
    bake_start, render_start = startup(cloudbake, a.runs), startup(cloudrender, a.runs)
    rows = []
    with tempfile.TemporaryDirectory(prefix="cloudbake-bench-") as d:
        for voxel in (float(v) for v in a.voxels.split(",")):
            cli_vdb, py_vdb = os.path.join(d, "cli.vdb"), os.path.join(d, "py.vdb")
            cli_exr, py_exr = os.path.join(d, "cli.exr"), os.path.join(d, "py.exr")
            bake_cli = [cloudbake, example, "--voxel-size", str(voxel), "-o", cli_vdb, "-q"]
            timed([bake_cli])  # warm the page cache
            voxels = subprocess.run(["/usr/bin/python3", "-c", "import cloudbake,sys; print(cloudbake.bake(sys.argv[1], voxel_size=%r)"
                                     ".active_voxel_count)" % voxel, example], capture_output=True, universal_newlines=True,
                                    env=env).stdout.strip()
            label = "congestus %g m (%.2f M voxels)" % (voxel, int(voxels) / 1e6)
            rows.append(compare("bake " + label, [bake_cli], ["/usr/bin/python3", "-c", BAKE, example, str(voxel), py_vdb],
                                [(cli_vdb, py_vdb)], a.runs, env, bake_start))
            rows.append(compare("render 540×360 EXR, " + label, [[cloudrender, cli_vdb, "-o", cli_exr, "-q"]],
                                ["/usr/bin/python3", "-c", RENDER, cli_vdb, py_exr], [(cli_exr, py_exr)], a.runs, env, render_start))
            rows.append(compare("render to an array + write_image (NumPy imported), " + label,
                                [[cloudrender, cli_vdb, "-o", cli_exr, "-q"]],
                                ["/usr/bin/python3", "-c", RENDER_ARRAY, cli_vdb, py_exr], [(cli_exr, py_exr)], a.runs, env,
                                render_start))
        if not a.no_loop:
            cli_dir, py_dir = os.path.join(d, "cli"), os.path.join(d, "py")
            os.mkdir(cli_dir), os.mkdir(py_dir)
            cmds = []
            for seed in range(1, 11):
                vdb, png = os.path.join(cli_dir, "%d.vdb" % seed), os.path.join(cli_dir, "%d.png" % seed)
                cmds += [[cloudbake, humilis, "--voxel-size", "16", "--seed", str(seed), "-o", vdb, "-q"],
                         [cloudrender, vdb, "--res", "240x200", "-o", png, "-q"]]
            outputs = [(os.path.join(cli_dir, f), os.path.join(py_dir, f)) for s in range(1, 11) for f in ("%d.vdb" % s, "%d.png" % s)]
            start = (bake_start + render_start) / 2
            rows.append(compare("loop: 10 seeds of humilis 16 m, bake + write + render PNG 240×200 (20 executable runs)",
                                cmds, ["/usr/bin/python3", "-c", LOOP, humilis, py_dir], outputs, a.runs, env, start))
    load1 = os.getloadavg()
    print("| what | executable (s) | Python, whole process (s) | ratio | Python, inside the calls (s) | ratio to the executable "
          "| ratio to the executable less its start-up | import cloudbake (s) | executable CPU (s) | Python CPU (s) | CPU ratio "
          "| executable page faults | Python page faults |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(r)
    print("(median of %d alternated runs; identical output files; executable start-up: cloudbake %.3f s, cloudrender %.3f s; "
          "load average %.2f at the start, %.2f at the end; %s UTC)" % (a.runs, bake_start, render_start, load0[0], load1[0], t0))


if __name__ == "__main__":
    main()
