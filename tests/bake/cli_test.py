#!/usr/bin/python3
"""Integration tests of the real `cloudbake` executable on the examples.

usage: cli_test.py CLOUDBAKE EXAMPLES_DIR CASE

Each CASE runs the executable, reads the output back with pyopenvdb (and vdb_print), and
checks one group of SPEC §6/§9 behaviours. Exits non-zero with a message on the first failure.
"""
import hashlib
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import pyopenvdb as vdb

EXE, EXAMPLES, CASE = sys.argv[1], sys.argv[2], sys.argv[3]
TEMPLATES = ["cumulus_humilis.json", "cumulus_mediocris.json", "cumulus_congestus.json"]
FIELDS = ["field_humilis.json", "field_mediocris.json", "field_congestus.json"]
SUMMARY = re.compile(r"^cloudbake: wrote (\S+): [0-9.]+ [kMG]? ?active voxels, [0-9.]+ [KMG]?i?B, [0-9.]+ m?s "
                     r"\(index bbox \d+x\d+x\d+, voxel [0-9.e+-]+ m[^)]*\)$", re.M)


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)


def run(*args, **kw):
    p = subprocess.run([EXE, *map(str, args)], capture_output=True, text=True, timeout=120, **kw)
    return p.returncode, p.stdout, p.stderr


