"""cloudrender --export-light in Blender's EEVEE: the exported light as emission
(importer.make_light_material) against cloudrender --lighting physical's own picture.

Per case a baked cloud, a camera, a sun and a constant sky at an extinction kappa: cloudrender
renders a transparent linear EXR at twice --res (box-filtered 2x2) and writes the light grids;
python/blender_render.py --engine eevee renders the exported file, whose light is emission
and whose sun and sky reach nothing. Inside the cloud (cloudrender's alpha > 0.1) the
Rec. 709 luminance must agree: mean within +-15 %, per-pixel Pearson correlation >= 0.85.

The cases are front-lit (the sun behind the camera's shoulder), thin (kappa 0.01) and thick
(kappa 0.05, where all the sunlight is in a skin a voxel or two deep: what a trilinear
lookup of the light grids reads there decides the picture). The add-on evaluates the sun's
phase function towards the eye, but the multiply scattered light is exported averaged over
directions (band 0), so a backlit view, whose glow is the forward peak of the multiply
scattered light too, agrees less closely (docs/blender.md gives the figures).

    test_light_export.py --cloudbake B --cloudrender R --blender BL --python-dir python
                         --examples examples --work DIR [-k NAME]
"""
import json
import os
import subprocess
import sys
import unittest


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import harness  # noqa: E402
from test_light_physical import CASES, SKY  # noqa: E402

_CONGESTUS = CASES[0]
_TOWER = ("towering_front", "cumulus_towering.json", 40,
          {"camera": {"position": [0, 2300, 10000], "look_at": [0, 2300, 0], "fov": 30},
           "sun": {"direction": [0.5, 0.8, 0.6], "strength": 4.0}})


class ExportedLightInEevee(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        a = harness.args
        cls.blender = harness.need_program(a.blender, "blender")
        os.makedirs(a.work, exist_ok=True)

    def run_ok(self, cmd, **kw):
        r = subprocess.run(cmd, capture_output=True, text=True, **kw)
        self.assertEqual(r.returncode, 0, "%s failed: %s" % (" ".join(cmd), r.stderr[-2000:] + r.stdout[-2000:]))
        return r

    def check_case(self, case, kappa):
        a = harness.args
        name, source, voxel, overrides = case
        work = os.path.join(a.work, "%s_k%g" % (name, kappa))
        os.makedirs(work, exist_ok=True)
        vdb = os.path.join(work, "cloud.vdb")
        light = os.path.join(work, "cloud_light.vdb")
        src = os.path.join(a.examples, source)
        self.run_ok([a.cloudbake, src, "-o", vdb, "--voxel-size", str(voxel), "--quiet"])
        scene = {"cloudbake": 1, "clouds": [{"template": src}], "background": {"color": SKY},
                 "shading": {"model": "physical", "albedo": 0.99, "anisotropy_u": 0.75, "kappa": kappa}}
        scene.update(json.loads(json.dumps(overrides)))
        w, h = a.res
        scene["camera"]["resolution"] = [w, h]
        scene_path = os.path.join(work, "scene.json")
        with open(scene_path, "w") as f:
            json.dump(scene, f, indent=1)
        ours = os.path.join(work, "cloudrender.exr")
        eevee = os.path.join(work, "eevee.exr")
        self.run_ok([a.cloudrender, vdb, "--scene", scene_path, "--lighting", "physical", "--res", "%dx%d" % (2 * w, 2 * h),
                     "--transparent", "-o", ours, "--export-light", light, "--quiet", "--threads", str(a.threads)])
        self.run_ok([self.blender, "-b", "--factory-startup", "-P", os.path.join(a.python_dir, "blender_render.py"), "--",
                     light, eevee, "--scene", scene_path, "--res", "%dx%d" % (w, h), "--engine", "eevee",
                     "--samples", "16", "--transparent", "--threads", str(a.threads)], timeout=600)
        A = harness.downsample2(harness.read_image(ours))
        B = harness.read_image(eevee)
        c = harness.compare_luminance(A, B, 200)
        ratio, corr = c["ratio"], c["corr"]
        harness.side_by_side([A, B], os.path.join(work, "side_by_side.png"))
        print("%s kappa %g: %d px  cloudrender %.4f  EEVEE %.4f  ratio %.3f  corr %.3f"
              % (name, kappa, c["pixels"], c["ours"], c["theirs"], ratio, corr), flush=True)
        self.assertTrue(0.85 <= ratio <= 1.15, "mean luminance ratio %.3f outside +-15 %%" % ratio)
        self.assertGreaterEqual(corr, 0.85, "per-pixel correlation %.3f" % corr)

    def test_congestus_thin(self):
        self.check_case(_CONGESTUS, 0.01)

    def test_congestus_thick(self):
        self.check_case(_CONGESTUS, 0.05)

    def test_towering_thick(self):
        self.check_case(_TOWER, 0.05)


def options(p):
    harness.light_options(p)


if __name__ == "__main__":
    harness.main(options, sys.argv[1:])
