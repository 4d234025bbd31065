"""cloudrender --lighting reference (the unbiased path tracer) against converged Blender Cycles.

Four cases, both renderers make a transparent linear EXR at --res (or the case's own
camera.resolution): Cycles with --cycles-samples samples and --volume-bounces bounces (Principled Volume: density kappa x grid, Color (1,1,1),
black absorption: albedo 1, anisotropy g(anisotropy_u) of eq. 3.14-3.15, full precision), and
cloudrender --lighting reference --spp --spp (the scene's shading: albedo 1, HG). Both are
box-filtered 2x2 (matched noise, and the two pixel filters). Inside the cloud (cloudrender's
alpha > 0.1) the Rec. 709 luminance must agree: mean within +-3 %, per-pixel Pearson
correlation >= 0.95. Cycles' images are cached under --work keyed by the VDB, the scene and
the settings, so a rerun costs cloudrender's renders only. Writes a table (stdout and
--work/reference_table.md) and a side-by-side PNG per case.

    test_light_reference.py --cloudbake B --cloudrender R --blender BL --python-dir python
                            --examples examples --work DIR [--spp 256] [--cycles-samples 512]
"""
import hashlib
import json
import os
import subprocess
import sys
import unittest


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import harness  # noqa: E402

SKY = harness.SKY
CONGESTUS_CAMERA = {"position": [0, 1400, 9000], "look_at": [0, 1400, 0], "fov": 30}

# name: how the grid is made, kappa, scene overrides.
CASES = [
    ("congestus_front", ("bake", "cumulus_congestus.json", 50), 0.05,
     {"camera": CONGESTUS_CAMERA, "sun": {"direction": [0.3, 0.6, 1.0], "strength": 3.0},
      "background": {"color": SKY}}),
    ("congestus_backlit", ("bake", "cumulus_congestus.json", 50), 0.05,
     {"camera": CONGESTUS_CAMERA, "sun": {"direction": [-0.2, 0.5, -1.0], "strength": 3.0},
      "background": {"color": SKY}}),
    # A 40 m cube of density 1 at 2 m voxels: optical depth 0.05 x 42 ~ 2 (with the ramps).
    ("cube_tau2", ("box", (20, 20, 20), 2.0), 0.05,
     {"camera": {"position": [0, 40, 160], "look_at": [0, 0, 0], "fov": 30},
      "sun": {"direction": [0, 1, 0], "strength": 3.0},
      "background": {"color": [0.04, 0.05, 0.07]}}),
    # A tall thin column, 120 x 1200 x 120 m at 10 m voxels, under a blue gradient sky, in a
    # portrait frame that it fills (about 20 x 200 px, 10 px wide after the 2x2 box): thinner,
    # most of its pixels would be edge pixels, where the two renderers' pixel filters differ.
    ("tall_thin", ("box", (12, 120, 12), 10.0), 0.01,
     {"camera": {"position": [0, 650, 2700], "look_at": [0, 600, 0], "fov": 30, "resolution": [80, 240]},
      "sun": {"direction": [1.0, 0.6, 0.4], "strength": 3.0},
      "background": {"zenith": [0.12, 0.25, 0.7], "horizon": [0.55, 0.65, 0.85]}}),
]


def make_box(path, dims, voxel):
    """A box of density 1, dims voxels, centred on the origin (x, z) and standing on y = 0."""
    import pyopenvdb as vdb
    g = vdb.FloatGrid()
    g.fill((0, 0, 0), tuple(d - 1 for d in dims), 1.0, True)
    g.name = "density"
    g.gridClass = vdb.GridClass.FOG_VOLUME
    # Blender's importer puts grids without cloudbake_version "as they are" (z-up, no
    # rotation) and the scene's camera, sun and sky with them; cloudrender reads every grid
    # y-up. With the key both see the same y-up world (without it a gradient sky differs,
    # and a camera that does not look along -z can miss the grid: an empty Cycles image).
    g["cloudbake_version"] = "crosscheck"
    ox, oz = -(dims[0] - 1) * voxel / 2, -(dims[2] - 1) * voxel / 2
    oy = 0.0 if dims[1] > 2 * dims[0] else -(dims[1] - 1) * voxel / 2
    g.transform = vdb.createLinearTransform([[voxel, 0, 0, 0], [0, voxel, 0, 0], [0, 0, voxel, 0], [ox, oy, oz, 1]])
    vdb.write(path, grids=[g])


def prepare_case(work, examples, cloudbake, res, source, kappa, overrides):
    """The case's grid (baked or made once in `work`) and scene file: (vdb, scene path, scene)."""
    os.makedirs(work, exist_ok=True)
    vdb = os.path.join(work, "cloud.vdb")
    template = os.path.join(examples, "cumulus_congestus.json")
    if source[0] == "bake":
        template = os.path.join(examples, source[1])
        if not os.path.exists(vdb):
            r = subprocess.run([cloudbake, template, "-o", vdb, "--voxel-size", str(source[2]), "--quiet"],
                               capture_output=True, text=True)
            if r.returncode != 0:
                raise RuntimeError("cloudbake %s failed: %s" % (template, r.stderr[-2000:]))
    elif not os.path.exists(vdb):
        make_box(vdb, source[1], source[2])
    shading = {"model": "physical", "albedo": 1.0, "anisotropy_u": 0.75, "kappa": kappa}
    scene = {"cloudbake": 1, "clouds": [{"template": template}], "shading": shading}
    scene.update(json.loads(json.dumps(overrides)))
    scene["camera"].setdefault("resolution", list(res))
    scene_path = os.path.join(work, "scene.json")
    with open(scene_path, "w") as f:
        json.dump(scene, f, indent=1)
    return vdb, scene_path, scene


