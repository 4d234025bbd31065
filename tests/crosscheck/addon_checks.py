"""Inside Blender: unittest TestCases of the cloudbake add-on; the outcome of every test
and subtest is written as a JSON list for test_addon.py, which reports each one.

    blender -b --factory-startup --python-exit-code 1 -P addon_checks.py -- JOB.json

JOB.json (written by test_addon.py): {"python_dir", "sequence_first" (cloud_0001.vdb of
a 3-file --variations bake), "foreign" (a pyopenvdb grid without cloudbake metadata),
"foreign_translation", "foreign_voxel", "foreign_index_min", "foreign_index_max",
"not_vdb", "scene", "scene_camera", "scene_sun", "scene_background", "bad_scene"
(camera without position), "bad_fov_scene", "framed_scene" (a camera with only a fov),
"framed_expected" ({position, look_at} by cloudrender's frameCamera rule, y-up),
"thin_box", "thick_box" (20^3 voxels of density 1 at 2 m, of density 2 at 20 m), "results"}.
"""
import json
import math
import os
import sys
import types
import unittest

import bpy
from mathutils import Vector

with open(sys.argv[sys.argv.index("--") + 1]) as _f:
    spec = json.load(_f)
sys.path.insert(0, spec["python_dir"])
import cloudbake_blender  # noqa: E402

cloudbake_blender.register()


def active():
    return bpy.context.view_layer.objects.active


def clear():
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob, do_unlink=True)
    for mat in list(bpy.data.materials):
        bpy.data.materials.remove(mat)
    bpy.context.scene.render.use_motion_blur = False  # an animated import turns it on


def principled(ob):
    return next((n for n in ob.data.materials[0].node_tree.nodes
                 if n.type == "PRINCIPLED_VOLUME"), None)


class Case(unittest.TestCase):
    def assertClose(self, a, b, tol, msg=None):
        a, b = list(a), list(b)
        self.assertEqual(len(a), len(b), msg)
        self.assertTrue(all(abs(x - y) <= tol for x, y in zip(a, b)),
                        msg or "%s != %s (tolerance %g)" % (a, b, tol))


class Registration(Case):
    def test_menu(self):
        """File > Import has the cloudbake entries."""
        funcs = [f.__name__ for f in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()]
        self.assertIn("_menu_import", funcs)

    def test_operator_class_names(self):
        """Operator classes are named after their bl_idname (import_scene.x ->
        IMPORT_SCENE_OT_x), with the bl_idnames scripts use."""
        idnames = sorted(c.bl_idname for c in cloudbake_blender._classes)
        self.assertEqual(idnames, ["import_scene.cloudbake_scene",
                                   "import_scene.cloudbake_vdb"])
        for c in cloudbake_blender._classes:
            with self.subTest(c.bl_idname):
                area, _, name = c.bl_idname.partition(".")
                self.assertEqual(c.__name__, "%s_OT_%s" % (area.upper(), name))
                self.assertTrue(hasattr(getattr(bpy.ops, area), name))

    def test_live_settings_registered(self):
        """Object.cloudbake is a PropertyGroup with kappa and density_scale."""
        ob = bpy.data.objects.new("probe", None)
        try:
            self.assertIsInstance(ob.cloudbake, bpy.types.PropertyGroup)
            self.assertTrue(hasattr(ob.cloudbake, "kappa"))
            self.assertTrue(hasattr(ob.cloudbake, "density_scale"))
        finally:
            bpy.data.objects.remove(ob)

    def test_panel(self):
        """A panel in the volume's Properties (data tab), shown for volumes only."""
        panel = getattr(bpy.types, "DATA_PT_cloudbake", None)
        self.assertIsNotNone(panel)
        self.assertEqual((panel.bl_space_type, panel.bl_context), ("PROPERTIES", "data"))
        clear()
        bpy.ops.import_scene.cloudbake_vdb(filepath=spec["sequence_first"], sequence=False)
        mesh = bpy.data.objects.new("mesh probe", bpy.data.meshes.new("mesh probe"))
        try:
            self.assertTrue(panel.poll(types.SimpleNamespace(object=active())))
            self.assertFalse(panel.poll(types.SimpleNamespace(object=mesh)))
        finally:
            bpy.data.objects.remove(mesh)


