"""Integration tests of the real cloudrender as users run it, where unit tests cannot reach:
the golden images, anti-aliasing, the sky's banding, EXR output, refusals of bad input with
their exit codes, the examples, the POV-Ray export and the light export (grids that other
tools write are render_foreign_test.py's). Each test method of RenderCli is one CTest test:

    render_cli_test.py --cloudrender EXE [--cloudbake EXE] [--examples DIR]
                       [--golden DIR] [--update-golden] [RenderCli.test_NAME ...]

Inputs are made here: pyopenvdb grids (odd transforms, half floats), a vdb_tool fog sphere,
a Blender Mantaflow smoke cache, examples baked by the real cloudbake. Images are read back
with OpenImageIO. Loops over inputs, views and formats are subtests. A test whose tool (vdb_tool, Blender,
POV-Ray, a built cloudbake) is missing raises unittest.SkipTest; exit 77 = skipped.
"""
import json
import math
import os
import shutil
import sys
import time

import numpy as np
import OpenImageIO as oiio
import pyopenvdb as vdb

import render_cli_common as common
from render_cli_common import HERE, alpha_mask, blob_cloud, centroid, fog_grid, iou, read_image


class RenderCli(common.RenderCliCase):
    def test_golden(self):
        """64x48 renders of a deterministic pyopenvdb cloud against committed golden PNGs: the
        ontogenetic model without and with cast shadows, and --lighting physical, each over
        the sky and --transparent (anti-aliased and dithered as by default)."""
        g = blob_cloud()
        vdb.write(self.path("blobs.vdb"), grids=[g])
        worst = []
        cases = (("blobs_sky", ["--shadows", "off"]), ("blobs_transparent", ["--shadows", "off", "--transparent"]),
                 ("blobs_sky_shadows", []), ("blobs_transparent_shadows", ["--transparent"]),
                 ("blobs_sky_physical", ["--lighting", "physical"]),
                 ("blobs_transparent_physical", ["--lighting", "physical", "--transparent"]))
        for name, flags in cases:
            with self.subTest(image=name):
                out = self.path(name + ".png")
                self.render(self.path("blobs.vdb"), out, "--res", "64x48", "--kappa", "0.15", *flags)
                golden = os.path.join(common.ARGS.golden, name + ".png")
                if common.ARGS.update_golden:
                    shutil.copy(out, golden)
                    continue
                a, sa = read_image(out)
                b, sb = read_image(golden)
                self.assertEqual(a.shape, b.shape, "shape vs golden")
                d = np.abs(a - b)
                worst.append((name, d.max(), d.mean()))
                # Tolerances: 3/255 per channel anywhere (compiler/libm differences), 0.3/255 on average.
                self.assertLessEqual(d.max(), 3 / 255 + 1e-6, f"max diff {d.max()*255:.2f}/255")
                self.assertLessEqual(d.mean(), 0.3 / 255, f"mean diff {d.mean()*255:.3f}/255")
        print("golden:", worst)

    def test_antialiasing(self):
        """A hard-edged opaque cube seen at an angle. Its true pixel coverage is taken from a
        --samples 256 render. With one ray per pixel the silhouette is a staircase of 0 and 1
        alpha; with the default --samples, every row and column where the true coverage is
        intermediate (a pixel in [0.25, 0.75]) shows intermediate alpha, and the alpha follows
        the coverage closely (pixels whose true coverage is near 0 or 1 may round to it). The
        images are the same for any --threads."""
        g = fog_grid()
        g.fill((0, 0, 0), (63, 63, 63), 1.0, True)
        vdb.write(self.path("cube.vdb"), grids=[g])
        view = ["--res", "96x96", "--transparent", "--kappa", "20", "--camera", "150,120,200", "--look-at", "32,32,32",
                "--fov", "40", "--shadows", "off"]
        alpha = {}
        for spp in ("1", "4", "256"):
            out = self.path(f"cube{spp}.png")
            self.render(self.path("cube.vdb"), out, *view, "--samples", spp)
            alpha[spp] = read_image(out)[0][..., 3]
        truth = alpha["256"]

        def coverage_shown(a):
            """(lines whose true coverage is intermediate somewhere, those that show it)"""
            lines = shown = 0
            for got, ref in ((a, truth), (a.T, truth.T)):
                for line, ref_line in zip(got, ref):
                    if not ((ref_line >= 0.25) & (ref_line <= 0.75)).any():
                        continue
                    lines += 1
                    shown += bool(((line > 0.01) & (line < 0.99)).any())
            return lines, shown

        n, shown1 = coverage_shown(alpha["1"])
        n4, shown4 = coverage_shown(alpha["4"])
        self.assertGreater(n, 60, "the cube's silhouette should cross many rows and columns")
        self.assertLess(shown1, 0.5 * n, f"one ray per pixel: {shown1} of {n} lines already show partial alpha")
        self.assertEqual(shown4, n4, f"--samples 4: only {shown4} of {n4} lines with partial coverage show it")
        edge = (truth > 0.01) & (truth < 0.99)
        err1, err4 = (np.abs(alpha[s][edge] - truth[edge]) for s in ("1", "4"))
        self.assertLess(err4.mean(), 0.5 * err1.mean(), f"mean edge error {err4.mean():.3f} (one ray: {err1.mean():.3f})")
        self.assertLess(err4.max(), 0.4, f"largest edge error {err4.max():.3f}")
        # Deterministic across thread counts.
        outs = []
        for t in ("1", "2"):
            self.render(self.path("cube.vdb"), self.path(f"cube_t{t}.png"), *view, "--threads", t)
            outs.append(open(self.path(f"cube_t{t}.png"), "rb").read())
        self.assertEqual(outs[0], outs[1], "--threads 1 and 2 differ with anti-aliasing")
        err = self.tool([common.ARGS.cloudrender, self.path("cube.vdb"), "-o", self.path("x.png"), "--samples", "0"], expect=2).stderr
        self.assertIn("--samples 0: expected rays per pixel from 1 to 256", err)
        self.assertFalse(os.path.exists(self.path("x.png")))

    def test_sky_banding(self):
        """A sky-only 1920x1080 render (the camera looks up, away from the grid): the 8-bit PNG is
        dithered, so its 8x8-block means follow the linear render's sRGB codes to a fraction of a
        code, where plain rounding leaves bands (errors near half a code); and the gradient has
        no kink at the horizon (its slope across the horizon row changes smoothly)."""
        vdb.write(self.path("blobs.vdb"), grids=[blob_cloud()])
        view = ["--res", "1920x1080", "--camera", "0,0,0", "--look-at", "0,0.25,-1", "--fov", "60", "--shadows", "off",
                "--samples", "1"]
        self.render(self.path("blobs.vdb"), self.path("sky.png"), *view)
        self.render(self.path("blobs.vdb"), self.path("sky.exr"), *view)
        png, _ = read_image(self.path("sky.png"))
        lin, _ = read_image(self.path("sky.exr"))
        lin = np.clip(lin[..., :3], 0, 1)
        code = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * np.power(lin, 1 / 2.4) - 0.055) * 255
        got = png[..., :3] * 255

        def blocks(a):
            h, w = a.shape[0] // 8 * 8, a.shape[1] // 8 * 8
            return a[:h, :w].reshape(h // 8, 8, w // 8, 8, -1).mean(axis=(1, 3))

        # The EXR is half-float: its codes are exact to about 0.1 of a code.
        err = np.abs(blocks(got) - blocks(code)).max()
        rounded = np.abs(blocks(np.round(code)) - blocks(code)).max()
        self.assertGreater(rounded, 0.3, "the test sky should band when rounded (a gradient of many pixels per code)")
        self.assertLess(err, 0.25, f"dithered blocks are off by up to {err:.3f} codes (rounding: {rounded:.3f})")
        # The horizon: rows of the linear image, slope by row; no jump at the horizon row.
        green = lin[..., 1].mean(axis=1)
        slope = np.diff(green)
        horizon = int(np.argmax(np.abs(np.diff(slope))))  # where the slope changes most
        jump = np.abs(np.diff(slope)).max()
        self.assertLess(jump, 4 * np.median(np.abs(np.diff(slope))) + 2e-4,
                        f"the sky's slope jumps by {jump:.2e} at row {horizon}: a line at the horizon")

    def test_exr(self):
        """EXR: linear half RGBA; alpha is the opacity with --transparent, colour premultiplied."""
        vdb.write(self.path("blobs.vdb"), grids=[blob_cloud()])
        self.render(self.path("blobs.vdb"), self.path("a.exr"), "--res", "48x32", "--kappa", "0.15", "--transparent")
        self.render(self.path("blobs.vdb"), self.path("a.png"), "--res", "48x32", "--kappa", "0.15", "--transparent")
        px, spec = read_image(self.path("a.exr"))
        self.assertEqual(spec.nchannels, 4)
        self.assertEqual(list(spec.channelnames), ["R", "G", "B", "A"])
        self.assertEqual(spec.format, oiio.HALF, "EXR pixel type, expected half")
        self.assertTrue(np.isfinite(px).all(), "non-finite EXR pixels")
        # Premultiplied: no colour where nothing covers the pixel. (Thin cloud may be brighter
        # than its opacity: the Hermite weights of eq. 3.16 need not sum to o.)
        clear = px[..., 3] == 0
        self.assertTrue(clear.any() and (px[clear][:, :3] == 0).all(), "EXR colour where alpha is 0: not premultiplied")
        png, _ = read_image(self.path("a.png"))
        self.assertTrue(np.abs(png[..., 3] - px[..., 3]).max() <= 1 / 255 + 1e-3, "EXR and PNG alpha disagree")
        self.assertGreater(px[..., 3].max(), 0.8, "alpha range")
        self.assertEqual(px[0, 0, 3], 0.0, "alpha range: the corner sees no cloud")

    def test_errors(self):
        """Render-side refusals of bad input: exit codes, messages with the path, no output left."""
        good = self.path("good.vdb")
        vdb.write(good, grids=[blob_cloud()])
        raw = open(good, "rb").read()
        cases = {
            "empty.vdb": b"",
            "text.vdb": b"this is not a vdb file\n" * 10,
            "png.vdb": open(os.path.join(common.ARGS.golden, "blobs_sky.png"), "rb").read(),
            "random.vdb": np.random.default_rng(7).integers(0, 256, 4096, dtype=np.uint8).tobytes(),
        }
        for cut in (4, 12, 30, 100, len(raw) // 3, len(raw) // 2, len(raw) - 7):
            cases[f"trunc{cut}.vdb"] = raw[:cut]
        rng = np.random.default_rng(11)
        for n in range(6):
            b = bytearray(raw)
            for pos in rng.integers(0, len(b), 8):
                b[pos] = int(rng.integers(0, 256))
            cases[f"mut{n}.vdb"] = bytes(b)
        for name, data in cases.items():
            with self.subTest(input=name):
                p = self.path(name)
                open(p, "wb").write(data)
                out = self.path(name + ".png")
                t0 = time.monotonic()
                r = self.tool([common.ARGS.cloudrender, p, "-o", out], expect=None, timeout=60)
                dt = time.monotonic() - t0
                if name.startswith("mut") and r.returncode == 0:
                    # A mutation in padding or a value may leave a valid file: then a whole PNG.
                    self.assertEqual(open(out, "rb").read(8), b"\x89PNG\r\n\x1a\n", "exit 0 but no PNG written")
                    continue
                self.assertEqual(r.returncode, 3, f"stderr: {r.stderr}")
                self.assertIn(p, r.stderr, "message does not name the path")
                self.assertFalse(os.path.exists(out), "output left behind")
                self.assertLess(dt, 10, "seconds to refuse")
        # A template or scene given where a grid belongs: said in words, not a byte offset.
        scene = os.path.join(common.ARGS.examples, "field_humilis.json")
        err = self.tool([common.ARGS.cloudrender, scene, "-o", self.path("json.png")], expect=3).stderr
        self.assertIn("it is JSON, not a grid", err)
        self.assertNotIn("byte offset", err)
        # --help names the program, not the path it was started by.
        out = self.tool([common.ARGS.cloudrender, "--help"], expect=0).stdout
        self.assertIn("Usage: cloudrender ", out)
        # -q is --quiet, as in cloudbake: nothing on stderr.
        r = self.tool([common.ARGS.cloudrender, good, "-q", "-o", self.path("quiet.png"), "--res", "32x24"], expect=0)
        self.assertEqual(r.stderr, "")
        # The POV-Ray hint renders without the interactive preview (-D).
        r = self.tool([common.ARGS.cloudrender, good, "--export-pov", self.path("hint.pov"), "--res", "32x24"], expect=0)
        self.assertIn("render with: povray -D +I", r.stderr)
        # A missing --grid lists the file's grids.
        err = self.tool([common.ARGS.cloudrender, good, "-o", self.path("x.png"), "--grid", "nope"], expect=3).stderr
        self.assertTrue("'density'" in err and "Tree_float_5_4_3" in err, f"missing --grid message: {err}")
        # Limits before allocation: refused at once, with the size in the message.
        for res, code in (("70000x10", 4), ("65536x65536", 4), ("0x10", 2), ("10", 2)):
            with self.subTest(res=res):
                t0 = time.monotonic()
                err = self.tool([common.ARGS.cloudrender, good, "-o", self.path("x.png"), "--res", res], expect=code).stderr
                self.assertLess(time.monotonic() - t0, 1.0, f"--res {res} not refused at once")
                if code == 4:
                    self.assertIn(res, err, "message lacks the size")
        # Output equal to the input (another spelling of it too) is refused; the input survives.
        same = self.path("same.png")
        shutil.copy(good, same)
        before = open(same, "rb").read()
        self.tool([common.ARGS.cloudrender, same, "-o", same], expect=5)
        self.tool([common.ARGS.cloudrender, same, "-o", os.path.join(self.tmp, ".", "same.png")], expect=5)
        self.assertEqual(open(same, "rb").read(), before, "input changed")
        # Missing output folder; unknown extension; bad flags.
        self.tool([common.ARGS.cloudrender, good, "-o", self.path("no/such/dir/x.png")], expect=5)
        self.tool([common.ARGS.cloudrender, good, "-o", self.path("x.tif")], expect=2)
        self.tool([common.ARGS.cloudrender, good, "-o", self.path("x.png"), "--camera", "1,2"], expect=2)
        self.tool([common.ARGS.cloudrender, good, "-o", self.path("x.png"), "--fov", "200"], expect=2)
        self.tool([common.ARGS.cloudrender, good], expect=2)
        self.tool([common.ARGS.cloudrender, self.path("does-not-exist.vdb"), "-o", self.path("x.png")], expect=3)
        # The light: a zero or non-finite sun, bad modes, bad physical parameters
        # are usage errors naming the flag or the scene field; nothing is written.
        light_flags = ((["--sun", "0,0,0"], "--sun"), (["--sun", "nan,1,0"], "--sun"), (["--sun", "inf,1,0"], "--sun"),
                       (["--shadows", "maybe"], "--shadows"), (["--lighting", "pbr"], "--lighting"),
                       (["--shadow-step", "0"], "--shadow-step"))
        for flags, named in light_flags:
            with self.subTest(flags=flags):
                err = self.tool([common.ARGS.cloudrender, good, "-o", self.path("l.png")] + flags, expect=2).stderr
                self.assertIn(named, err)
                self.assertFalse(os.path.exists(self.path("l.png")), "output written")
        for field, value, pointer in (("sun", {"direction": [0, 0, 0]}, "/sun/direction"),
                                      ("shading", {"albedo": -0.1}, "/shading/albedo"),
                                      ("shading", {"cast_shadows": 1}, "/shading/cast_shadows"),
                                      ("shading", {"model": "pbr"}, "/shading/model")):
            with self.subTest(field=pointer):
                scene = self.path("bad_scene.json")
                with open(scene, "w") as f:
                    json.dump({"cloudbake": 1, field: value}, f)
                err = self.tool([common.ARGS.cloudrender, good, "--scene", scene, "-o", self.path("l.png"),
                                 "--lighting", "physical"], expect=2).stderr
                self.assertIn(pointer, err)
                self.assertFalse(os.path.exists(self.path("l.png")), "output written")
        left = [f for f in os.listdir(self.tmp) if ".tmp-" in f]
        self.assertEqual(left, [], "temporary files left")

    def test_regressions(self):
        """Inputs that once crashed, leaked or aborted the reader under libFuzzer (kept in
        vdb_regressions/): each is refused with exit 3 and the path, nothing is written."""
        folder = os.path.join(HERE, "vdb_regressions")
        names = sorted(os.listdir(folder))
        self.assertTrue(names, "no regression inputs")
        for name in names:
            with self.subTest(input=name):
                p = os.path.join(folder, name)
                out = self.path(name + ".png")
                r = self.tool([common.ARGS.cloudrender, p, "-o", out], expect=3, timeout=60)
                self.assertIn(p, r.stderr, "message lacks the path")
                self.assertFalse(os.path.exists(out), "output written")

    def test_examples(self):
        """The three examples baked by the real cloudbake render as centred clouds."""
        if not common.ARGS.cloudbake or not os.access(common.ARGS.cloudbake, os.X_OK):
            self.skipTest("cloudbake is not built")
        for name in ("cumulus_humilis", "cumulus_mediocris", "cumulus_congestus"):
            with self.subTest(example=name):
                v = self.path(name + ".vdb")
                self.tool([common.ARGS.cloudbake, os.path.join(common.ARGS.examples, name + ".json"), "-o", v, "--quiet"], timeout=300)
                out = self.path(name + ".png")
                self.render(v, out, "--res", "90x60", "--transparent")
                m = alpha_mask(out)
                self.assertGreater(m.sum(), 300, "pixels covered")
                cx, cy = centroid(m)
                self.assertTrue(abs(cx - 45) < 8 and abs(cy - 30) < 8, f"centroid ({cx:.1f}, {cy:.1f}) far from the centre")
                px, _ = read_image(out)
                # Thick white cumulus: the opaque core is bright (sRGB > 0.6) with default shading.
                core = px[..., 3] > 0.95
                self.assertGreater(core.sum(), 50, "no opaque core with the default kappa")
                self.assertGreater(px[core][:, :3].mean(), 0.6, "core not white")

    def test_pov(self):
        """--export-pov: POV-Ray renders the same cloud into the same pixels as cloudrender
        --transparent (alpha masks, IoU >= 0.9), for a front and an oblique camera."""
        if not shutil.which("povray"):
            self.skipTest("povray is not installed")
        g = blob_cloud()
        vdb.write(self.path("blobs.vdb"), grids=[g])
        for view, cam in (("front", []), ("oblique", ["--camera", "60,35,70", "--look-at", "0,2,0"])):
            with self.subTest(view=view):
                pov = self.path(f"{view}.pov")
                ours = self.path(f"{view}_ours.png")
                self.tool([common.ARGS.cloudrender, self.path("blobs.vdb"), "-o", ours, "--export-pov", pov, "--res", "96x64", "--kappa", "0.15",
                     "--transparent", "--quiet", *cam])
                self.assertTrue(os.path.exists(pov[:-4] + ".df3"), "no df3 written")
                theirs = self.path(f"{view}_pov.png")
                # Run from another folder: the .pov must find its df3 anyway.
                self.tool(["povray", f"+I{pov}", f"+O{theirs}", "+W96", "+H64", "+UA", "-D", "-V", "+FN"], timeout=120, expect=0)
                a, b = alpha_mask(ours), alpha_mask(theirs)
                self.assertTrue(a.sum() > 200, f"{view}: cloudrender mask has {a.sum()} pixels")
                score = iou(a, b)
                print(f"pov {view}: IoU {score:.3f} ({a.sum()} vs {b.sum()} pixels)")
                self.assertGreaterEqual(score, 0.9, "POV-Ray and cloudrender masks differ: IoU")
        # Without --transparent the .pov has a sky and no +UA alpha hole.
        self.tool([common.ARGS.cloudrender, self.path("blobs.vdb"), "--export-pov", self.path("sky.pov"), "--res", "48x32", "--quiet"])
        text = open(self.path("sky.pov")).read()
        self.assertTrue("sky_sphere" in text and "right <-" in text, "sky or mirrored camera missing from the .pov")
        # The df3: big-endian sizes = active box + 2 (padding), values scaled to 65535 at most.
        df3 = open(self.path("front.df3"), "rb").read()
        nx, ny, nz = (int.from_bytes(df3[i:i + 2], "big") for i in (0, 2, 4))
        lo, hi = g.evalActiveVoxelBoundingBox()
        self.assertEqual((nx, ny, nz), tuple(h - l + 3 for l, h in zip(lo, hi)), f"df3 size for box {lo}..{hi}")
        vals = np.frombuffer(df3[6:], dtype=">u2").reshape(nz, ny, nx)
        self.assertTrue(vals.max() == 65535 and vals[0].max() == 0 and vals[-1].max() == 0 and vals[:, :, 0].max() == 0,
              "df3 not scaled to 65535 or not padded")


    # ------------------------------------------------------------------ --export-light

    def export_light(self, src, out, *flags, expect=0):
        return self.tool([common.ARGS.cloudrender, src, "--export-light", out, "--quiet", *flags], expect=expect)

    def assert_light_grids(self, src, out):
        """OUT holds the density (same name, values, transform, active voxels) and the light
        grids on its active voxels and every voxel within one of them (a trilinear lookup
        where the density is not zero reads those); returns (density, sun_transmittance,
        multiple_scattering)."""
        names = {m.name: m for m in vdb.readAllGridMetadata(out)}
        self.assertEqual(set(names), {"density", "sun_transmittance", "multiple_scattering"}, f"{out}: grids")
        src_d = vdb.read(src, "density")
        d, t, ms = (vdb.read(out, n) for n in ("density", "sun_transmittance", "multiple_scattering"))
        self.assertIsInstance(t, vdb.FloatGrid)
        self.assertIsInstance(ms, vdb.Vec3SGrid)
        for g in (d, t, ms):
            self.assertEqual(g.gridClass, vdb.GridClass.FOG_VOLUME, f"{g.name}: class")
            for p in ((0, 0, 0), (7, -3, 11), (100, 40, -25)):
                np.testing.assert_allclose(g.transform.indexToWorld(p), src_d.transform.indexToWorld(p), rtol=1e-12, atol=1e-9,
                                           err_msg=f"{g.name}: transform differs from the input's density")
        def active(g):
            out = set()
            for v in g.citerOnValues():  # a tile stands for its whole box
                lo, hi = v.min, v.max
                out.update((i, j, k) for i in range(lo[0], hi[0] + 1) for j in range(lo[1], hi[1] + 1) for k in range(lo[2], hi[2] + 1))
            return out
        want = active(src_d)
        wider = {(i + a, j + b, k + c) for (i, j, k) in want for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)}
        self.assertEqual(active(d), want, "density: active voxels")
        self.assertEqual(active(t), wider, "sun_transmittance: active voxels")
        self.assertEqual(active(ms), wider, "multiple_scattering: active voxels")
        sa, da = src_d.getConstAccessor(), d.getConstAccessor()
        self.assertTrue(all(sa.getValue(c) == da.getValue(c) for c in want), "density values changed")
        tv = np.array([v.value for v in t.citerOnValues()])
        self.assertTrue(np.all(tv > 0) and np.all(tv <= 1), f"sun_transmittance outside (0, 1]: {tv.min()} .. {tv.max()}")
        mv = np.array([v.value for v in ms.citerOnValues()])
        self.assertTrue(np.all(np.isfinite(mv)) and np.all(mv >= 0) and mv.max() > 0, "multiple_scattering not finite, >= 0 and > 0 somewhere")
        self.assertEqual(t["sun_direction"], ms["sun_direction"])
        for g in (t, ms):
            for key in ("cloudbake_light", "sun_direction", "sun_irradiance", "kappa", "albedo", "phase", "anisotropy"):
                self.assertIn(key, g.metadata, f"{g.name}: metadata {key}")
        return d, t, ms

    def test_export_light(self):
        """--lighting physical --export-light: a cube lit from +y (transmittance falls as
        exp(-kappa*depth) from its sunlit face, ~1 there) and a cloud baked by cloudbake."""
        g = fog_grid()
        g.transform = vdb.createLinearTransform(voxelSize=0.5)
        acc = g.getAccessor()
        for i in range(16):
            for j in range(16):
                for k in range(16):
                    acc.setValueOn((i, j, k), 1.0)
        cube = self.path("cube.vdb")
        vdb.write(cube, grids=[g])
        out = self.path("cube_light.vdb")
        err = self.export_light(cube, out, "--lighting", "physical", "--sun", "0,1,0", "--kappa", "0.4").stderr
        d, t, ms = self.assert_light_grids(cube, out)
        ta = t.getConstAccessor()
        column = [ta.getValue((8, j, 8)) for j in range(15, -1, -1)]  # from the sunlit face down
        self.assertGreater(column[0], 0.85, f"sunlit face: T {column[0]}")
        self.assertTrue(all(b < a for a, b in zip(column, column[1:])), f"T not decreasing away from the sun: {column}")
        # kappa 0.4 per world unit, voxel 0.5: optical depth 0.2 per voxel below the face.
        for depth in (4, 8, 12):
            want = math.exp(-0.2 * depth)
            self.assertAlmostEqual(column[depth] / column[0], want, delta=0.1 * want,
                                   msg=f"T at depth {depth} voxels relative to the face")
        self.assertEqual(t["sun_direction"], "0,1,0")
        # One voxel above the sunlit face, outside the density, the light is the sun's own.
        self.assertGreaterEqual(ta.getValue((8, 16, 8)), column[0], "T just outside the sunlit face")
        self.assertEqual(t["phase"], "henyey_greenstein")
        self.assertAlmostEqual(float(t["anisotropy"]), 0.691786, places=5, msg="g of the default u = 0.75 (eq. 3.14-3.15)")
        self.assertIn("wrote " + self.path("again.vdb"), self.tool([common.ARGS.cloudrender, cube, "--export-light", self.path("again.vdb"),
                                                 "--lighting", "physical", "--sun", "0,1,0", "--kappa", "0.4"]).stderr)
        # Together with an image, the same grids.
        self.tool([common.ARGS.cloudrender, cube, "-o", self.path("cube.png"), "--res", "32x24", "--export-light", self.path("both.vdb"),
                   "--lighting", "physical", "--sun", "0,1,0", "--kappa", "0.4", "--quiet"])
        self.assertTrue(os.path.exists(self.path("cube.png")) and os.path.exists(self.path("both.vdb")))
        if common.ARGS.cloudbake and os.access(common.ARGS.cloudbake, os.X_OK):
            baked = self.path("c.vdb")
            self.tool([common.ARGS.cloudbake, os.path.join(common.ARGS.examples, "cumulus_humilis.json"), "-o", baked, "--voxel-size", "40", "--quiet"])
            self.export_light(baked, self.path("c_light.vdb"), "--lighting", "physical")
            self.assert_light_grids(baked, self.path("c_light.vdb"))

    def test_export_light_errors(self):
        """Each refusal: its exit status, a message naming the flag, and no file written."""
        g = blob_cloud()
        src = self.path("blobs.vdb")
        vdb.write(src, grids=[g])
        out = self.path("light.vdb")
        cases = [
            ([src, "--export-light", out], 2, "only with --lighting physical", out),
            ([src, "--export-light", out, "--lighting", "reference"], 2, "only with --lighting physical", out),
            ([src, "--export-light", self.path("missing/light.vdb"), "--lighting", "physical"], 5, "--export-light", self.path("missing/light.vdb")),
            ([src, "--export-light", src, "--lighting", "physical"], 5, "--export-light", None),
            ([src, "--export-light", self.path("light.exr"), "--lighting", "physical"], 2, "ending in .vdb", self.path("light.exr")),
        ]
        for args, code, words, absent in cases:
            with self.subTest(args=args[1:]):
                p = self.tool([common.ARGS.cloudrender, *args], expect=code)
                self.assertIn("--export-light", p.stderr)
                self.assertIn(words, p.stderr)
                if absent:
                    self.assertFalse(os.path.exists(absent), f"{absent} written")
        self.assertEqual(os.listdir(self.tmp), ["blobs.vdb"], "a file or temporary left behind")
        # An input that already holds light grids (an exported file) is refused before any work.
        self.export_light(src, out, "--lighting", "physical")
        again = self.path("again.vdb")
        p = self.tool([common.ARGS.cloudrender, out, "--export-light", again, "--lighting", "physical"], expect=2)
        self.assertIn("--export-light", p.stderr)
        self.assertIn("already holds a grid named 'sun_transmittance'", p.stderr)
        self.assertFalse(os.path.exists(again))




if __name__ == "__main__":
    sys.exit(common.main(__doc__))