def cpu_seconds(cmd):
    """Run cmd; (CompletedProcess, CPU seconds of the children: user + system)."""
    before = os.times()
    r = subprocess.run(cmd, capture_output=True, text=True)
    after = os.times()
    return r, (after.children_user - before.children_user) + (after.children_system - before.children_system)


class ReferenceAgreesWithCycles(unittest.TestCase):
    rows = []

    @classmethod
    def setUpClass(cls):
        a = harness.args
        cls.blender = harness.need_program(a.blender, "blender")
        os.makedirs(a.work, exist_ok=True)

    def run_ok(self, cmd):
        r, cpu = cpu_seconds(cmd)
        self.assertEqual(r.returncode, 0, "%s failed: %s" % (" ".join(cmd), r.stderr[-2000:]))
        return r, cpu

    def check_case(self, name, source, kappa, overrides):
        a = harness.args
        work = os.path.join(a.work, name)
        vdb, scene_path, scene = prepare_case(work, a.examples, a.cloudbake, a.res, source, kappa, overrides)
        w, h = scene["camera"]["resolution"]
        g = "%.6f" % harness.g_of_u(0.75)
        key = hashlib.sha256()
        with open(vdb, "rb") as f:
            grid_bytes = f.read()
        for part in (grid_bytes, json.dumps(scene, sort_keys=True).encode(),
                     ("%d %d %s %d" % (a.cycles_samples, a.volume_bounces, g, w)).encode()):
            key.update(part)
        cycles = os.path.join(work, "cycles_%s.exr" % key.hexdigest()[:16])
        cycles_cpu = os.path.join(cycles + ".cpu")
        if not os.path.exists(cycles):
            _, cpu = self.run_ok([self.blender, "-b", "--factory-startup", "-P", os.path.join(a.python_dir, "blender_render.py"),
                                  "--", vdb, cycles, "--scene", scene_path, "--res", "%dx%d" % (w, h),
                                  "--samples", str(a.cycles_samples), "--volume-bounces", str(a.volume_bounces),
                                  "--anisotropy", g, "--albedo", "1", "--transparent", "--threads", str(a.threads)])
            with open(cycles_cpu, "w") as f:
                f.write("%.2f\n" % cpu)
        cyc_cpu = float("nan")
        if os.path.exists(cycles_cpu):
            with open(cycles_cpu) as f:
                cyc_cpu = float(f.read())
        ours = os.path.join(work, "reference.exr")
        r, our_cpu = self.run_ok([a.cloudrender, vdb, "--scene", scene_path, "--lighting", "reference", "--spp", str(a.spp),
                                  "--transparent", "-o", ours, "--threads", str(a.threads)])
        A = harness.downsample2(harness.read_image(ours))
        B = harness.downsample2(harness.read_image(cycles))
        c = harness.compare_luminance(A, B, 50)
        ratio, corr = c["ratio"], c["corr"]
        harness.side_by_side([A, B], os.path.join(work, "side_by_side.png"))
        row = (name, c["pixels"], c["ours"], c["theirs"], ratio, corr, a.spp, our_cpu, a.cycles_samples, cyc_cpu)
        self.rows.append(row)
        print("%-18s %5d px  reference %.4f  Cycles %.4f  ratio %.3f  corr %.3f  (%d spp %.1f s cpu; Cycles %d spp %.1f s cpu)"
              % row, flush=True)
        self.assertTrue(0.97 <= ratio <= 1.03, "%s: mean luminance ratio %.3f outside +-3 %%" % (name, ratio))
        self.assertGreaterEqual(corr, 0.95, "%s: per-pixel correlation %.3f" % (name, corr))

    def test_cases(self):
        only = set(harness.args.case or [])
        for name, source, kappa, overrides in CASES:
            if only and name not in only:
                continue
            with self.subTest(case=name):
                self.check_case(name, source, kappa, json.loads(json.dumps(overrides)))

    @classmethod
    def tearDownClass(cls):
        harness.write_table(os.path.join(harness.args.work, "reference_table.md"),
                            ["case", "pixels (2x2)", "reference mean L", "Cycles mean L", "ratio", "correlation", "spp", "cpu s",
                             "Cycles spp", "Cycles cpu s"],
                            cls.rows, "| %s | %d | %.4f | %.4f | %.3f | %.3f | %d | %.1f | %d | %.1f |")


def options(p):
    harness.light_options(p)
    p.add_argument("--spp", type=int, default=256)
    p.add_argument("--cycles-samples", type=int, default=512)
    p.add_argument("--volume-bounces", type=int, default=512)
    p.add_argument("--case", action="append", help="run only this case (repeatable)")


if __name__ == "__main__":
    harness.main(options, sys.argv[1:])