class SequenceImport(Case):
    """A baked --variations sequence, imported with kappa 0.02 /m and scale 0.001 (km)."""

    @classmethod
    def setUpClass(cls):
        clear()
        cls.result = bpy.ops.import_scene.cloudbake_vdb(
            filepath=spec["sequence_first"], kappa=0.02, scale=0.001)
        cls.ob = active()
        cls.grids_after_import = [g.name for g in cls.ob.data.grids]

    def test_finished(self):
        self.assertEqual(self.result, {"FINISHED"})

    def test_sequence(self):
        """is_sequence with 3 frames; frame f reads cloud_000f.vdb."""
        vol = self.ob.data
        self.assertTrue(vol.is_sequence)
        self.assertEqual(vol.frame_duration, 3)
        frames = []
        for f in (1, 2, 3):
            bpy.context.scene.frame_set(f)
            ev = self.ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
            frames.append(os.path.basename(ev.data.grids.frame_filepath))
        bpy.context.scene.frame_set(1)
        self.assertEqual(frames, ["cloud_0001.vdb", "cloud_0002.vdb", "cloud_0003.vdb"])

    def test_upright(self):
        """A cloudbake grid is rotated +90 deg about X."""
        self.assertClose(self.ob.rotation_euler, (math.pi / 2, 0, 0), 1e-6)

    def test_scale(self):
        self.assertClose(self.ob.scale, (0.001,) * 3, 1e-9)

    def test_material(self):
        """Principled Volume reading density, white, multiplier kappa / scale = 20."""
        pv = principled(self.ob)
        self.assertIsNotNone(pv)
        self.assertAlmostEqual(pv.inputs["Density"].default_value, 20.0, delta=1e-4)
        self.assertEqual(pv.inputs["Density Attribute"].default_value, "density")
        self.assertClose(pv.inputs["Color"].default_value, (1, 1, 1, 1), 1e-6)

    def test_live_settings_from_import(self):
        self.assertAlmostEqual(self.ob.cloudbake.kappa, 0.02, delta=1e-9)
        self.assertEqual(self.ob.cloudbake.density_scale, 1.0)

    def test_render_settings(self):
        vol = self.ob.data
        self.assertEqual((vol.render.precision, vol.render.space), ("FULL", "WORLD"))

    def test_density_grid(self):
        """Blender sees a density grid (original after import, evaluated volume)."""
        ev = self.ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
        self.assertIn("density", self.grids_after_import)
        self.assertIn("density", [g.name for g in ev.data.grids])

    def test_half_voxel_shift(self):
        """location = scale * R_x(90) (-v/2, -v/2, -v/2) = (-v/2, +v/2, -v/2) * scale."""
        v = self.ob["cloudbake_voxel_size"] * 0.001
        self.assertClose(self.ob.location, (-0.5 * v, 0.5 * v, -0.5 * v), 1e-6 * v)

    def test_metadata_reader(self):
        # cloudrender --info (found in the build tree beside the add-on's cloudbake).
        self.assertEqual(self.ob.get("cloudbake_metadata_reader"), "cloudrender")

    def test_no_velocity(self):
        """Still grids (variations) have no velocity: none set, motion blur left off."""
        self.assertFalse(self.ob["cloudbake_velocity"])
        self.assertEqual(self.ob.data.velocity_grid, "")
        self.assertFalse(bpy.context.scene.render.use_motion_blur)


