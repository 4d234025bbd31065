"""cloudrender --lighting physical against Blender Cycles.

For each case (a baked cloud or field, a camera, a sun, a constant sky), both renderers
make a transparent linear EXR: Cycles at --res with --samples and the volume bounces the
add-on sets for the cloud, which converge (render_setup.volume_bounces_for; --volume-bounces
N overrides them), the Principled Volume with cloudrender's kappa, anisotropy
g(anisotropy_u) of eq. 3.14-3.15, albedo shading.albedo; cloudrender at twice the size, box-filtered 2x2 down to --res
(it shoots one ray per pixel, Cycles filters many). Inside the cloud (cloudrender's alpha
> 0.1) the Rec. 709 luminance of the two images must agree: mean within +-15 %, per-pixel
Pearson correlation >= 0.85. Writes a table (stdout and --work/light_table.md) and a
side-by-side PNG per case.

    test_light_physical.py --cloudbake B --cloudrender R --blender BL --python-dir python
                           --examples examples --work DIR [--samples 256] [--volume-bounces N]
"""
import json
import os
import subprocess
import sys
import unittest


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import harness  # noqa: E402

SKY = harness.SKY
g_of_u = harness.g_of_u


# name: template or scene, voxel size for the bake, scene overrides (camera, sun).
CASES = [
    ("congestus_front", "cumulus_congestus.json", 50,
     {"camera": {"position": [0, 1400, 9000], "look_at": [0, 1400, 0], "fov": 30},
      "sun": {"direction": [0.5, 0.8, 0.6], "strength": 4.0}}),
    ("congestus_backlit", "cumulus_congestus.json", 50,
     {"camera": {"position": [0, 1400, 9000], "look_at": [0, 1400, 0], "fov": 30},
      "sun": {"direction": [0.4, 0.5, -1.0], "strength": 4.0}}),
    ("field_humilis", "field_humilis.json", 40,
     {"camera": {"position": [0, 1600, 11000], "look_at": [0, 700, 0], "fov": 40},
      "sun": {"direction": [0.4, 1.0, 0.5], "strength": 4.0}}),
]


class PhysicalAgreesWithCycles(unittest.TestCase):
    rows = []

    @classmethod
    def setUpClass(cls):
        a = harness.args
        cls.blender = harness.need_program(a.blender, "blender")
        os.makedirs(a.work, exist_ok=True)

    def run_ok(self, cmd, **kw):
        r = subprocess.run(cmd, capture_output=True, text=True, **kw)
        self.assertEqual(r.returncode, 0, "%s failed: %s" % (" ".join(cmd), r.stderr[-2000:]))
        return r

    def check_case(self, name, source, voxel, overrides):
        a = harness.args
        work = os.path.join(a.work, name)
        os.makedirs(work, exist_ok=True)
        vdb = os.path.join(work, "cloud.vdb")
        src = os.path.join(a.examples, source)
        self.run_ok([a.cloudbake, src, "-o", vdb, "--voxel-size", str(voxel), "--quiet"])
        shading = {"model": "physical", "albedo": 0.99, "anisotropy_u": 0.75}
        scene = {"cloudbake": 1, "clouds": [{"template": src}], "background": {"color": SKY}, "shading": shading}
        scene.update(overrides)
        w, h = a.res
        scene["camera"]["resolution"] = [w, h]
        scene_path = os.path.join(work, "scene.json")
        with open(scene_path, "w") as f:
            json.dump(scene, f, indent=1)
        ours = os.path.join(work, "cloudrender.exr")
        cycles = os.path.join(work, "cycles.exr")
        self.run_ok([a.cloudrender, vdb, "--scene", scene_path, "--res", "%dx%d" % (2 * w, 2 * h), "--transparent",
                     "-o", ours, "--quiet", "--threads", str(a.threads)])
        r = self.run_ok([self.blender, "-b", "--factory-startup", "-P", os.path.join(a.python_dir, "blender_render.py"), "--",
                         vdb, cycles, "--scene", scene_path, "--res", "%dx%d" % (w, h), "--samples", str(a.samples)]
                        + (["--volume-bounces", str(a.volume_bounces)] if a.volume_bounces is not None else [])
                        + ["--anisotropy", "%.6f" % g_of_u(0.75), "--albedo", "0.99", "--transparent", "--threads", str(a.threads)])
        seconds = next((float(t.split(" in ")[1].split()[0]) for t in r.stdout.splitlines()
                        if t.startswith("blender_render: wrote")), float("nan"))
        A = harness.downsample2(harness.read_image(ours))
        B = harness.read_image(cycles)
        c = harness.compare_luminance(A, B, 200)
        ratio, corr = c["ratio"], c["corr"]
        harness.side_by_side([A, B], os.path.join(work, "side_by_side.png"))
        row = (name, c["pixels"], c["ours"], c["theirs"], ratio, corr, seconds)
        self.rows.append(row)
        print("%-18s %6d px  cloudrender %.4f  Cycles %.4f  ratio %.3f  corr %.3f  (Cycles %.1f s)" % row, flush=True)
        self.assertTrue(0.85 <= ratio <= 1.15, "%s: mean luminance ratio %.3f outside +-15 %%" % (name, ratio))
        self.assertGreaterEqual(corr, 0.85, "%s: per-pixel correlation %.3f" % (name, corr))

    def test_cases(self):
        for name, source, voxel, overrides in CASES:
            with self.subTest(case=name):
                self.check_case(name, source, voxel, json.loads(json.dumps(overrides)))

    @classmethod
    def tearDownClass(cls):
        harness.write_table(os.path.join(harness.args.work, "light_table.md"),
                            ["case", "pixels", "cloudrender mean L", "Cycles mean L", "ratio", "correlation", "Cycles s"],
                            cls.rows, "| %s | %d | %.4f | %.4f | %.3f | %.3f | %.1f |")


def options(p):
    harness.light_options(p)
    p.add_argument("--samples", type=int, default=256)
    p.add_argument("--volume-bounces", type=int, default=None, help="default: the add-on's, from the cloud")


if __name__ == "__main__":
    harness.main(options, sys.argv[1:])
