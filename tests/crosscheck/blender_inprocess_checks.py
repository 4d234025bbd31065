"""Inside Blender: the editor's bake in-process (the cloudbake module) and through the
executable (CLOUDBAKE_BLENDER_SUBPROCESS=1): the same file, the same errors, and a stopped
in-process bake leaves nothing.
    blender -b --factory-startup --python-exit-code 1 -P blender_inprocess_checks.py -- PYTHON_DIR CLOUDBAKE WORK
"""
import os
import subprocess
import sys
import unittest

import bpy

python_dir, cloudbake_exe, work = sys.argv[sys.argv.index("--") + 1:][:3]
sys.path.insert(0, python_dir)
os.environ["PATH"] = os.path.dirname(cloudbake_exe) + os.pathsep + os.environ.get("PATH", "")
os.environ.pop("CLOUDBAKE_BLENDER_SUBPROCESS", None)
import cloudbake_blender  # noqa: E402
from cloudbake_blender import editor  # noqa: E402
from cloudbake_blender.editor import inprocess  # noqa: E402

cloudbake_blender.register()


def template(name, ellipsoids):
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob, do_unlink=True)
    for c in list(bpy.data.collections):
        bpy.data.collections.remove(c)
    bpy.ops.cloudbake.template_new(name=name)
    for c, r in ellipsoids:
        bpy.ops.cloudbake.ellipsoid_add(center=c, radii=r)
    return bpy.context.scene.cloudbake_active_template


def read(path):
    with open(path, "rb") as f:
        return f.read()


class Routes(unittest.TestCase):
    def setUp(self):
        os.environ.pop("CLOUDBAKE_BLENDER_SUBPROCESS", None)

    def test_module_is_found_beside_the_executable(self):
        cb = inprocess.module()
        self.assertIsNotNone(cb, "the cloudbake module did not import in Blender")
        build = os.path.dirname(os.path.dirname(os.path.realpath(cloudbake_exe)))
        self.assertTrue(os.path.realpath(cb.__file__).startswith(build + os.sep), cb.__file__)
        os.environ["CLOUDBAKE_BLENDER_SUBPROCESS"] = "1"
        self.assertIsNone(inprocess.module())

    def test_both_routes_write_the_same_file(self):
        template("routes", [((0, 1000, 0), (600, 300, 450)), ((300, 1200, 100), (350, 250, 300))])
        a, b = os.path.join(work, "inprocess.vdb"), os.path.join(work, "subprocess.vdb")
        self.assertEqual(bpy.ops.cloudbake.bake(filepath=a, voxel_size=40.0), {"FINISHED"})
        os.environ["CLOUDBAKE_BLENDER_SUBPROCESS"] = "1"
        self.assertEqual(bpy.ops.cloudbake.bake(filepath=b, voxel_size=40.0), {"FINISHED"})
        self.assertGreater(len(read(a)), 1000)
        self.assertEqual(read(a), read(b))
        baked = [ob for ob in bpy.data.objects if ob.type == "VOLUME"]
        self.assertEqual(len(baked), 1)

    def test_both_routes_report_the_same_error(self):
        coll = template("bad", [((0, 1000, 0), (600, 300, 450))])
        bake = editor._Bake(coll, os.path.join(work, "bad.vdb"), 40.0)
        with open(bake.template) as f:
            text = f.read()
        with open(bake.template, "w") as f:
            f.write(text.replace('"voxel_size"', '"voxel_sise"', 1))
        ours = inprocess.run(bake)
        theirs = subprocess.run(bake.cmd, capture_output=True, universal_newlines=True, env=bake.env())
        bake.cleanup()
        self.assertIsNotNone(ours)
        self.assertEqual(ours.returncode, 2)
        self.assertEqual(ours.returncode, theirs.returncode)
        self.assertIn("did you mean", ours.stderr)
        self.assertEqual(ours.stderr, theirs.stderr)
        self.assertFalse(os.path.exists(os.path.join(work, "bad.vdb")))

    def test_stopped_bake_leaves_nothing(self):
        coll = template("big", [((0, 1000, 0), (2000, 1500, 2000))])
        out = os.path.join(work, "stopped.vdb")
        bake = editor._Bake(coll, out, 8.0)
        p = inprocess.popen(bake)
        seen = []
        for line in p.stderr:
            seen.append(line)
            if "progress" in line:
                break
        p.terminate()
        self.assertEqual(p.wait(60), 143)
        bake.cleanup()
        self.assertTrue(any("progress" in ln for ln in seen), seen)
        self.assertFalse(os.path.exists(out))
        self.assertEqual([f for f in os.listdir(work) if "stopped" in f], [])


if __name__ == "__main__":
    r = unittest.TextTestRunner(verbosity=2).run(unittest.defaultTestLoader.loadTestsFromTestCase(Routes))
    if not r.wasSuccessful():
        sys.exit(1)