class AnimationImport(Case):
    """Frames 5-8 of an animation baked with --frames 5-8 at 12.5 fps: an animated volume
    whose scene frame f reads cloud_000f.vdb, played at the sequence's rate."""

    @classmethod
    def setUpClass(cls):
        clear()
        cls.result = bpy.ops.import_scene.cloudbake_vdb(filepath=spec["animation_first"])
        cls.ob = active()

    def test_finished(self):
        self.assertEqual(self.result, {"FINISHED"})

    def test_frames(self):
        vol = self.ob.data
        self.assertTrue(vol.is_sequence)
        self.assertEqual((vol.frame_start, vol.frame_duration), (5, 4))
        scene = bpy.context.scene
        self.assertEqual((scene.frame_start, scene.frame_end), (5, 8))
        frames = []
        for f in (5, 6, 7, 8):
            scene.frame_set(f)
            ev = self.ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
            frames.append(os.path.basename(ev.data.grids.frame_filepath))
        self.assertEqual(frames, ["cloud_0005.vdb", "cloud_0006.vdb", "cloud_0007.vdb", "cloud_0008.vdb"])

    def test_rate(self):
        r = bpy.context.scene.render
        self.assertAlmostEqual(r.fps / r.fps_base, 12.5, places=5)
        self.assertAlmostEqual(self.ob["cloudbake_fps"], 12.5)

    def test_velocity(self):
        """The animated bake's velocity grid drives Cycles' motion blur: m/s, scale 1 (the
        object's rotation and scale carry the vectors as they carry the density)."""
        vol = self.ob.data
        self.assertTrue(self.ob["cloudbake_velocity"])
        self.assertEqual(vol.velocity_grid, "velocity")
        self.assertEqual(vol.velocity_unit, "SECOND")
        self.assertAlmostEqual(vol.velocity_scale, 1.0)
        self.assertTrue(bpy.context.scene.render.use_motion_blur)
        ev = self.ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
        self.assertIn("velocity", [g.name for g in ev.data.grids])


class OtherImports(Case):
    def test_no_sequence(self):
        clear()
        bpy.ops.import_scene.cloudbake_vdb(filepath=spec["sequence_first"], sequence=False)
        self.assertFalse(active().data.is_sequence)

    def test_lone_frame_rate(self):
        """One animated frame imported alone (as blender_render.py imports): the scene still
        plays at the bake's 12.5 fps, the rate Cycles turns the velocity's m/s into a smear
        with (it kept Blender's 24 fps before, a blur 24/12.5 times too short)."""
        clear()
        r = bpy.context.scene.render
        r.fps, r.fps_base = 24, 1.0
        bpy.ops.import_scene.cloudbake_vdb(filepath=spec["animation_first"], sequence=False)
        self.assertFalse(active().data.is_sequence)
        self.assertEqual(active().data.velocity_grid, "velocity")
        self.assertTrue(r.use_motion_blur)
        self.assertAlmostEqual(r.fps / r.fps_base, 12.5, places=5)

    def test_pyopenvdb_reader(self):
        """Without cloudrender, pyopenvdb's metadata gives the same (upright) import."""
        clear()
        os.environ["CLOUDBAKE_CLOUDRENDER"] = "/nonexistent/cloudrender"  # not found: pyopenvdb
        try:
            bpy.ops.import_scene.cloudbake_vdb(filepath=spec["sequence_first"],
                                               sequence=False)
        finally:
            del os.environ["CLOUDBAKE_CLOUDRENDER"]
        ob = active()
        self.assertEqual(ob.get("cloudbake_metadata_reader"), "pyopenvdb")
        self.assertTrue(ob.get("cloudbake_version"))
        self.assertClose(ob.rotation_euler, (math.pi / 2, 0, 0), 1e-6)

    def test_foreign_grid(self):
        """No cloudbake metadata: no rotation, no shift; the world box is the grid's leaf
        box through its own transform."""
        clear()
        bpy.ops.import_scene.cloudbake_vdb(filepath=spec["foreign"])
        ob = active()
        bpy.context.view_layer.update()
        self.assertClose(ob.rotation_euler, (0, 0, 0), 1e-9)
        self.assertClose(ob.location, (0, 0, 0), 1e-9)
        corners = [ob.matrix_world @ Vector(c) for c in ob.bound_box]
        t, v = spec["foreign_translation"], spec["foreign_voxel"]
        lo = [t[i] + v * (math.floor(spec["foreign_index_min"][i] / 8) * 8) for i in range(3)]
        hi = [t[i] + v * (math.floor(spec["foreign_index_max"][i] / 8) * 8 + 7)
              for i in range(3)]
        self.assertClose([min(c[i] for c in corners) for i in range(3)], lo, 1e-4 * v)
        self.assertClose([max(c[i] for c in corners) for i in range(3)], hi, 1e-4 * v)

    def test_text_file_refused(self):
        """A text file named .vdb is refused with its name; nothing is imported."""
        clear()
        with self.assertRaises(RuntimeError) as cm:
            bpy.ops.import_scene.cloudbake_vdb(filepath=spec["not_vdb"])
        self.assertIn(spec["not_vdb"], str(cm.exception))
        self.assertEqual([o.name for o in bpy.data.objects], [])


