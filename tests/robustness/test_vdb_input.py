#!/usr/bin/python3
"""Bad VDB input to cloudrender is refused with exit 3, never a crash or a hang.

Inputs (OpenVDB and NanoVDB: cloudbake's float and Fp16 .nvdb and
nanovdb_convert's zip and blosc files are damaged like the .vdb files): a missing path, a folder, a FIFO, /dev/null, a 0-byte file, a text file and a PNG
named .vdb, seeded random bytes, a real file (baked by cloudbake, and a multi-grid file
made with pyopenvdb) truncated at many offsets and with seeded byte mutations, a file whose
metadata claims a huge bounding box, grids whose voxels sit 2^29 apart or past 2^31,
transforms patched to 0 / NaN / Inf, a frustum transform, a missing --grid, vector grids,
a level set, a bool grid, a file without grids.

Each: exit 3 with the path in the message (and the file's grids where they can be listed);
mutations may also render (exit 0) when they only touched voxel values or padding, then a
PNG must exist. Any signal, sanitizer report or timeout fails.
"""
import os
import random
import re
import shutil
import struct
import sys
import zlib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import robust  # noqa: E402


def png_bytes(w=4, h=3):
    raw = b"".join(b"\x00" + bytes([255, 0, 0] * w) for _ in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def multi_grid_vdb(path):
    import pyopenvdb as vdb
    d = vdb.FloatGrid()
    d.fill((0, 0, 0), (11, 7, 9), 0.5, True)
    # Assigning .metadata replaces all of it, the name included: set it first.
    d.metadata = {"creator": "robustness test", "note": "x" * 64}
    d.name = "density"
    d.gridClass = vdb.GridClass.FOG_VOLUME
    d.transform = vdb.createLinearTransform(voxelSize=0.1)
    t = vdb.FloatGrid()
    t.fill((2, 2, 2), (5, 5, 5), 300.0, True)
    t.name = "temperature"
    v = vdb.Vec3SGrid()
    v.fill((0, 0, 0), (3, 3, 3), (1.0, 0.0, 0.0), True)
    v.name = "velocity"
    vdb.write(path, grids=[d, t, v])


def patch_after(data, name, fmt, values, skip=0):
    """Overwrite the value that follows metadata/map `name` (an int32-length-prefixed string)."""
    i = data.find(name)
    if i < 0:
        return None
    j = i + len(name) + skip
    out = bytearray(data)
    packed = struct.pack(fmt, *values)
    out[j:j + len(packed)] = packed
    return bytes(out)


def mutations_flag(ap):
    ap.add_argument("--mutations", type=int, default=0, help="seeded mutations per real file (default 200, 60 sanitized)")


class VdbInput(robust.RobustCase):
    title = "VDB input to cloudrender"
    scratch_prefix = "robust-vdb-"

    def test_bad_input_is_refused(self):
        args, scratch = self.args, self.scratch
        if not args.mutations:
            args.mutations = 60 if args.sanitized else 200
        self.need("cloudrender")
        out = scratch.sub("out")
        png = os.path.join(out, "img.png")
        timeout = 120 if args.sanitized else 30
        render = [args.cloudrender]

        def case(name, path, codes=(3,), words=(), extra=(), accept_render=False, path_word=True):
            """One input: refused with `codes` and the path in the message (or, with
            accept_render, rendered to a PNG); nothing else left. Returns the run's Result."""
            if not self.wanted(name):
                return None
            ran = []
            with self.case(name):
                r = robust.run(render + [path, "-o", png, "--res", "32x24", "--quiet"] + list(extra), timeout=timeout)
                ran.append(r)
                if accept_render and r.rc == 0 and not r.crashed():
                    problems = []
                    if not os.path.exists(png) or open(png, "rb").read(8) != b"\x89PNG\r\n\x1a\n":
                        problems.append("exit 0 but no PNG")
                else:
                    must = list(words) + ([path] if path_word else [])
                    problems = robust.check_error(r, codes, "cloudrender", must)
                left = [n for n in robust.listing(out) if not (r.rc == 0 and n == "img.png")]
                if left:
                    problems.append("left in output folder: %s" % left)
                for n in robust.listing(out):
                    os.unlink(os.path.join(out, n))
                self.add(name, r, problems, files_left=",".join(left) or "none")
            return ran[0] if ran else None

        ind = scratch.sub("in")
        # --- not VDB files at all ----------------------------------------------------------
        case("missing file", os.path.join(ind, "nope.vdb"))
        folder = scratch.sub("in/folder.vdb")
        case("a folder named .vdb", folder)
        fifo = os.path.join(ind, "fifo.vdb")
        os.mkfifo(fifo)
        case("a FIFO named .vdb (must not block)", fifo)
        case("/dev/null", "/dev/null")
        case("0-byte file", scratch.write("in/empty.vdb", b""))
        case("text file named .vdb", scratch.write("in/text.vdb", "this is not a grid\n" * 20))
        case("PNG named .vdb", scratch.write("in/image.vdb", png_bytes()))
        case("JSON template named .vdb", scratch.write("in/template.vdb", robust.small_template()))
        rng = random.Random(5)
        for n in (1, 8, 64, 4096, 1 << 20):
            case("random bytes (%d)" % n, scratch.write("in/random_%d.vdb" % n, bytes(rng.getrandbits(8) for _ in range(n))))
        case("VDB magic then random bytes",
             scratch.write("in/magic.vdb", struct.pack("<i", 0x56444220) + bytes(rng.getrandbits(8) for _ in range(4000))))

        # --- real files, damaged ---------------------------------------------------------
        reals = []
        multi = os.path.join(ind, "multi.vdb")
        multi_grid_vdb(multi)
        reals.append(("pyopenvdb 3-grid file", multi))
        if args.cloudbake:
            baked = os.path.join(ind, "baked.vdb")
            tpl = scratch.write("in/t.json", robust.small_template(voxel_size=60.0))
            r = robust.run([args.cloudbake, tpl, "-o", baked, "--quiet"], timeout=120)
            if r.rc == 0:
                reals.append(("cloudbake file", baked))
            else:
                self.add("bake the real input", r, ["cloudbake failed: %s" % robust.excerpt(r.err)])
            # NanoVDB input: cloudbake's float and Fp16 .nvdb.
            for half in (False, True):
                nv = os.path.join(ind, "baked_half.nvdb" if half else "baked.nvdb")
                r = robust.run([args.cloudbake, tpl, "-o", nv, "--quiet"] +
                               (["--half"] if half else []), timeout=120)
                if r.rc == 0:
                    reals.append(("cloudbake %s.nvdb" % ("Fp16 " if half else "float "), nv))
                else:
                    self.add("bake the real .nvdb input", r, ["cloudbake failed: %s" % robust.excerpt(r.err)])
        if shutil.which("nanovdb_convert"):
            # nanovdb_convert's zip and blosc codecs, on the 3-grid file (float, float, Vec3f).
            for flag, codec in (("-z", "zip"), ("-b", "blosc")):
                nv = os.path.join(ind, "multi_%s.nvdb" % codec)
                r = robust.run(["nanovdb_convert", "-f", flag, multi, nv], timeout=120)
                if r.rc == 0:
                    reals.append(("nanovdb_convert %s file" % codec, nv))
                else:
                    self.add("nanovdb_convert %s" % codec, r, ["nanovdb_convert failed: %s" % robust.excerpt(r.err)])
        for label, real in reals:
            # The undamaged file must render: otherwise every damaged case below proves nothing.
            ok = case("%s, intact" % label, real, codes=(0,), accept_render=True)
            if ok is not None and ok.rc != 0:
                self.add("%s, damaged variants" % label, None, ["not run: the intact file does not render"])
                continue
            data = open(real, "rb").read()
            size = len(data)
            spread = 12 if args.sanitized else 40   # the sanitizer build runs ~3x slower
            offsets = sorted(set(list(range(0, min(size, 96), 4 if not args.sanitized else 12)) +
                                 [size * k // spread for k in range(1, spread)] +
                                 [size - k for k in range(1, 9)]))
            for off in offsets:
                p = os.path.join(ind, "trunc" + os.path.splitext(real)[1])
                with open(p, "wb") as f:
                    f.write(data[:off])
                case("%s truncated at %d/%d" % (label, off, size), p)
            mut_rng = random.Random(20261214)
            n_mut = args.mutations if label == "cloudbake file" or len(reals) == 1 else args.mutations // 3
            for k in range(n_mut):
                b = bytearray(data)
                kind = mut_rng.choice(["bytes", "bytes", "int32", "chunk"])
                if kind == "bytes":
                    for _ in range(mut_rng.choice([1, 2, 4, 8])):
                        b[mut_rng.randrange(size)] = mut_rng.getrandbits(8)
                elif kind == "int32":   # lengths and counts are int32/int64 in VDB files
                    at = mut_rng.randrange(size - 4)
                    b[at:at + 4] = struct.pack("<i", mut_rng.choice([-1, 0x7FFFFFFF, -0x80000000, 1 << 24, 0]))
                else:
                    at = mut_rng.randrange(size)
                    del b[at:at + mut_rng.randrange(1, 64)]
                p = os.path.join(ind, "mut" + os.path.splitext(real)[1])
                with open(p, "wb") as f:
                    f.write(b)
                case("%s mutation %d (%s)" % (label, k, kind), p, accept_render=True)

        # --- structurally valid, semantically hostile -----------------------------------
        import pyopenvdb as vdb
        data = open(multi, "rb").read()
        big = patch_after(data, b"file_bbox_max", "<iii", (1 << 30, 1 << 30, 1 << 30), skip=4 + 5 + 4)
        if big:
            p = scratch.write("in/huge_bbox_meta.vdb", big)
            case("metadata claims a 2^30 bounding box", p, accept_render=True)
        g = vdb.FloatGrid()
        g.name = "density"
        g.gridClass = vdb.GridClass.FOG_VOLUME
        acc = g.getAccessor()
        acc.setValueOn((-(1 << 29), 0, 0), 1.0)
        acc.setValueOn((1 << 29, 0, 0), 1.0)
        p = os.path.join(ind, "far_apart.vdb")
        vdb.write(p, grids=[g])
        case("two voxels 2^30 apart", p, codes=(3, 4), accept_render=True)
        g2 = vdb.FloatGrid()
        g2.name = "density"
        g2.getAccessor().setValueOn((2147483000, 5, 5), 1.0)
        p = os.path.join(ind, "near_int_max.vdb")
        vdb.write(p, grids=[g2])
        case("a voxel near INT32_MAX", p, codes=(3, 4), accept_render=True)
        t = vdb.FloatGrid()
        t.name = "density"
        t.fill((-2048, -2048, -2048), (2047, 2047, 2047), 0.001, True)   # 2^36 active voxels, as tiles
        p = os.path.join(ind, "tiles.vdb")
        vdb.write(p, grids=[t])
        case("2^36 active voxels as tiles", p, codes=(3, 4), accept_render=True)
        fr = vdb.FloatGrid()
        fr.name = "density"
        fr.fill((0, 0, 0), (7, 7, 7), 1.0, True)
        fr.transform = vdb.createFrustumTransform((0, 0, 0), (8, 8, 8), 0.5, 10.0, 1.0)
        p = os.path.join(ind, "frustum.vdb")
        vdb.write(p, grids=[fr])
        case("frustum transform", p, accept_render=True)
        uni = os.path.join(ind, "uniform.vdb")
        ug = vdb.FloatGrid()
        ug.name = "density"
        ug.fill((0, 0, 0), (7, 7, 7), 1.0, True)
        ut = vdb.createLinearTransform(voxelSize=10.0)
        ut.translate((100.0, 0.0, 0.0))   # makes it a UniformScaleTranslateMap
        ug.transform = ut
        vdb.write(uni, grids=[ug])
        udata = open(uni, "rb").read()
        map_name = b"UniformScaleTranslateMap"
        # The map: name, then translation (3 doubles), scale (3 doubles), voxel size (3 doubles), ...
        # Fails as of 2026-12-14 (render): makeFogGrid calls getAffineMap() before its finite and
        # conditioning checks; OpenVDB throws ArithmeticError -> "internal error", exit 1.
        for label, vals in [("scale 0", (0.0, 0.0, 0.0)), ("scale NaN", (float("nan"),) * 3),
                            ("scale Inf", (float("inf"),) * 3), ("scale 1e-300", (1e-300,) * 3)]:
            pd = patch_after(udata, map_name, "<6d", (100.0, 0.0, 0.0) + vals)
            if pd is None:
                self.skip("transform " + label, "map name not found in the file")
                continue
            pd = patch_after(pd, map_name, "<3d", vals, skip=48)
            # A zero, NaN or infinite scale is no transform at all: refused. 1e-300 is merely odd.
            case("transform %s" % label, scratch.write("in/map_%s.vdb" % label.replace(" ", "_"), pd),
                 accept_render=(label == "scale 1e-300"), codes=(3, 4) if label == "scale 1e-300" else (3,))
        pd = patch_after(udata, map_name, "<3d", (float("nan"), 0.0, 0.0))
        if pd:
            case("transform translation NaN", scratch.write("in/map_translation_nan.vdb", pd))

        # --- grid choice ---------------------------------------------------------------
        case("--grid naming a missing grid", multi, words=["nope", "density", "temperature", "velocity"],
             extra=["--grid", "nope"])
        case("--grid naming a vector grid", multi, words=["velocity", "vec3"], extra=["--grid", "velocity"])
        vel = vdb.Vec3SGrid()
        vel.fill((0, 0, 0), (3, 3, 3), (0.0, 1.0, 0.0), True)
        vel.name = "velocity"
        p = os.path.join(ind, "vector_only.vdb")
        vdb.write(p, grids=[vel])
        case("only a vector grid", p, words=["velocity", "vec3"])
        ls = vdb.createLevelSetSphere(radius=5.0, center=(0, 0, 0), voxelSize=1.0)
        ls.name = "surface"
        p = os.path.join(ind, "levelset.vdb")
        vdb.write(p, grids=[ls])
        case("only a level set", p, words=["surface", "level set"])
        case("--grid naming a level set", p, words=["surface", "level set"], extra=["--grid", "surface"])
        bg = vdb.BoolGrid()
        bg.fill((0, 0, 0), (3, 3, 3), True, True)
        bg.name = "mask"
        p = os.path.join(ind, "bool_only.vdb")
        vdb.write(p, grids=[bg])
        case("only a bool grid", p, words=["mask"])
        p = os.path.join(ind, "no_grids.vdb")
        vdb.write(p, grids=[])
        case("a file without grids", p, words=["grid"])
        if args.cloudbake:
            nv = os.path.join(ind, "baked.nvdb")
            r = robust.run([args.cloudbake, os.path.join(ind, "t.json"), "-o", nv, "--quiet"], timeout=120)
            if r.rc == 0:
                case("a NanoVDB file (.nvdb)", nv, accept_render=True)


if __name__ == "__main__":
    robust.main(mutations_flag)