def sha(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def example(name):
    return os.path.join(EXAMPLES, name)


def read_grid(path):
    grids, _ = vdb.readAll(path)
    check(len(grids) == 1, f"{path}: expected one grid, found {len(grids)}")
    return grids[0]


def union_box(ellipsoids, grow=0.0, grow_radius=0.0):
    """World box of the ellipsoids; grow by position/radius variation factors (eq. 2.50-2.55)."""
    lo = [min(e["center"][k] - e["radii"][k] * (grow + 1 + grow_radius) for e in ellipsoids) for k in range(3)]
    hi = [max(e["center"][k] + e["radii"][k] * (grow + 1 + grow_radius) for e in ellipsoids) for k in range(3)]
    return lo, hi


def check_inside(grid, lo, hi, what):
    vs = grid.transform.voxelSize()[0]
    bmin, bmax = grid.evalActiveVoxelBoundingBox()
    for k in range(3):
        check(bmin[k] * vs >= lo[k] - 1e-6 and bmax[k] * vs <= hi[k] + 1e-6,
              f"{what}: active box {bmin}..{bmax} (x{vs}) not inside the ellipsoids' box {lo}..{hi}")


def listing(folder):
    return sorted(os.listdir(folder))


def case_conventions(tmp):
    for name in TEMPLATES:
        path = example(name)
        text = open(path).read()
        tmpl = json.loads(text)
        out = os.path.join(tmp, name.replace(".json", ".vdb"))
        rc, so, se = run(path, "-o", out)
        check(rc == 0, f"{name}: exit {rc}: {se}")
        check(SUMMARY.search(se), f"{name}: no summary line in stderr: {se!r}")
        g = read_grid(out)
        check(g.name == "density", f"{name}: grid name {g.name}")
        check(g.gridClass == "fog volume", f"{name}: class {g.gridClass}")
        check(g.background == 0.0, f"{name}: background {g.background}")
        vs = tmpl["voxel_size"]
        check(g.transform.voxelSize() == (vs, vs, vs), f"{name}: voxel size {g.transform.voxelSize()}")
        check(g.transform.indexToWorld((1, 2, 3)) == (vs, 2 * vs, 3 * vs), f"{name}: transform has an offset")
        n = g.activeVoxelCount()
        check(300_000 <= n <= 2_000_000, f"{name}: {n} active voxels, expected the example's ~0.5-1.5 M")
        lo, hi = g.evalMinMax()
        # Each ρ_i ≤ Σ 2^-k < 2 (Turbulence bound) and eq. 2.49 sums the containing ellipsoids.
        bound = 2.0 * tmpl.get("density_scale", 1.0) * len(tmpl["ellipsoids"])
        check(lo > 0.0 and hi < bound, f"{name}: values {lo}..{hi} outside (0, {bound})")
        m = g.metadata
        check(m["cloudbake_source"] == text, f"{name}: cloudbake_source is not the template text")
        check(m["cloudbake_source_kind"] == "template", f"{name}: source kind {m['cloudbake_source_kind']}")
        check(m["cloudbake_name"] == tmpl["name"], f"{name}: name {m['cloudbake_name']}")
        check(m["cloudbake_up_axis"] == "y", f"{name}: up axis")
        check(m["cloudbake_voxel_size"] == vs, f"{name}: voxel size metadata")
        check(m["cloudbake_seed"] == tmpl["variation"]["seed"], f"{name}: seed {m['cloudbake_seed']}")
        check(m["cloudbake_noise_seed"] == tmpl["noise"]["seed"], f"{name}: noise seed")
        check(m["cloudbake_version"], f"{name}: no version")
        check("blosc" in m.get("file_compression", ""), f"{name}: not Blosc-compressed: {m.get('file_compression')}")
        # Varied ellipsoids move by ≤ 0.5·r and grow by ≤ 0.1·r: the active box stays inside.
        var = tmpl["variation"]
        check_inside(g, *union_box(tmpl["ellipsoids"], var["position"], var["radius"]), name)
        # Without variation the active box lies inside the union of the ellipsoids' own boxes.
        plain = dict(tmpl)
        del plain["variation"]
        plain_path = os.path.join(tmp, "plain_" + name)
        json.dump(plain, open(plain_path, "w"))
        rc, _, se = run(plain_path, "-o", out, "--quiet")
        check(rc == 0 and se == "", f"{name} without variation: exit {rc}, --quiet printed {se!r}")
        gp = read_grid(out)
        check(gp.metadata["cloudbake_seed"] == -1, "no variation: seed metadata should be -1")
        check_inside(gp, *union_box(tmpl["ellipsoids"]), "plain " + name)
        # vdb_print sees the same grid.
        p = subprocess.run(["vdb_print", "-l", out], capture_output=True, text=True)
        check(p.returncode == 0 and "Name: density" in p.stdout and "class: fog volume" in p.stdout,
              f"vdb_print: {p.stdout[:400]} {p.stderr}")


def case_determinism(tmp):
    for name in ["cumulus_mediocris.json", "field_humilis.json"]:
        hashes = set()
        for threads in (1, 2, 8, 1, 2, 8):
            out = os.path.join(tmp, f"d{threads}.vdb")
            rc, _, se = run(example(name), "-o", out, "--threads", threads, "-q")
            check(rc == 0, f"{name} --threads {threads}: exit {rc}: {se}")
            hashes.add(sha(out))
        check(len(hashes) == 1, f"{name}: different bytes across --threads 1/2/8: {hashes}")
        out2 = os.path.join(tmp, "other_seed.vdb")
        rc, _, _ = run(example(name), "-o", out2, "--seed", 99, "-q")
        check(rc == 0 and sha(out2) not in hashes, f"{name}: --seed 99 gave the same file")


def case_variations(tmp):
    out = os.path.join(tmp, "cloud.vdb")
    rc, _, se = run(example("cumulus_humilis.json"), "-o", out, "--variations", 3, "--voxel-size", 16)
    check(rc == 0, f"exit {rc}: {se}")
    names = listing(tmp)
    check(names == ["cloud_0001.vdb", "cloud_0002.vdb", "cloud_0003.vdb"], f"files: {names}")
    check(len(SUMMARY.findall(se)) == 3, f"expected three summary lines: {se}")
    seeds = [read_grid(os.path.join(tmp, n)).metadata["cloudbake_seed"] for n in names]
    check(seeds == [1, 2, 3], f"seeds {seeds}, expected base (variation.seed 1) + i - 1")
    check(len({sha(os.path.join(tmp, n)) for n in names}) == 3, "variations are identical")
    # Variation 2 is the bake with --seed 2.
    single = os.path.join(tmp, "single.vdb")
    rc, _, _ = run(example("cumulus_humilis.json"), "-o", single, "--seed", 2, "--voxel-size", 16, "-q")
    check(rc == 0 and sha(single) == sha(os.path.join(tmp, "cloud_0002.vdb")), "--seed 2 differs from variation 2")
    # --seed sets the base.
    rc, _, _ = run(example("cumulus_humilis.json"), "-o", os.path.join(tmp, "s.vdb"), "--seed", 2, "--variations", 2,
                   "--voxel-size", 16, "-q")
    check(rc == 0 and sha(os.path.join(tmp, "s_0001.vdb")) == sha(single), "--seed 2 --variations: first is not seed 2")


def case_half(tmp):
    full, half = os.path.join(tmp, "full.vdb"), os.path.join(tmp, "half.vdb")
    check(run(example("cumulus_congestus.json"), "-o", full, "-q")[0] == 0, "full bake failed")
    rc, _, se = run(example("cumulus_congestus.json"), "-o", half, "--half")
    check(rc == 0 and "half" in se, f"--half: exit {rc}: {se}")
    check(os.path.getsize(half) < 0.8 * os.path.getsize(full), "half file is not smaller")
    gf, gh = read_grid(full), read_grid(half)
    check(gh.metadata.get("is_saved_as_half_float") is True, "half flag not stored")
    check(gh.activeVoxelCount() == gf.activeVoxelCount(), "half changed the active voxels")
    import numpy as np
    bmin, bmax = gf.evalActiveVoxelBoundingBox()
    shape = tuple(bmax[k] - bmin[k] + 1 for k in range(3))
    a, b = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
    gf.copyToArray(a, ijk=bmin)
    gh.copyToArray(b, ijk=bmin)
    err = np.max(np.abs(a - b) / np.maximum(a, 1e-3))
    check(err < 1e-3, f"half values differ by {err} relative (half precision is 4.9e-4)")


def case_nvdb(tmp):
    vdbout, nout, hout = (os.path.join(tmp, n) for n in ("c.vdb", "c.nvdb", "h.nvdb"))
    check(run(example("cumulus_humilis.json"), "-o", vdbout, "-q")[0] == 0, "vdb bake failed")
    rc, _, se = run(example("cumulus_humilis.json"), "-o", nout)
    check(rc == 0 and "NanoVDB" in se, f".nvdb: exit {rc}: {se}")
    data = open(nout, "rb").read()
    # NanoVDB file: magic "NanoVDB0" (little-endian uint64), then version, grid count, codec.
    check(data[:8] == b"NanoVDB0", f"no NanoVDB magic: {data[:8]!r}")
    check(b"density" in data[:4096], "grid name 'density' not in the NanoVDB header")
    count = int.from_bytes(data[12:14], "little")
    check(count == 1, f"grid count {count}")
    # The first grid's data begins with its own magic; the voxel count sits in its metadata.
    check(data.count(b"NanoVDB0") >= 2, "no grid after the file header")
    rc, _, se = run(example("cumulus_humilis.json"), "-o", hout, "--half")
    check(rc == 0 and os.path.getsize(hout) < os.path.getsize(nout), f"--half nvdb not smaller: {se}")
    h2 = os.path.join(tmp, "c2.nvdb")
    run(example("cumulus_humilis.json"), "-o", h2, "--threads", 1, "-q")
    check(sha(h2) == sha(nout), ".nvdb differs across thread counts")


BASE = {
    "cloudbake": 1, "name": "bad", "voxel_size": 20.0,
    "ellipsoids": [{"center": [0, 1200, 0], "radii": [500, 300, 400]}],
}

ERRORS = [
    # (what, file text, expected pointer/substring)
    ("syntax", '{"cloudbake": 1, "voxel_size": 20,', r"bad\.json:1:\d+: "),
    ("trailing comma", '{"cloudbake": 1, "voxel_size": 20, }', r"bad\.json:1:\d+: .*trailing comma"),
    ("byte-order mark", "\ufeff" + json.dumps(BASE), r"bad\.json:1:1: .*byte-order mark"),
    ("invalid utf-8", b'{"cloudbake": 1, "name": "\xff\xfe", "voxel_size": 20}', r"bad\.json:1:\d+: .*UTF-8"),
    ("duplicate key", '{"cloudbake": 1, "cloudbake": 1}', r"bad\.json:1:\d+: .*duplicate"),
    ("unknown key", json.dumps({**BASE, "voxelsize": 3}), r"bad\.json:1:\d+: /voxelsize: unknown field \"voxelsize\"; did you mean \"voxel_size\"\?"),
    ("wrong type", json.dumps({**BASE, "voxel_size": "big"}), r"bad\.json:1:\d+: /voxel_size: found the string \"big\", expected a number"),
    ("missing field", json.dumps({k: v for k, v in BASE.items() if k != "ellipsoids"}), r"bad\.json:1:1: /: missing required field \"ellipsoids\""),
    ("version", json.dumps({**BASE, "cloudbake": 7}), r"bad\.json:1:\d+: /cloudbake: found format version 7, expected 1"),
    ("number out of range", '{"cloudbake": 1, "voxel_size": 1e400}', r"bad\.json:1:\d+: .*1e400"),
    ("zero voxel", json.dumps({**BASE, "voxel_size": 0}), r"bad\.json:1:\d+: /voxel_size: found 0, expected a finite number > 0"),
    ("negative voxel", json.dumps({**BASE, "voxel_size": -2}), r"bad\.json:1:\d+: /voxel_size: found -2"),
    ("tiny voxel", json.dumps({**BASE, "voxel_size": 1e-300}), r"bad\.json:1:\d+: /voxel_size: found voxel size 1e-300, too small"),
    ("empty ellipsoids", json.dumps({**BASE, "ellipsoids": []}), r"bad\.json:1:\d+: /ellipsoids: found an empty array"),
    ("zero radius", json.dumps({**BASE, "ellipsoids": [{"center": [0, 0, 0], "radii": [1, 0, 1]}]}), r"/ellipsoids/0/radii/1: found 0, expected a radius > 0"),
    ("octaves", json.dumps({**BASE, "noise": {"octaves": 1000}}), r"/noise/octaves: found 1000, expected 0"),
    ("density scale", json.dumps({**BASE, "density_scale": 1e38}), r"/density_scale: found 1e\+?38"),
    ("not an object", "42", r"bad\.json:1:1: /: found"),
    ("empty file", "", r"bad\.json:1:1: "),
]


def case_errors(tmp):
    outdir = os.path.join(tmp, "out")
    os.mkdir(outdir)
    target = os.path.join(outdir, "cloud.vdb")
    for what, text, pattern in ERRORS:
        path = os.path.join(tmp, "bad.json")
        with open(path, "wb") as f:
            f.write(text if isinstance(text, bytes) else text.encode("utf-8"))
        rc, so, se = run(path, "-o", target)
        check(rc == 2, f"{what}: exit {rc}, expected 2: {se}")
        check(se.startswith("cloudbake: "), f"{what}: message does not start with the program: {se!r}")
        check(re.search(pattern, se), f"{what}: message {se!r} does not match {pattern!r}")
        check(listing(outdir) == [], f"{what}: files left behind: {listing(outdir)}")
    # An existing target stays intact when the template is refused.
    with open(target, "wb") as f:
        f.write(b"previous")
    rc, _, _ = run(os.path.join(tmp, "bad.json"), "-o", target)
    check(rc == 2 and open(target, "rb").read() == b"previous" and listing(outdir) == ["cloud.vdb"], "target changed")
    os.unlink(target)
    # Flags and input files.
    for args, code, pattern in [
        (["--voxel-size", "0"], 2, r"--voxel-size: found 0"),
        (["--voxel-size", "nan"], 2, r"--voxel-size"),
        (["--threads", "-1"], 2, r"--threads"),
        (["--bogus"], 2, r"bogus"),
    ]:
        rc, _, se = run(example("cumulus_humilis.json"), "-o", target, *args)
        check(rc == code and re.search(pattern, se), f"{args}: exit {rc}: {se}")
    rc, _, se = run(os.path.join(tmp, "missing.json"), "-o", target)
    check(rc == 3 and "missing.json" in se, f"missing input: exit {rc}: {se}")
    rc, _, se = run(example("cumulus_humilis.json"), "-o", os.path.join(outdir, "cloud.png"))
    check(rc == 2 and ".vdb or .nvdb" in se, f"bad extension: exit {rc}: {se}")
    check(listing(outdir) == [], f"files left behind: {listing(outdir)}")
    rc, so, _ = run("--help")
    check(rc == 0 and "--voxel-size" in so and "--variations" in so, "--help")
    rc, so, _ = run("--version")
    check(rc == 0 and so.startswith("cloudbake "), f"--version: {so!r}")


def case_limits(tmp):
    outdir = os.path.join(tmp, "out")
    os.mkdir(outdir)
    target = os.path.join(outdir, "c.vdb")
    t0 = time.monotonic()
    rc, _, se = run(example("cumulus_humilis.json"), "-o", target, "--max-voxels", 1000)
    check(rc == 4 and re.search(r"an estimated [0-9.e+]+ active voxels .* exceeds --max-voxels 1000", se), f"exit {rc}: {se}")
    rc, _, se = run(example("cumulus_humilis.json"), "-o", target, "--voxel-size", "0.001")
    check(rc == 4 and "estimated" in se, f"voxel 0.001 m: exit {rc}: {se}")
    # --max-voxels raised past the machine: the memory estimate still refuses, before allocating.
    rc, _, se = run(example("cumulus_humilis.json"), "-o", target, "--voxel-size", "0.05", "--max-voxels", 2 ** 50)
    check(rc == 4 and re.search(r"need about [0-9.]+ [KMGTP]iB, more than half of the memory", se), f"memory: exit {rc}: {se}")
    rc, _, se = run(example("cumulus_humilis.json"), "-o", target, "--voxel-size", "2e-5")
    check(rc == 2 and "--voxel-size: found voxel size 2e-05, expected at least 1e-4" in se, f"voxel 2e-5: exit {rc}: {se}")
    rc, _, se = run(example("cumulus_humilis.json"), "-o", target, "--voxel-size", "1e-300")
    check(rc == 2 and "--voxel-size: found voxel size 1e-300, too small" in se, f"voxel 1e-300: exit {rc}: {se}")
    elapsed = time.monotonic() - t0
    print(f"five refusals took {elapsed:.2f} s in all")
    check(listing(outdir) == [], f"files left behind: {listing(outdir)}")


def case_outputs(tmp):
    # Missing folder, output = input, file size limit (a full disk): exit 5, nothing left.
    rc, _, se = run(example("cumulus_humilis.json"), "-o", os.path.join(tmp, "no", "such", "c.vdb"))
    check(rc == 5 and "no" in se, f"missing folder: exit {rc}: {se}")
    src = os.path.join(tmp, "in.json")
    shutil.copy(example("cumulus_humilis.json"), src)
    before = open(src).read()
    rc, _, se = run(src, "-o", src)
    check(rc == 5 and "is the input file" in se, f"output = input: exit {rc}: {se}")
    same = os.path.join(tmp, "same.vdb")
    os.link(src, same)  # another name of the input file
    rc, _, se = run(src, "-o", same)
    check(rc == 5 and "input" in se, f"output = input (hard link): exit {rc}: {se}")
    check(open(src).read() == before, "input changed")
    os.unlink(same)

    def small_fsize():
        resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

    outdir = os.path.join(tmp, "full")
    os.mkdir(outdir)
    rc, _, se = run(example("cumulus_humilis.json"), "-o", os.path.join(outdir, "c.vdb"), preexec_fn=small_fsize)
    check(rc == 5 and "write failed" in se, f"file size limit: exit {rc}: {se}")
    check(listing(outdir) == [], f"file size limit left {listing(outdir)}")


def case_interrupt(tmp):
    for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        outdir = os.path.join(tmp, f"sig{sig}")
        os.mkdir(outdir)
        # A bake of many seconds (humilis at 2.5 m: about 20 M voxels), interrupted early.
        p = subprocess.Popen([EXE, example("cumulus_humilis.json"), "-o", os.path.join(outdir, "c.vdb"),
                              "--voxel-size", "2.5", "--threads", "2"], stderr=subprocess.PIPE, text=True)
        time.sleep(0.7)
        check(p.poll() is None, "the bake finished before the signal; make it longer")
        p.send_signal(sig)
        rc = p.wait(timeout=30)
        check(rc == code, f"signal {sig}: exit {rc}, expected {code}: {p.stderr.read()}")
        check(listing(outdir) == [], f"signal {sig}: files left: {listing(outdir)}")


def case_scene(tmp):
    for name in FIELDS:
        scene = json.load(open(example(name)))
        out = os.path.join(tmp, name.replace(".json", ".vdb"))
        rc, _, se = run(example(name), "-o", out)
        check(rc == 0 and SUMMARY.search(se), f"{name}: exit {rc}: {se}")
        g = read_grid(out)
        m = g.metadata
        check(m["cloudbake_source_kind"] == "scene" and m["cloudbake_source"] == open(example(name)).read(),
              f"{name}: metadata")
        check(g.transform.voxelSize()[0] == scene["voxel_size"], f"{name}: voxel size")
        check(g.activeVoxelCount() > 100_000, f"{name}: only {g.activeVoxelCount()} voxels")
        # Inside the field's area, grown by the largest scaled, rotated, varied template extent.
        f = scene["fields"][0]
        tmpl = json.load(open(example(f["template"])))
        reach = max(max(abs(e["center"][0]), abs(e["center"][2])) + 1.6 * max(e["radii"]) for e in tmpl["ellipsoids"])
        reach *= f["scale"][1] * 1.5  # position variation of the centre (0.5 r) included above; rotation: √2 < 1.5
        top = max(e["center"][1] + 1.6 * e["radii"][1] for e in tmpl["ellipsoids"]) * f["scale"][1]
        lo = [f["area"]["min"][0] - reach, 0.0, f["area"]["min"][1] - reach]
        hi = [f["area"]["max"][0] + reach, top + f["altitude"], f["area"]["max"][1] + reach]
        check_inside(g, lo, hi, name)
    # A scene with explicit clouds next to its templates in another folder.
    shutil.copy(example("cumulus_humilis.json"), os.path.join(tmp, "h.json"))
    with open(os.path.join(tmp, "two.json"), "w") as fo:
        json.dump({"cloudbake": 1, "voxel_size": 25, "clouds": [
            {"template": "h.json", "translate": [0, 0, 0], "seed": 1},
            {"template": "h.json", "translate": [4000, 0, 0], "rotate_y": 45, "scale": 1.5, "seed": 2}]}, fo)
    out = os.path.join(tmp, "two.vdb")
    rc, _, se = run(os.path.join(tmp, "two.json"), "-o", out)
    check(rc == 0, f"two clouds: exit {rc}: {se}")
    bmin, bmax = read_grid(out).evalActiveVoxelBoundingBox()
    check(bmax[0] * 25 > 3000 and bmin[0] * 25 < 0, f"two clouds: box {bmin}..{bmax} does not hold both")


def main():
    tmp = tempfile.mkdtemp(prefix=f"cloudbake-cli-{CASE}-")
    try:
        globals()["case_" + CASE](tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print("ok", CASE)


main()