class LiveProperties(Case):
    """ob.cloudbake.kappa / .density_scale rewrite the material's Density."""

    def imported(self, scale):
        clear()
        bpy.ops.import_scene.cloudbake_vdb(filepath=spec["sequence_first"], sequence=False,
                                           kappa=0.01, scale=scale)
        return active()

    def test_kappa(self):
        ob = self.imported(1.0)
        self.assertAlmostEqual(principled(ob).inputs["Density"].default_value, 0.01,
                               delta=1e-9)
        for kappa in (0.05, 0.002, 1.5):
            with self.subTest(kappa=kappa):
                ob.cloudbake.kappa = kappa
                self.assertAlmostEqual(principled(ob).inputs["Density"].default_value,
                                       kappa, delta=1e-6 * kappa)
                self.assertAlmostEqual(ob["cloudbake_kappa"], kappa, delta=1e-9)

    def test_density_scale_and_unit_scale(self):
        """Density = kappa * density_scale / scale (scene units per metre)."""
        ob = self.imported(0.001)
        ob.cloudbake.kappa = 0.03
        self.assertAlmostEqual(principled(ob).inputs["Density"].default_value, 30.0,
                               delta=1e-4)
        ob.cloudbake.density_scale = 2.5
        self.assertAlmostEqual(principled(ob).inputs["Density"].default_value, 75.0,
                               delta=1e-4)

    def test_material_rebuilt(self):
        """A volume whose material was removed gets a new one on the next change."""
        ob = self.imported(1.0)
        ob.data.materials.clear()
        ob.cloudbake.kappa = 0.04
        self.assertAlmostEqual(principled(ob).inputs["Density"].default_value, 0.04,
                               delta=1e-8)
        self.assertEqual(principled(ob).inputs["Density Attribute"].default_value,
                         "density")


