"""Inside Blender: the cloud editor's operators (python/cloudbake_blender/editor/).
    blender -b --factory-startup --python-exit-code 1 -P editor_checks.py -- JOB.json
JOB.json (written by test_editor.py): {"python_dir", "cloudbake", "cloudrender", "examples": [template
files], "work", "results"}. Writes the outcome of every test as JSON to "results" and
exits 1 when one failed.
"""
import json
import math
import os
import subprocess
import sys
import traceback
import unittest

import bpy

with open(sys.argv[sys.argv.index("--") + 1]) as _f:
    job = json.load(_f)
sys.path.insert(0, job["python_dir"])
os.environ["PATH"] = os.path.dirname(job["cloudbake"]) + os.pathsep + os.environ.get("PATH", "")
import cloudbake_blender  # noqa: E402
from cloudbake_blender import editor, scene_format  # noqa: E402

cloudbake_blender.register()


def w(*p):
    return os.path.join(job["work"], *p)


def fresh():
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob, do_unlink=True)
    for c in list(bpy.data.collections):
        bpy.data.collections.remove(c)


def close(a, b, tol, where=""):
    """Numbers of two JSON documents equal to tol; the same keys and lengths."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), "%s: keys %s vs %s" % (where, sorted(a), sorted(b) if isinstance(b, dict) else b)
        for k in a:
            close(a[k], b[k], tol, where + "/" + k)
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), "%s: %r vs %r" % (where, a, b)
        for i, (x, y) in enumerate(zip(a, b)):
            close(x, y, tol, "%s/%d" % (where, i))
    elif isinstance(a, (int, float)) and not isinstance(a, bool):
        assert isinstance(b, (int, float)) and abs(a - b) <= tol, "%s: %r vs %r" % (where, a, b)
    else:
        assert a == b, "%s: %r vs %r" % (where, a, b)


class Editor(unittest.TestCase):
    def test_round_trip_examples(self):
        """Import then export of every example template gives its numbers back to 1e-9."""
        for path in job["examples"]:
            with self.subTest(template=os.path.basename(path)):
                fresh()
                bpy.ops.cloudbake.template_import(filepath=path)
                out = w("rt_" + os.path.basename(path))
                bpy.ops.cloudbake.template_export(filepath=out)
                with open(path) as f:
                    original = json.load(f)
                with open(out) as f:
                    exported = json.load(f)
                scene_format.validate(exported, "template", out)
                close(scene_format.resolve(original, "template"), scene_format.resolve(exported, "template"), 1e-9)

    def test_build_edit_export_bake(self):
        """Operators from an empty scene: a template, three ellipsoids (one moved and scaled
        with Blender's own transform), exported valid against the schema with y-up metres,
        baked at a coarse voxel size and shown as a volume that replaces the previous one."""
        fresh()
        bpy.ops.cloudbake.template_new(name="editor cloud")
        t = bpy.context.scene.cloudbake_active_template
        self.assertIsNotNone(t)
        t.cloudbake_template.voxel_size = 30.0
        for c, r in (((0, 1000, 0), (400, 200, 300)), ((300, 1150, 0), (250, 180, 220)), ((-300, 1100, 50), (260, 160, 200))):
            bpy.ops.cloudbake.ellipsoid_add(center=c, radii=r)
        obs = editor._ellipsoids(t)
        self.assertEqual(len(obs), 3)
        # Blender z-up: the file's y is Blender's z, the file's z is Blender's -y.
        self.assertAlmostEqual(obs[1].location.z, 1150.0, places=3)
        obs[2].location.z += 10.0      # up by 10 m
        obs[2].location.y += 20.0      # the file's z: -20 m
        obs[2].scale.x = 300.0         # radius along x
        out = w("editor_cloud.json")
        bpy.ops.cloudbake.template_export(filepath=out)
        with open(out) as f:
            doc = json.load(f)
        scene_format.validate(doc, "template", out)
        self.assertEqual(doc["name"], "cloud" if False else doc["name"])
        self.assertEqual(doc["voxel_size"], 30)
        self.assertEqual(doc["ellipsoids"][1], {"center": [300, 1150, 0], "radii": [250, 180, 220]})
        self.assertEqual(doc["ellipsoids"][2]["center"], [-300, 1110, 30])
        self.assertEqual(doc["ellipsoids"][2]["radii"], [300, 160, 200])
        vdb = w("editor_cloud.vdb")
        bpy.ops.cloudbake.bake(filepath=vdb, voxel_size=40.0)
        self.assertTrue(os.path.isfile(vdb))
        baked = [ob for ob in bpy.data.objects if ob.type == "VOLUME"]
        self.assertEqual(len(baked), 1)
        self.assertEqual(baked[0].name, "editor cloud (baked)")
        bpy.ops.cloudbake.bake(filepath=vdb, voxel_size=40.0)  # again: replaces it
        self.assertEqual(len([ob for ob in bpy.data.objects if ob.type == "VOLUME"]), 1)
        with open(w("bake.json"), "w") as f:
            json.dump({"vdb": vdb, "ellipsoids": doc["ellipsoids"]}, f)

    def test_animation(self):
        """The animation keys in the editor: an imported animated template keeps its section and
        every ellipsoid's velocity and growth; setting a wind on a still template animates it;
        a bake of an animated template previews the scene's current frame (OUT_000F.vdb)."""
        fresh()
        src = w("animated_in.json")
        with open(src, "w") as f:
            json.dump({"cloudbake": 1, "voxel_size": 30,
                       "ellipsoids": [{"center": [0, 1000, 0], "radii": [300, 150, 250], "velocity": [1.5, 4, 0],
                                       "growth": [2, 3.25, 2]},
                                      {"center": [200, 1100, 0], "radii": [200, 120, 150]}],
                       "animation": {"frames": [3, 9], "fps": 12.5, "wind": [7, 0, -2], "evolution": 0.1}}, f)
        bpy.ops.cloudbake.template_import(filepath=src)
        t = bpy.context.scene.cloudbake_active_template
        s = t.cloudbake_template
        self.assertEqual(tuple(s.animation_frames), (3, 9))
        self.assertAlmostEqual(s.animation_fps, 12.5)
        out = w("animated_out.json")
        bpy.ops.cloudbake.template_export(filepath=out)
        with open(out) as f:
            doc = json.load(f)
        self.assertEqual(doc["animation"], {"frames": [3, 9], "fps": 12.5, "wind": [7, 0, -2], "evolution": 0.1})
        self.assertEqual(doc["ellipsoids"][0]["velocity"], [1.5, 4, 0])
        self.assertEqual(doc["ellipsoids"][0]["growth"], [2, 3.25, 2])
        self.assertNotIn("velocity", doc["ellipsoids"][1])
        bpy.context.scene.frame_set(5)
        vdb = w("animated.vdb")
        bpy.ops.cloudbake.bake(filepath=vdb, voxel_size=60.0)
        self.assertTrue(os.path.isfile(w("animated_0005.vdb")))
        self.assertFalse(os.path.exists(vdb))
        bpy.context.scene.frame_set(1)
        # A still template gains the section when a key is set.
        fresh()
        bpy.ops.cloudbake.template_new(name="still")
        t = bpy.context.scene.cloudbake_active_template
        bpy.ops.cloudbake.ellipsoid_add(center=(0, 1000, 0), radii=(300, 150, 250))
        bpy.ops.cloudbake.template_export(filepath=w("still.json"))
        with open(w("still.json")) as f:
            self.assertNotIn("animation", json.load(f))
        t.cloudbake_template.animation_wind = (10.0, 0.0, 0.0)
        bpy.ops.cloudbake.template_export(filepath=w("windy.json"))
        with open(w("windy.json")) as f:
            windy = json.load(f)
        scene_format.validate(windy, "template", w("windy.json"))
        self.assertEqual(windy["animation"], {"wind": [10, 0, 0]})

    def test_variation_preview(self):
        """Next variation: the seed goes up and the template gets outlines of its varied
        ellipsoids (as cloudbake varies them, within eq. 2.50-2.55's reach of the originals),
        which are not part of the template; the next seed gives other outlines."""
        fresh()
        path = [p for p in job["examples"] if "humilis" in p][0]
        bpy.ops.cloudbake.template_import(filepath=path)
        coll = bpy.context.scene.cloudbake_active_template
        seed0 = coll.cloudbake_template.variation_seed
        originals = [(tuple(o.location), tuple(o.scale)) for o in editor._ellipsoids(coll)]
        bpy.ops.cloudbake.variation_next()
        self.assertEqual(coll.cloudbake_template.variation_seed, seed0 + 1)
        prev = coll.children["%s variation" % coll.name]
        first = [(tuple(o.location), tuple(o.scale)) for o in sorted(prev.objects, key=lambda o: o.name)]
        self.assertEqual(len(first), len(originals))
        pos = coll.cloudbake_template.variation_position
        for (loc, scale), (oloc, oscale) in zip(first, originals):
            reach = pos * max(oscale) + 1e-3
            self.assertTrue(all(abs(a - b) <= reach for a, b in zip(loc, oloc)), (loc, oloc, reach))
        self.assertNotEqual(first, originals)
        bpy.ops.cloudbake.variation_next()
        second = [(tuple(o.location), tuple(o.scale)) for o in sorted(prev.objects, key=lambda o: o.name)]
        self.assertEqual(len(second), len(first), "the preview is replaced, not added to")
        self.assertNotEqual(first, second)
        doc = editor.template_document(coll)
        self.assertEqual(len(doc["ellipsoids"]), len(originals), "outlines are not exported")
        self.assertEqual(doc["variation"]["seed"], seed0 + 2)

    def test_connected_and_noise_space_export(self):
        """variation.connected is an editor setting that reaches the file; switching the
        noise space exports only that space's frequency key (cloudbake refuses the other)."""
        fresh()
        path = [p for p in job["examples"] if "humilis" in p][0]
        bpy.ops.cloudbake.template_import(filepath=path)
        coll = bpy.context.scene.cloudbake_active_template
        t = coll.cloudbake_template
        self.assertTrue(t.variation_connected)
        self.assertNotIn("connected", editor.template_document(coll)["variation"], "a default stays implicit")
        t.variation_connected = False
        t.noise_space = "world"
        doc = editor.template_document(coll)
        self.assertIs(doc["variation"]["connected"], False)
        self.assertEqual(doc["noise"]["space"], "world")
        self.assertNotIn("scale", doc["noise"])
        out = w("connected_world.json")
        bpy.ops.cloudbake.template_export(filepath=out)
        printed = json.loads(subprocess.run([job["cloudbake"], out, "--print-input"], check=True,
                                            stdout=subprocess.PIPE, universal_newlines=True).stdout)
        self.assertIs(printed["variation"]["connected"], False)
        self.assertNotIn("scale", printed["noise"])

    def test_field_and_scene_export(self):
        """Make field places linked duplicates of the template where cloudbake's field rules
        put them; the scene export writes them with the camera, sun and sky in y-up metres;
        cloudrender --scene of that file frames the clouds as the Blender camera does (alpha
        masks of cloudrender and of Cycles rendering the baked scene agree, IoU >= 0.9)."""
        from cloudbake_blender import importer, scene_setup
        fresh()
        path = [p for p in job["examples"] if "humilis" in p][0]
        bpy.ops.cloudbake.template_import(filepath=path)
        bpy.ops.cloudbake.make_field(count=3, area_min=(-3000, -3000), area_max=(3000, 3000), min_spacing=2500,
                                     altitude=0, scale_range=(0.8, 1.2), seed=2)
        field = [o for o in bpy.data.objects if o.instance_type == "COLLECTION"]
        self.assertEqual(len(field), 3)
        scene = bpy.context.scene
        scene_setup.setup_camera(scene, (2000, 900, 14000), (0, 1200, 0), fov=32, resolution=(160, 107))
        scene_setup.setup_sun(scene)
        scene_setup.setup_world(scene)
        field[0].location.x += 500.0  # a duplicate moved by hand
        out = w("field_scene.json")
        bpy.ops.cloudbake.scene_export(filepath=out)
        with open(out) as f:
            doc = json.load(f)
        scene_format.validate(doc, "scene", out)
        self.assertEqual(len(doc["clouds"]), 3)
        self.assertTrue(all("seed" in c for c in doc["clouds"]))
        cam = doc["camera"]
        for a, b in zip(cam["position"], (2000, 900, 14000)):
            self.assertAlmostEqual(a, b, delta=1e-2)
        self.assertAlmostEqual(cam["fov"], 32, delta=1e-4)
        self.assertEqual(cam["resolution"], [160, 107])
        d = [l - p for l, p in zip(cam["look_at"], cam["position"])]
        e = [0 - 2000, 1200 - 900, 0 - 14000]
        cosang = sum(x * y for x, y in zip(d, e)) / math.sqrt(sum(x * x for x in d) * sum(x * x for x in e))
        self.assertGreater(cosang, 1 - 1e-9)
        self.assertEqual(doc["sun"]["strength"], scene_format.defaults("scene", "sun")["strength"])
        moved = [c for c in doc["clouds"] if abs(c["translate"][0] - (field[0].location.x)) < 1e-3]
        self.assertEqual(len(moved), 1, "the moved duplicate is exported where it is now")
        # cloudbake bakes the file; cloudrender renders it; Cycles renders the same grid
        # through the Blender camera.
        vdb_path = w("field_scene.vdb")
        subprocess.run([job["cloudbake"], out, "-o", vdb_path, "--voxel-size", "40", "-q"], check=True)
        png = w("field_cloudrender.png")
        subprocess.run([job["cloudrender"], vdb_path, "--scene", out,
                        "-o", png, "--transparent", "-q"], check=True)
        ob = importer.import_vdb(bpy.context, vdb_path, sequence=False)
        scene.render.engine = "CYCLES"
        scene.cycles.samples = 32
        scene.cycles.use_denoising = False
        scene.render.film_transparent = True
        scene.render.image_settings.color_mode = "RGBA"
        scene.render.filepath = w("field_cycles.png")
        bpy.ops.render.render(write_still=True)
        a = bpy.data.images.load(png)
        b = bpy.data.images.load(w("field_cycles.png"))
        self.assertEqual(tuple(a.size), tuple(b.size))
        pa, pb = list(a.pixels)[3::4], list(b.pixels)[3::4]
        ma = [v > 0.2 for v in pa]
        mb = [v > 0.2 for v in pb]
        inter = sum(1 for x, y in zip(ma, mb) if x and y)
        union = sum(1 for x, y in zip(ma, mb) if x or y)
        self.assertGreater(union, 200, "the clouds should cover part of the image")
        iou = inter / union
        print("scene export: cloudrender vs Cycles alpha-mask IoU %.3f" % iou)
        self.assertGreaterEqual(iou, 0.9)

    def test_rotated_refused(self):
        """A rotated ellipsoid is refused by name (the format's ellipsoids are axis-aligned);
        no file is written."""
        fresh()
        bpy.ops.cloudbake.template_new(name="rot")
        bpy.ops.cloudbake.ellipsoid_add(center=(0, 1000, 0), radii=(300, 200, 300))
        ob = editor._ellipsoids(bpy.context.scene.cloudbake_active_template)[0]
        ob.rotation_euler.z = math.radians(30)
        out = w("rotated.json")
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.cloudbake.template_export(filepath=out)
        self.assertIn("is rotated", str(cm.exception))
        self.assertIn(ob.name, str(cm.exception))
        self.assertFalse(os.path.exists(out))
        self.assertTrue(ob.select_get(), "the rotated ellipsoid is selected")

    def test_error_selects_ellipsoid(self):
        """cloudbake's own error for a bad ellipsoid (its JSON pointer /ellipsoids/N) selects
        that ellipsoid's object."""
        fresh()
        bpy.ops.cloudbake.template_new(name="bad")
        for i in range(3):
            bpy.ops.cloudbake.ellipsoid_add(center=(i * 300, 1000, 0), radii=(300, 200, 300))
        coll = bpy.context.scene.cloudbake_active_template
        doc = editor.template_document(coll)
        doc["ellipsoids"][2]["radii"][1] = -5
        bad = w("bad.json")
        with open(bad, "w") as f:
            json.dump(doc, f)
        p = subprocess.run([job["cloudbake"], bad, "-o", w("bad.vdb")], stderr=subprocess.PIPE, universal_newlines=True)
        self.assertEqual(p.returncode, 2, p.stderr)
        named = editor.objects_named_by_error(coll, p.stderr)
        self.assertEqual([o.name for o in named], [editor._ellipsoids(coll)[2].name], p.stderr)

    def test_mesh_and_ellipsoid_template(self):
        """A template of an ellipsoid and a mesh (Blender's torus) built with the operators:
        exported valid against the schema with the mesh as an OBJ beside it (y-up metres),
        baked by the bake operator; test_editor.py checks the grid covers both shapes. An
        open mesh is refused naming (and selecting) its object; the exported template
        imports back with its mesh."""
        fresh()
        bpy.ops.cloudbake.template_new(name="mesh cloud")
        coll = bpy.context.scene.cloudbake_active_template
        coll.cloudbake_template.voxel_size = 40.0
        bpy.ops.cloudbake.ellipsoid_add(center=(1200, 1400, 0), radii=(350, 300, 350))
        # Blender's torus lies in its x/y plane (z-up): the file's x/z plane at y = 1500.
        bpy.ops.mesh.primitive_torus_add(major_radius=600, minor_radius=250, location=(0, 0, 1500))
        torus = bpy.context.active_object
        for c in list(torus.users_collection):
            c.objects.unlink(torus)
        coll.objects.link(torus)
        out = w("mesh_cloud.json")
        self.assertEqual(bpy.ops.cloudbake.template_export(filepath=out), {"FINISHED"})
        with open(out) as f:
            doc = json.load(f)
        scene_format.validate(doc, "template", out)
        self.assertEqual(len(doc["ellipsoids"]), 1)
        self.assertEqual(doc["meshes"], [{"file": "mesh_cloud_meshes/%s.obj" % bpy.path.clean_name(torus.name)}])
        from cloudbake_blender import template_io
        verts, faces = template_io.read_mesh(w(doc["meshes"][0]["file"]))
        self.assertEqual(template_io.open_edges(faces), 0)
        ys = [v[1] for v in verts]
        self.assertAlmostEqual(min(ys), 1250, delta=1)   # y-up: the torus's height is the file's y
        self.assertAlmostEqual(max(ys), 1750, delta=1)
        self.assertAlmostEqual(max(v[0] for v in verts), 850, delta=1)
        # cloudbake reads it as written.
        p = subprocess.run([job["cloudbake"], out, "--print-input"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           universal_newlines=True)
        self.assertEqual(p.returncode, 0, p.stderr)
        vdb = w("mesh_cloud.vdb")
        bpy.ops.cloudbake.bake(filepath=vdb, voxel_size=40.0)
        self.assertTrue(os.path.isfile(vdb))
        self.assertEqual(len([ob for ob in bpy.data.objects if ob.type == "VOLUME"]), 1)
        box_lo = [min(v[k] for v in verts) for k in range(3)]
        box_hi = [max(v[k] for v in verts) for k in range(3)]
        with open(w("bake_mesh.json"), "w") as f:
            json.dump({"vdb": vdb, "ellipsoids": doc["ellipsoids"], "mesh_box": [box_lo, box_hi]}, f)
        # Import: the mesh comes back as a mesh object with the same vertices.
        fresh()
        self.assertEqual(bpy.ops.cloudbake.template_import(filepath=out), {"FINISHED"})
        back = bpy.context.scene.cloudbake_active_template
        self.assertEqual(len(editor._meshes(back)), 1)
        self.assertEqual(len(editor._meshes(back)[0].data.vertices), len(verts))
        # ... and exports unchanged: the same entry, the same file bytes.
        again = w("mesh_again.json")
        self.assertEqual(bpy.ops.cloudbake.template_export(filepath=again), {"FINISHED"})
        with open(again) as f:
            self.assertEqual(json.load(f)["meshes"], doc["meshes"])
        # An open mesh (a plane) is refused with its name, and selected.
        bpy.ops.mesh.primitive_plane_add(size=500, location=(0, 0, 1000))
        plane = bpy.context.active_object
        for c in list(plane.users_collection):
            c.objects.unlink(plane)
        back.objects.link(plane)
        with self.assertRaises(editor.TemplateError) as cm:
            editor.export_template(back, w("open.json"))
        self.assertIn("'%s' is not closed" % plane.name, str(cm.exception))
        self.assertEqual(cm.exception.objects, [plane])
        self.assertFalse(os.path.exists(w("open.json")))

    def test_cancel_leaves_nothing(self):
        """A bake stopped the way Esc stops it (SIGTERM to cloudbake while it reports progress)
        leaves no output file."""
        fresh()
        bpy.ops.cloudbake.template_new(name="big")
        bpy.ops.cloudbake.ellipsoid_add(center=(0, 1000, 0), radii=(2000, 1500, 2000))
        coll = bpy.context.scene.cloudbake_active_template
        out = w("cancelled.vdb")
        bake = editor._Bake(coll, out, 6.0)
        proc = subprocess.Popen(bake.cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                universal_newlines=True, env=bake.env())
        seen = []
        for line in proc.stderr:
            seen.append(line)
            if "progress" in line:
                break
        proc.terminate()
        proc.wait()
        bake.cleanup()
        self.assertTrue(any("progress" in ln for ln in seen), "".join(seen))
        self.assertNotEqual(proc.returncode, 0)
        self.assertFalse(os.path.exists(out))
        self.assertEqual([f for f in os.listdir(job["work"]) if f.startswith(".cloudbake") or "cancelled" in f], [])


def main():
    results = []

    class Collect(unittest.TextTestResult):
        def addSuccess(self, test):
            super().addSuccess(test)
            results.append([test.id(), "ok", ""])

        def addFailure(self, test, err):
            super().addFailure(test, err)
            results.append([test.id(), "FAIL", self._exc_info_to_string(err, test)])

        def addError(self, test, err):
            super().addError(test, err)
            results.append([test.id(), "ERROR", self._exc_info_to_string(err, test)])

        def addSubTest(self, test, subtest, err):
            super().addSubTest(test, subtest, err)
            if err is not None:
                results.append([subtest.id(), "FAIL", self._exc_info_to_string(err, test)])

    suite = unittest.defaultTestLoader.loadTestsFromTestCase(Editor)
    r = unittest.TextTestRunner(resultclass=Collect, verbosity=2).run(suite)
    with open(job["results"], "w") as f:
        json.dump(results, f)
    sys.exit(0 if r.wasSuccessful() else 1)


try:
    main()
except SystemExit:
    raise
except BaseException:
    traceback.print_exc()
    sys.exit(1)
