#!/usr/bin/python3
"""The add-on's pure-Python VDB header reader gives the same grids and metadata as
pyopenvdb, and refuses bad files with VDBFormatError (never another exception).

Used by Blender when `import pyopenvdb` fails there. Files are written here with
pyopenvdb: several grids (float fog volume, vec3s, half-float), metadata of every
common type; plus an optional baked file given on the command line.
"""
import os
import random
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
# vdb_meta needs no bpy: import it as a plain module, not through the add-on package.
sys.path.insert(0, os.path.join(HERE, "..", "..", "python", "cloudbake_blender"))
import vdb_meta  # noqa: E402

import numpy as np  # noqa: E402
import pyopenvdb as vdb  # noqa: E402

failures = []


def check(cond, msg):
    print(("ok   " if cond else "FAIL ") + msg)
    if not cond:
        failures.append(msg)


def comparable(grids):
    """Drop what only one reader reports: the raw delayed-load bytes; unify types."""
    out = []
    for g in grids:
        md = {k: (tuple(v) if isinstance(v, (list, tuple)) else v)
              for k, v in g["metadata"].items() if k != "file_delayed_load"}
        t = g["type"]
        t = t[len("Tree_"):].rsplit("_5_4_3", 1)[0] if t.startswith("Tree_") else t
        out.append((g["name"], t, md))
    return sorted(out, key=lambda g: g[0])  # pyopenvdb does not keep the file's order


def write_sample(path, half):
    fog = vdb.FloatGrid(0.0)
    fog.copyFromArray(np.random.RandomState(1).rand(12, 9, 7).astype(np.float32),
                      ijk=(-5, 3, 100))
    fog.name = "density"
    fog.gridClass = vdb.GridClass.FOG_VOLUME
    fog.transform = vdb.createLinearTransform(voxelSize=0.25)
    fog["cloudbake_version"] = "0.1.0"
    fog["cloudbake_seed"] = -1
    fog["cloudbake_voxel_size"] = 0.25
    fog["a_float_like"] = 1.5
    fog["a_bool"] = True
    fog["a_vec3i"] = (1, -2, 3)
    fog["a_vec3d"] = (0.5, -1.25, 2.0)
    fog["unicode"] = "Cumulus – Taxén"
    vel = vdb.Vec3SGrid()
    vel.name = "velocity"
    vel.copyFromArray(np.ones((4, 4, 4, 3), np.float32))
    empty = vdb.FloatGrid()
    empty.name = "empty"
    fog.saveFloatAsHalf = half
    vdb.write(path, grids=[fog, vel, empty], metadata={"file_level": "x"})


def main():
    tmp = tempfile.mkdtemp(prefix="vdb_meta_test.")
    paths = []
    for half in (False, True):
        p = os.path.join(tmp, "sample_half.vdb" if half else "sample.vdb")
        write_sample(p, half)
        paths.append(p)
    # --cloudbake EXE TEMPLATE: also a freshly baked cloud (written through io::Stream,
    # without grid offsets); --work DIR: where to bake it.
    args = sys.argv[1:]
    work = tmp
    if "--work" in args:
        i = args.index("--work")
        work = args[i + 1]
        del args[i:i + 2]
        os.makedirs(work, exist_ok=True)
    if "--cloudbake" in args:
        i = args.index("--cloudbake")
        exe, template = args[i + 1], args[i + 2]
        del args[i:i + 3]
        baked = os.path.join(work, "baked.vdb")
        rc = subprocess.call([exe, template, "-o", baked, "--voxel-size", "40", "--quiet"])
        check(rc == 0, "cloudbake %s exits 0 (got %d)" % (os.path.basename(template), rc))
        if rc == 0:
            paths.append(baked)
    paths += args
    for p in paths:
        pure = vdb_meta.read_header_pure(p)
        ref = vdb_meta.read_header_pyopenvdb(p)
        check(comparable(pure) == comparable(ref),
              "%s: pure reader matches pyopenvdb (%d grids: %s)"
              % (os.path.basename(p), len(ref), ", ".join(g["name"] for g in ref)))
        check(sorted((g["name"], vdb_meta.is_float_grid(g)) for g in pure)
              == sorted((g["name"], vdb_meta.is_float_grid(g)) for g in ref),
              "%s: float-grid test agrees" % os.path.basename(p))
    # Half-float grids report the float type, not a "_HalfFloat" one.
    check(vdb_meta.is_float_grid(vdb_meta.read_header_pure(paths[1])[0]),
          "half-float grid is a float grid")
    meta = vdb_meta.cloudbake_metadata(vdb_meta.read_header_pure(paths[0]))
    check(meta.get("cloudbake_version") == "0.1.0" and meta.get("cloudbake_seed") == -1
          and meta.get("cloudbake_voxel_size") == 0.25,
          "cloudbake metadata read: %s" % sorted(meta))

    # Bad files: truncations at many offsets, random bytes, a text file.
    data = open(paths[0], "rb").read()
    rng = random.Random(4)
    bad = [b"", b"not a vdb file at all\n", bytes(rng.randrange(256) for _ in range(4096))]
    bad += [data[:n] for n in sorted(set(rng.randrange(len(data)) for _ in range(60)))]
    mutated = bytearray(data)
    for _ in range(200):
        mutated[rng.randrange(min(len(data), 600))] = rng.randrange(256)
    bad.append(bytes(mutated))
    outcomes = {"refused": 0, "read": 0, "other": []}
    for i, b in enumerate(bad):
        p = os.path.join(tmp, "bad_%03d.vdb" % i)
        open(p, "wb").write(b)
        try:
            vdb_meta.read_header_pure(p)
            outcomes["read"] += 1  # a truncation after the headers we read is fine
        except vdb_meta.VDBFormatError:
            outcomes["refused"] += 1
        except Exception as e:  # noqa: BLE001 - what this test is looking for
            outcomes["other"].append("%s: %r" % (p, e))
    check(not outcomes["other"], "bad files: %d refused with VDBFormatError, %d readable "
          "prefixes, other errors: %s" % (outcomes["refused"], outcomes["read"],
                                          outcomes["other"][:3]))
    check(outcomes["refused"] >= 3, "empty, text and random files are refused")
    if not failures:
        for f in os.listdir(tmp):
            os.unlink(os.path.join(tmp, f))
        os.rmdir(tmp)
    print("%d failure(s)" % len(failures))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