class SceneOperator(Case):
    """Camera, sun and world from test_addon.py's scene file."""

    @classmethod
    def setUpClass(cls):
        clear()
        cls.result = bpy.ops.import_scene.cloudbake_scene(filepath=spec["scene"])
        bpy.context.view_layer.update()
        cls.scene = bpy.context.scene

    def test_finished(self):
        self.assertEqual(self.result, {"FINISHED"})
        self.assertIsNotNone(self.scene.camera)

    def test_camera(self):
        """Position converted y-up -> z-up (x, -z, y), looking at look_at, up on +z,
        vertical fov with sensor fit VERTICAL, the file's resolution."""
        cam, c = self.scene.camera, spec["scene_camera"]
        pos, look = c["position"], c["look_at"]
        self.assertClose(cam.matrix_world.translation, (pos[0], -pos[2], pos[1]), 1e-3)
        view = -(cam.matrix_world.to_3x3() @ Vector((0, 0, 1)))
        want = (Vector((look[0], -look[2], look[1])) - Vector((pos[0], -pos[2], pos[1])))
        self.assertClose(view, want.normalized(), 1e-6)
        self.assertGreater((cam.matrix_world.to_3x3() @ Vector((0, 1, 0))).z, 0.9)
        self.assertEqual(cam.data.sensor_fit, "VERTICAL")
        self.assertAlmostEqual(math.degrees(cam.data.angle_y), c["fov"], delta=1e-4)
        self.assertEqual((self.scene.render.resolution_x, self.scene.render.resolution_y),
                         tuple(c["resolution"]))

    def test_sun(self):
        """The sun shines from sun.direction (converted to z-up), colour, strength."""
        sun = next((o for o in self.scene.objects if o.type == "LIGHT"
                    and o.data.type == "SUN"), None)
        self.assertIsNotNone(sun)
        d, s = spec["scene_sun"]["direction"], spec["scene_sun"]
        towards = Vector((d[0], -d[2], d[1])).normalized()
        shine = (sun.matrix_world.to_3x3() @ Vector((0, 0, -1))).normalized()
        self.assertClose(shine, -towards, 1e-6)
        self.assertClose(sun.data.color, s["color"], 1e-6)
        self.assertAlmostEqual(sun.data.energy, s["strength"], delta=1e-6)

    def test_world_gradient(self):
        """ShaderNodeMix (RGBA) from horizon (A) to zenith (B); no legacy MixRGB."""
        nodes = self.scene.world.node_tree.nodes
        self.assertEqual([n for n in nodes if n.bl_idname == "ShaderNodeMixRGB"], [])
        mix = next((n for n in nodes if n.bl_idname == "ShaderNodeMix"), None)
        self.assertIsNotNone(mix)
        self.assertEqual(mix.data_type, "RGBA")
        a = next(s for s in mix.inputs if s.name == "A" and s.type == "RGBA")
        b = next(s for s in mix.inputs if s.name == "B" and s.type == "RGBA")
        self.assertClose(a.default_value[:3], spec["scene_background"]["horizon"], 1e-6)
        self.assertClose(b.default_value[:3], spec["scene_background"]["zenith"], 1e-6)
        self.assertTrue(any(s.is_linked for s in mix.inputs if s.name == "Factor"))


class SceneFiles(Case):
    """Scene files that are refused, or whose camera frames the imported cloud."""

    def test_refusals(self):
        """Bad scene files are refused naming the field (operator -> RuntimeError)."""
        for key, needle in (("bad_scene", "/camera/position"),
                            ("bad_fov_scene", "/camera/fov")):
            with self.subTest(key):
                clear()
                with self.assertRaises(RuntimeError) as cm:
                    bpy.ops.import_scene.cloudbake_scene(filepath=spec[key])
                self.assertIn(needle, str(cm.exception))

    def test_frames_volume_without_position(self):
        """No camera.position: the camera frames the imported cloud from +z of the y-up
        world as cloudrender's frameCamera() does."""
        clear()
        bpy.ops.import_scene.cloudbake_vdb(filepath=spec["sequence_first"], sequence=False)
        r = bpy.ops.import_scene.cloudbake_scene(filepath=spec["framed_scene"])
        self.assertEqual(r, {"FINISHED"})
        bpy.context.view_layer.update()
        cam = bpy.context.scene.camera
        e = spec["framed_expected"]
        p, t = e["position"], e["look_at"]
        self.assertClose(cam.matrix_world.translation, (p[0], -p[2], p[1]), 1e-3 * e["scale"])
        view = -(cam.matrix_world.to_3x3() @ Vector((0, 0, 1)))
        want = Vector((t[0] - p[0], -(t[2] - p[2]), t[1] - p[1])).normalized()
        self.assertClose(view, want, 1e-6)


