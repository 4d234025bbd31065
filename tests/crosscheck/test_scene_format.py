#!/usr/bin/python3
"""python/cloudbake_blender/scene_format.py: the schema-driven reader of scene and
template files, and the defaults the add-on applies in Blender (unittest).

* Schema: load_schema finds the repository's schema/ files, and the add-on package's
  own copy first (the zip layout of scripts/build-addon.sh).
* Resolve: every example file loads; resolve keeps every given value, fills each
  absent default (as a walk over the schema written here finds them), leaves keys
  without a default absent, is idempotent, does not touch its argument, and is generic
  (a made-up schema with $ref, nested objects and arrays).
* Validate / load: "{path}: {json pointer}: {message}" for schema errors,
  "{path}:{line}:{col}: {message}" for JSON errors; NaN and duplicate keys refused.
* InBlender: the scene operator on examples/field_humilis.json and on files that leave
  sections out, and blender_render.py without a scene file, read back from Blender:
  camera fov, resolution, up, sun direction, colour and strength, sky colours, kappa
  are the file's or the schema's defaults (77, skipped, without Blender).

    /usr/bin/python3 test_scene_format.py [--blender EXE --cloudbake EXE --work DIR]
"""
import copy
import glob
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
# scene_format needs no bpy: import it as a plain module, not through the add-on package.
sys.path.insert(0, os.path.join(ROOT, "python", "cloudbake_blender"))
import harness  # noqa: E402
import scene_format as sf  # noqa: E402

EXAMPLES = sorted(glob.glob(os.path.join(ROOT, "examples", "*.json")))


def kind_of(doc):
    return "template" if "ellipsoids" in doc or "meshes" in doc else "scene"


def read_json(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def schema_defaults(schema, root, doc, pointer=""):
    """(pointer, default) of every absent key with a default that resolve() must fill,
    found by walking the schema and the document together (written here, apart from
    scene_format's own walk)."""
    while "$ref" in schema:
        target = root
        for part in schema["$ref"][2:].split("/"):
            target = target[part]
        schema = dict(target, **{k: v for k, v in schema.items() if k != "$ref"})
    out = []
    if isinstance(doc, dict):
        for key, sub in schema.get("properties", {}).items():
            p = pointer + "/" + key
            if key in doc:
                out += schema_defaults(sub, root, doc[key], p)
                continue
            if pointer == "" and key == "ocean":
                continue  # a scene without "ocean" has no sea: resolve() leaves it absent
            s = sub
            while "$ref" in s and "default" not in s:
                t = root
                for part in s["$ref"][2:].split("/"):
                    t = t[part]
                s = dict(t, **{k: v for k, v in s.items() if k != "$ref"})
            if "default" in s:
                if "if" in schema:
                    # A default the object's if/then/else would refuse (noise.scale in world
                    # space) is not filled: checked here with jsonschema itself.
                    import jsonschema
                    rule = {k: schema[k] for k in ("if", "then", "else") if k in schema}
                    if not jsonschema.Draft202012Validator(rule).is_valid(dict(doc, **{key: s["default"]})):
                        continue
                out.append((p, s["default"]))
            elif "properties" in s:
                out += schema_defaults(s, root, {}, p)
    elif isinstance(doc, list) and isinstance(schema.get("items"), dict):
        for i, item in enumerate(doc):
            out += schema_defaults(schema["items"], root, item, "%s/%d" % (pointer, i))
    return out


def at(doc, pointer):
    for part in pointer.strip("/").split("/"):
        doc = doc[int(part)] if isinstance(doc, list) else doc[part]
    return doc


def contains(big, small):
    """Every value of `small` is in `big` unchanged."""
    if isinstance(small, dict):
        return isinstance(big, dict) and all(k in big and contains(big[k], v)
                                             for k, v in small.items())
    if isinstance(small, list):
        return isinstance(big, list) and len(big) == len(small) and \
            all(contains(b, s) for b, s in zip(big, small))
    return big == small and type(big) is type(small)


class Schema(unittest.TestCase):
    def test_repository_schema(self):
        for kind in ("scene", "template"):
            with self.subTest(kind):
                self.assertEqual(sf.schema_path(kind),
                                 os.path.join(ROOT, "schema", "%s.schema.json" % kind))
                self.assertEqual(sf.load_schema(kind),
                                 read_json(os.path.join(ROOT, "schema",
                                                        "%s.schema.json" % kind)))

    def test_package_copy_first(self):
        """The zip layout: the schema beside scene_format.py wins over schema/."""
        tmp = tempfile.mkdtemp(prefix="scene_format_test.")
        try:
            pkg = os.path.join(tmp, "cloudbake_blender")
            os.makedirs(pkg)
            shutil.copy(sf.__file__, pkg)
            marker = dict(sf.load_schema("scene"), title="the package's copy")
            with open(os.path.join(pkg, "scene.schema.json"), "w") as f:
                json.dump(marker, f)
            spec = importlib.util.spec_from_file_location(
                "scene_format_copy", os.path.join(pkg, "scene_format.py"))
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            self.assertEqual(mod.schema_path("scene"), os.path.join(pkg, "scene.schema.json"))
            self.assertEqual(mod.load_schema("scene")["title"], "the package's copy")
            # tmp/schema does not exist: nothing else to find
            with self.assertRaises(FileNotFoundError):
                mod.load_schema("template")
        finally:
            shutil.rmtree(tmp)

    def test_unknown_kind(self):
        with self.assertRaises(ValueError):
            sf.load_schema("cloud")

    def test_no_bpy(self):
        """Importable outside Blender: no bpy, no mathutils."""
        self.assertNotIn("bpy", sys.modules)
        self.assertNotIn("mathutils", sys.modules)


class Resolve(unittest.TestCase):
    def test_examples(self):
        """Every example loads; given values kept, every absent default filled."""
        self.assertGreaterEqual(len(EXAMPLES), 6)
        for path in EXAMPLES:
            with self.subTest(os.path.basename(path)):
                raw = read_json(path)
                kind = kind_of(raw)
                before = copy.deepcopy(raw)
                got = sf.load(path, kind)
                self.assertTrue(contains(got, raw), "a given value changed")
                expected = schema_defaults(sf.load_schema(kind), sf.load_schema(kind), raw)
                self.assertTrue(expected)
                for pointer, value in expected:
                    self.assertEqual(at(got, pointer), value, pointer)
                self.assertEqual(sf.resolve(raw, kind), got)
                self.assertEqual(raw, before, "resolve changed its argument")
                self.assertEqual(sf.resolve(got, kind), got, "not idempotent")
                sf.validate(got, kind, path)  # a resolved example is still valid

    def test_scene_sections(self):
        """The sections a scene leaves out get cloudrender's values from the schema."""
        got = sf.resolve({"cloudbake": 1, "clouds": [{"template": "t.json"}]}, "scene")
        self.assertEqual(got["camera"], {"up": [0, 1, 0], "fov": 30,
                                         "resolution": [540, 360], "shutter": 0})
        self.assertEqual(got["sun"], {"direction": [0.3, 1.0, 0.4],
                                      "color": [1.0, 0.97, 0.9], "strength": 4.0})
        self.assertEqual(got["background"], {"zenith": [0.16, 0.34, 0.72],
                                             "horizon": [0.58, 0.7, 0.88]})
        self.assertEqual(got["shading"]["kappa"], 0.01)
        self.assertEqual(got["shading"]["k_c"], {"p0": 0.0, "p1": 0.8, "r0": 2.0, "r1": 0.0})
        self.assertEqual(got["clouds"], [{"template": "t.json", "translate": [0, 0, 0],
                                          "scale": 1, "rotate_y": 0, "velocity": [0, 0, 0]}])
        for absent in ("voxel_size", "name", "fields"):
            self.assertNotIn(absent, got)

    def test_given_kept(self):
        doc = {"cloudbake": 1, "clouds": [{"template": "t", "seed": 3}],
               "camera": {"position": [1, 2, 3], "fov": 12},
               "background": {"color": [0.1, 0.2, 0.3]}, "shading": {"k_bg": {"p0": 5}}}
        got = sf.resolve(doc, "scene")
        self.assertEqual(got["camera"]["position"], [1, 2, 3])
        self.assertNotIn("look_at", got["camera"])
        self.assertEqual(got["camera"]["fov"], 12)
        self.assertEqual(got["clouds"][0]["seed"], 3)
        self.assertEqual(got["shading"]["k_bg"], {"p0": 5, "p1": 0.0, "r0": -1.0, "r1": -1.0})
        self.assertEqual(got["background"]["color"], [0.1, 0.2, 0.3])

    def test_defaults_are_copies(self):
        a = sf.resolve({"cloudbake": 1, "clouds": [{"template": "t"}]}, "scene")
        a["sun"]["color"][0] = 99
        b = sf.resolve({"cloudbake": 1, "clouds": [{"template": "t"}]}, "scene")
        self.assertEqual(b["sun"]["color"][0], 1.0)
        self.assertEqual(sf.load_schema("scene")["properties"]["sun"]["properties"]["color"]
                         ["default"], [1.0, 0.97, 0.9])

    def test_generic(self):
        """No key names in the walk: a made-up schema is filled by the same rules."""
        made_up = {
            "type": "object",
            "properties": {
                "a": {"type": "number", "default": 1},
                "b": {"$ref": "#/$defs/box"},
                "c": {"$ref": "#/$defs/box", "default": {"w": 9}},
                "d": {"type": "array", "items": {"$ref": "#/$defs/box"}},
                "e": {"type": "string"},
                "f": {"$ref": "#/$defs/number_with_default"},
            },
            "$defs": {
                "box": {"type": "object", "properties": {
                    "w": {"type": "number", "default": 2},
                    "inner": {"type": "object", "properties": {
                        "z": {"default": "zz"}}}}},
                "number_with_default": {"type": "number", "default": 7},
            },
        }
        saved = sf.load_schema
        sf.load_schema = lambda kind: made_up
        try:
            got = sf.resolve({"d": [{}, {"w": 5}]}, "scene")
        finally:
            sf.load_schema = saved
        self.assertEqual(got, {
            "a": 1, "b": {"w": 2, "inner": {"z": "zz"}}, "c": {"w": 9},
            "d": [{"w": 2, "inner": {"z": "zz"}}, {"w": 5, "inner": {"z": "zz"}}], "f": 7})


class Validate(unittest.TestCase):
    base = {"cloudbake": 1, "clouds": [{"template": "t"}]}

    def error(self, doc, kind="scene"):
        with self.assertRaises(sf.FormatError) as cm:
            sf.validate(doc, kind, "s.json")
        return cm.exception

    def test_pointer_messages(self):
        cases = [
            (dict(self.base, camera={"fov": 200}), "/camera/fov", "180"),
            (dict(self.base, camera={"fvo": 20}), "/camera", "fvo"),
            (dict(self.base, clouds=[{"template": "t", "scale": -1}]), "/clouds/0/scale",
             "minimum"),
            (dict(self.base, sun={"color": [1, 1]}), "/sun/color", "short"),
            (dict(self.base, cloudbake=2), "/cloudbake", "1"),
            (dict(self.base, cloudbake=True), "/cloudbake", "1"),
        ]
        for doc, pointer, needle in cases:
            with self.subTest(pointer):
                e = self.error(doc)
                self.assertTrue(str(e).startswith("s.json: %s: " % pointer), str(e))
                self.assertEqual(e.pointer, pointer)
                self.assertIn(needle, str(e))

    def test_document_errors(self):
        """Errors about the document itself name no pointer: "s.json: message"."""
        for doc in ({"cloudbake": 1}, [], {"clouds": [{"template": "t"}]}):
            with self.subTest(json.dumps(doc)):
                e = self.error(doc)
                self.assertEqual(e.pointer, "")
                self.assertFalse(str(e).startswith("s.json: /"), str(e))
                self.assertTrue(str(e).startswith("s.json: "), str(e))

    def test_valid(self):
        sf.validate(self.base, "scene", "s.json")
        sf.validate({"cloudbake": 1, "voxel_size": 8, "ellipsoids": [
            {"center": [0, 0, 0], "radii": [1, 1, 1]}]}, "template", "t.json")

    def test_template_kind(self):
        e = self.error({"cloudbake": 1, "voxel_size": 8, "ellipsoids": [
            {"center": [0, 0, 0], "radii": [1, 0, 1]}]}, "template")
        self.assertEqual(e.pointer, "/ellipsoids/0/radii/1")


class Load(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="scene_format_test.")

    def tearDown(self):
        shutil.rmtree(self.tmp)

    def write(self, data):
        p = os.path.join(self.tmp, "s.json")
        with open(p, "wb") as f:
            f.write(data if isinstance(data, bytes) else data.encode("utf-8"))
        return p

    def test_syntax_error_line_col(self):
        p = self.write('{\n  "cloudbake": 1,\n  "camera": {"fov": 30,}\n}\n')
        with self.assertRaises(sf.FormatError) as cm:
            sf.load(p)
        self.assertRegex(str(cm.exception), "^%s:3:24: " % p)

    def test_refused(self):
        cases = {
            "NaN": '{"cloudbake": 1, "clouds": [{"template": "t"}], "camera": {"fov": NaN}}',
            "duplicate": '{"cloudbake": 1, "cloudbake": 1, "clouds": [{"template": "t"}]}',
            "not UTF-8": b'{"cloudbake": 1, "name": "\xff"}',
            "schema": '{"cloudbake": 1, "clouds": [{"template": "t"}], "sun": {"strength": -1}}',
        }
        for name, text in cases.items():
            with self.subTest(name):
                p = self.write(text)
                with self.assertRaises(sf.FormatError) as cm:
                    sf.load(p)
                self.assertTrue(str(cm.exception).startswith(p), str(cm.exception))

    def test_missing_file(self):
        p = os.path.join(self.tmp, "nope.json")
        with self.assertRaises(sf.FormatError) as cm:
            sf.load(p)
        self.assertIn("cannot read", str(cm.exception))

    def test_resolved(self):
        p = self.write('{"cloudbake": 1, "fields": [{"template": "t", "count": 2, '
                       '"area": {"min": [0, 0], "max": [1, 1]}}]}')
        got = sf.load(p)
        self.assertEqual(got["fields"][0]["scale"], [1, 1])
        self.assertEqual(got["camera"]["fov"], 30)


class InBlender(unittest.TestCase):
    """What the add-on sets up in Blender equals the file's values or the schema's."""

    @classmethod
    def setUpClass(cls):
        a = harness.args
        if not a.cloudbake:
            raise unittest.SkipTest("no --cloudbake given")
        blender = harness.need_program(a.blender, "blender")
        cls.work = a.work or tempfile.mkdtemp(prefix="scene_format_test.")
        if os.path.isdir(cls.work):
            shutil.rmtree(cls.work)
        os.makedirs(cls.work)
        harness.on_success(lambda: shutil.rmtree(cls.work, True))
        w = lambda *p: os.path.join(cls.work, *p)  # noqa: E731
        vdb = w("cloud.vdb")
        subprocess.check_call([a.cloudbake, os.path.join(ROOT, "examples",
                                                         "cumulus_humilis.json"),
                               "-o", vdb, "--voxel-size", "40", "--quiet"])
        field = read_json(os.path.join(ROOT, "examples", "field_humilis.json"))
        minimal = {"cloudbake": 1, "fields": field["fields"],
                   "camera": {"position": field["camera"]["position"],
                              "look_at": field["camera"]["look_at"]}}
        constant = dict(minimal, background={"color": [0.3, 0.2, 0.1]})
        bare = {"cloudbake": 1, "fields": field["fields"]}
        cls.scenes = {"field_humilis": os.path.join(ROOT, "examples", "field_humilis.json")}
        for name, doc in (("minimal", minimal), ("constant", constant), ("bare", bare)):
            cls.scenes[name] = w(name + ".json")
            with open(cls.scenes[name], "w") as f:
                json.dump(doc, f)
        spec = {"python_dir": os.path.join(ROOT, "python"), "vdb": vdb,
                "scenes": cls.scenes, "render_out": w("render.png"),
                "results": w("results.json")}
        with open(w("spec.json"), "w") as f:
            json.dump(spec, f)
        p = subprocess.run([blender, "-b", "--factory-startup", "--python-exit-code", "1",
                            "-P", os.path.join(HERE, "scene_defaults_probe.py"), "--",
                            w("spec.json")], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, universal_newlines=True)
        if p.returncode != 0:
            raise RuntimeError("scene_defaults_probe.py: exit %d\n%s"
                               % (p.returncode, p.stdout[-3000:]))
        cls.got = read_json(spec["results"])
        cls.defaults = sf.defaults("scene")

    def assertVec(self, a, b, tol=1e-5, msg=None):
        self.assertEqual(len(a), len(b), msg)
        self.assertTrue(all(abs(x - y) <= tol for x, y in zip(a, b)),
                        "%s != %s%s" % (list(a), list(b), " (%s)" % msg if msg else ""))

    @staticmethod
    def unit(v):
        n = math.sqrt(sum(x * x for x in v))
        return [x / n for x in v]

    def check(self, got, want, name):
        """Blender's read-back `got` against the resolved scene `want`."""
        cam, c = got["camera"], want["camera"]
        with self.subTest(name, part="camera"):
            self.assertAlmostEqual(cam["fov"], c["fov"], delta=1e-4)
            self.assertEqual(cam["sensor_fit"], "VERTICAL")
            self.assertEqual(cam["resolution"], c["resolution"])
            if "position" in c:
                self.assertVec(cam["position"], c["position"], 1e-2)
                self.assertVec(cam["forward"], self.unit(
                    [t - p for t, p in zip(c["look_at"], c["position"])]))
            # the up vector lies in the camera's vertical plane, on its upper side
            up = self.unit(c["up"])
            self.assertLess(abs(sum(x * y for x, y in zip(up, cam["right"]))), 1e-5)
            self.assertGreater(sum(x * y for x, y in zip(up, cam["up"])), 0)
        with self.subTest(name, part="sun"):
            self.assertVec(got["sun"]["towards"], self.unit(want["sun"]["direction"]))
            self.assertVec(got["sun"]["color"], want["sun"]["color"])
            self.assertAlmostEqual(got["sun"]["strength"], want["sun"]["strength"], delta=1e-6)
        with self.subTest(name, part="world"):
            bg = want["background"]
            if "color" in bg:
                self.assertEqual(set(got["world"]), {"color"})
                self.assertVec(got["world"]["color"], bg["color"])
            else:
                self.assertVec(got["world"]["zenith"], bg["zenith"])
                self.assertVec(got["world"]["horizon"], bg["horizon"])

    def test_scene_operator(self):
        """The scene operator gives the resolved file's values, defaults included."""
        for name, path in sorted(self.scenes.items()):
            with self.subTest(name):
                self.assertEqual(self.got[name]["result"], ["FINISHED"])
                self.check(self.got[name], sf.load(path), name)

    def test_defaults_are_the_schema(self):
        """Where the file says nothing, Blender holds the schema's numbers (checked
        against the schema itself, not against the add-on's reader)."""
        schema = sf.load_schema("scene")["properties"]
        d = {k: {p: v["default"] for p, v in schema[k]["properties"].items()
                 if "default" in v} for k in ("camera", "sun", "background", "shading")}
        got = self.got["minimal"]
        self.assertAlmostEqual(got["camera"]["fov"], d["camera"]["fov"], delta=1e-4)
        self.assertEqual(got["camera"]["resolution"], d["camera"]["resolution"])
        self.assertVec(got["sun"]["color"], d["sun"]["color"])
        self.assertAlmostEqual(got["sun"]["strength"], d["sun"]["strength"], delta=1e-6)
        self.assertVec(got["sun"]["towards"], self.unit(d["sun"]["direction"]))
        self.assertVec(got["world"]["zenith"], d["background"]["zenith"])
        self.assertVec(got["world"]["horizon"], d["background"]["horizon"])
        self.assertAlmostEqual(self.got["defaults"]["operator_kappa"],
                               d["shading"]["kappa"], delta=1e-9)
        self.assertAlmostEqual(self.got["defaults"]["live_kappa"], d["shading"]["kappa"],
                               delta=1e-9)

    def test_bare_scene_frames_from_plus_z(self):
        """No camera section: the default fov and resolution, framed from +z."""
        cam = self.got["bare"]["camera"]
        self.assertVec(cam["forward"], [0, 0, -1])
        self.assertAlmostEqual(cam["fov"], self.defaults["camera"]["fov"], delta=1e-4)

    def test_blender_render_without_scene(self):
        """blender_render.py with no scene file and no flags: the schema's defaults."""
        got = self.got["blender_render"]
        self.check(got, self.defaults, "blender_render")
        self.assertAlmostEqual(got["kappa"], self.defaults["shading"]["kappa"], delta=1e-9)
        self.assertAlmostEqual(got["density"], self.defaults["shading"]["kappa"], delta=1e-9)
        self.assertVec(got["camera"]["forward"], [0, 0, -1])


def options(ap):
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--cloudbake")
    ap.add_argument("--work")


if __name__ == "__main__":
    harness.main(options)