class VolumeBounces(Case):
    """The import sets Cycles' volume bounces from the cloud's optical depth: the diffusion
    limit's count of scattering events, growing as tau^2 (render_setup.volume_bounces_for)."""

    @staticmethod
    def diffusion_bounces(tau, g=0.6918):
        transport = (1 - g) * tau
        return min(1024, max(32, math.ceil(12 / math.pi ** 2 * (transport + 1.4208) ** 2 / (1 - g))))

    def imported(self, key, kappa):
        clear()
        scene = bpy.context.scene
        scene.cycles.volume_bounces = 0
        scene.cycles.max_bounces = 12
        self.assertEqual(bpy.ops.import_scene.cloudbake_vdb(filepath=spec[key], kappa=kappa), {"FINISHED"})
        return active(), scene.cycles

    def test_thin_cloud_few(self):
        """40 m of density 1 at kappa 0.01: optical depth 0.4, the least (32) bounces."""
        ob, cycles = self.imported("thin_box", 0.01)
        self.assertAlmostEqual(ob["cloudbake_depth_per_kappa"], 40.0, delta=1e-6)
        self.assertEqual(cycles.volume_bounces, 32)

    def test_thick_cloud_many(self):
        """400 m of density 2 at kappa 0.05: optical depth 40, hundreds of bounces, the total
        limit raised to match; a smaller kappa afterwards lowers what setup_render() sets."""
        ob, cycles = self.imported("thick_box", 0.05)
        self.assertAlmostEqual(ob["cloudbake_depth_per_kappa"], 800.0, delta=1e-6)
        self.assertEqual(cycles.volume_bounces, self.diffusion_bounces(40.0))
        self.assertGreater(cycles.volume_bounces, 500)
        self.assertGreaterEqual(cycles.max_bounces, cycles.volume_bounces)
        ob.cloudbake.kappa = 0.01
        cloudbake_blender.scene_setup.setup_render(bpy.context.scene)
        self.assertEqual(cycles.volume_bounces, self.diffusion_bounces(8.0))
        self.assertLess(cycles.volume_bounces, 100)


class ScaleOpacity(Case):
    def test_scale_keeps_opacity(self):
        """The same render in kilometres (--scale 0.001) has the same opacity: the
        multiplier is kappa / scale in WORLD render space (the camera scales too)."""
        import blender_render
        sums = []
        for scale in ("1", "0.001"):
            out = os.path.join(os.path.dirname(spec["results"]), "scale_%s.png" % scale)
            blender_render.main([spec["sequence_first"], out, "--res", "64x43", "--samples",
                                 "8", "--transparent", "--scale", scale, "--fov", "30"])
            img = bpy.data.images.load(out)
            sums.append(sum(img.pixels[:][3::4]))
            bpy.data.images.remove(img)
        self.assertGreater(sums[0], 10)
        self.assertLess(abs(sums[1] / sums[0] - 1), 0.02, sums)


class Collect(unittest.TextTestResult):
    """Every test's and subtest's outcome, for test_addon.py."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.outcomes = []

    def _add(self, test, outcome, detail=""):
        self.outcomes.append({"id": test.id().replace("__main__.", ""), "outcome": outcome,
                              "detail": detail})

    def addSuccess(self, test):
        super().addSuccess(test)
        self._add(test, "ok")

    def addFailure(self, test, err):
        super().addFailure(test, err)
        self._add(test, "fail", self._exc_info_to_string(err, test))

    def addError(self, test, err):
        super().addError(test, err)
        self._add(test, "error", self._exc_info_to_string(err, test))

    def addSkip(self, test, reason):
        super().addSkip(test, reason)
        self._add(test, "skip", reason)

    def addSubTest(self, test, subtest, err):
        super().addSubTest(test, subtest, err)
        if err is not None:
            failed = issubclass(err[0], test.failureException)
            self._add(subtest, "fail" if failed else "error",
                      self._exc_info_to_string(err, test))


suite = unittest.defaultTestLoader.loadTestsFromModule(sys.modules[__name__])
result = unittest.TextTestRunner(resultclass=Collect, verbosity=2, stream=sys.stdout).run(suite)
with open(spec["results"], "w") as f:
    json.dump(result.outcomes, f, indent=1)
