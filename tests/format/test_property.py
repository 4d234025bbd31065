"""Property test: random schema-valid templates and scenes are accepted by every reader, and
every reader resolves them to the same values.

For each generated file:
  - the JSON Schema (schema/*.schema.json) accepts it (the generator's own check);
  - `cloudbake FILE --print-input` accepts it and prints what it read;
  - for scenes, `cloudrender --scene FILE --print-scene` accepts it and prints the camera, sun,
    background and shading it would use;
  - the Blender add-on's reader (python/cloudbake_blender/scene_format.py, pure Python, the
    module the add-on and blender_render.py read files with) accepts it and resolves it;
and all of them agree on every value (numbers exactly: each side prints the shortest text
that reads back as the same double).

    test_property.py --cloudbake B --cloudrender R --schema-dir schema --python-dir python [--cases N] [--seed S]
"""
import argparse
import copy
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import unittest

ARGS = None


def resolve_ref(root, node):
    while "$ref" in node:
        target = root["$defs"][node["$ref"][len("#/$defs/"):]]
        merged = dict(target)
        merged.update({k: v for k, v in node.items() if k != "$ref"})
        node = merged
    return node


class Generator:
    """Draws random documents that a JSON Schema accepts, from the schema itself."""

    def __init__(self, root, rng, templates=()):
        self.root = root
        self.rng = rng
        self.templates = list(templates)  # file names a scene may point at

    def number(self, s, integral):
        lo = s.get("minimum", s.get("exclusiveMinimum", -1e6))
        hi = s.get("maximum", s.get("exclusiveMaximum", 1e6))
        lo_open, hi_open = "exclusiveMinimum" in s, "exclusiveMaximum" in s
        r = self.rng.random()
        if integral:
            lo_i, hi_i = math.ceil(lo + (1 if lo_open and lo == math.floor(lo) else 0)), math.floor(hi - (1 if hi_open and hi == math.floor(hi) else 0))
            lo_i, hi_i = max(lo_i, -10**15), min(hi_i, 10**15)
            if r < 0.15:
                return lo_i
            if r < 0.3:
                return hi_i
            small = self.rng.randint(max(lo_i, -50), min(hi_i, 50)) if max(lo_i, -50) <= min(hi_i, 50) else lo_i
            return small if r < 0.8 else self.rng.randint(lo_i, hi_i)
        while True:
            if r < 0.1 and not lo_open:
                v = float(lo)
            elif r < 0.2 and not hi_open:
                v = float(hi)
            elif r < 0.6:
                # log-uniform magnitudes inside the range, both signs where allowed
                mag = 10 ** self.rng.uniform(-6, math.log10(max(abs(lo), abs(hi), 1e-6)))
                v = mag if lo <= 0 <= hi and self.rng.random() < 0.5 or lo >= 0 else -mag
                v = min(max(v, lo), hi)
            else:
                span_lo, span_hi = max(lo, -1e4), min(hi, 1e4)
                if span_lo > span_hi:
                    span_lo, span_hi = lo, hi
                v = self.rng.uniform(span_lo, span_hi)
            if self.rng.random() < 0.3:
                v = float("%.3g" % v)  # the short numbers people write
            if (v > lo or (v == lo and not lo_open)) and (v < hi or (v == hi and not hi_open)):
                return int(v) if v == int(v) and self.rng.random() < 0.3 else v
            r = self.rng.random()

    def value(self, s, pointer):
        s = resolve_ref(self.root, s)
        if "const" in s:
            return s["const"]
        if "enum" in s:
            return self.rng.choice(s["enum"])
        t = s.get("type")
        if t == "boolean":
            return self.rng.random() < 0.5
        if t in ("number", "integer"):
            return self.number(s, t == "integer")
        if t == "string":
            if pointer.endswith("/template") or pointer == "/weather/templates/*":
                return self.rng.choice(self.templates)
            if pointer == "/meshes/*/file":
                return self.rng.choice(MESHES)
            if pointer == "/weather/map":
                return "map.png"
            if pointer == "/$schema":
                return "../schema/x.schema.json"
            return self.rng.choice(["cloud", "a cumulus", "ünïcode ☁", "x" * 40])
        if t == "array":
            lo = s.get("minItems", 0)
            hi = min(s.get("maxItems", 4), 4)
            n = lo if lo == hi else self.rng.randint(lo, max(lo, hi))
            return [self.value(s["items"], pointer + "/*") for _ in range(n)]
        if t == "object":
            out = {}
            required = set(s.get("required", []))
            for name, prop in s.get("properties", {}).items():
                if name in required or self.rng.random() < 0.5:
                    out[name] = self.value(prop, pointer + "/" + name)
            return out
        raise AssertionError("%s: cannot generate %s" % (pointer, s))


def fix_animation(doc):
    """animation.frames is [first, last] with first <= last."""
    anim = doc.get("animation", {})
    if "frames" in anim:
        anim["frames"] = sorted(anim["frames"])
    return doc


def fix_scene(doc, rng):
    """The few rules a scene has beyond its schema's types and ranges, made to hold."""
    fix_animation(doc)
    if not doc.get("clouds") and not doc.get("fields"):
        doc["clouds"] = [{"template": "t0.json"}]
    for f in doc.get("fields", []):
        a = f["area"]
        a["max"] = [max(x, y) for x, y in zip(a["min"], a["max"])]  # max >= min
        if "scale" in f:
            f["scale"] = sorted(f["scale"])
    weather = doc.get("weather")
    if weather is not None:
        a = weather["area"]
        for k in range(2):  # max > min: an area of non-zero size
            lo, hi = sorted((a["min"][k], a["max"][k]))
            if hi <= lo:  # stay within the schema's range
                lo, hi = (lo, lo + 1.0) if lo < 0 else (lo - 1.0, lo)
            a["min"][k], a["max"][k] = lo, hi
        if "scale" in weather:
            weather["scale"] = sorted(weather["scale"])
        if "map" in weather and "coverage" in weather:  # exactly one of them
            del weather["coverage"]
        if "map" not in weather and "coverage" not in weather:
            weather["coverage"] = 0.5
    sun = doc.get("sun", {})
    if "direction" in sun and not any(sun["direction"]):
        sun["direction"][1] = 1.0
    ocean = doc.get("ocean", {})
    if "wind_direction" in ocean and not any(ocean["wind_direction"]):
        ocean["wind_direction"][0] = 1.0
    if "resolution" in ocean:  # a power of two (beyond the schema's range)
        ocean["resolution"] = 1 << max(1, min(16, int(ocean["resolution"]).bit_length() - 1))
    bg = doc.get("background", {})
    if "color" in bg:
        bg.pop("zenith", None)
        bg.pop("horizon", None)
    return doc


# Closed meshes the generated templates name (written beside them by setUpClass): the readers
# compare the template's keys; the files only need to be valid.
MESHES = ("cube.obj", "meshes/cube.ply")
CUBE_OBJ = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n" \
           "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
CUBE_PLY = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n" \
           "element face 6\nproperty list uchar int vertex_indices\nend_header\n" + \
           "".join(l[2:] + "\n" for l in CUBE_OBJ.splitlines() if l.startswith("v ")) + \
           "".join("4 " + " ".join(str(int(i) - 1) for i in l.split()[1:]) + "\n" for l in CUBE_OBJ.splitlines() if l.startswith("f "))


def fix_template(doc):
    """The rules a template has beyond types and ranges, which the generator ignores: each
    noise space has its own frequency key (scale: ellipsoid, feature_size: world); at least
    one shape (the schema's anyOf), and an empty list of one kind left out when the other
    has shapes (the C++ printout leaves it out)."""
    noise = doc.get("noise")
    if isinstance(noise, dict):
        noise.pop("scale" if noise.get("space") == "world" else "feature_size", None)
    if not doc.get("ellipsoids") and not doc.get("meshes"):
        doc["ellipsoids"] = [{"center": [0, 0, 0], "radii": [1, 1, 1]}]
    for kind in ("ellipsoids", "meshes"):
        if kind in doc and not doc[kind]:
            del doc[kind]
    return doc


def leaves(value, pointer=""):
    """{pointer: scalar} of a JSON value; numeric arrays count as one leaf."""
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(leaves(v, pointer + "/" + k))
        return out
    if isinstance(value, list) and value and all(isinstance(x, dict) for x in value):
        out = {}
        for i, v in enumerate(value):
            out.update(leaves(v, "%s/%d" % (pointer, i)))
        return out
    return {pointer: value}


def same(a, b):
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return float(a) == float(b)
    return a == b


def run_json(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise AssertionError("%s refused it (exit %d): %s" % (os.path.basename(cmd[0]), r.returncode, r.stderr.strip()))
    return json.loads(r.stdout)


class ReadersAgree(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        import importlib.util
        import jsonschema
        # The add-on's reader, loaded as a plain module (the package's __init__ needs Blender's bpy).
        spec = importlib.util.spec_from_file_location(
            "scene_format", os.path.join(ARGS.python_dir, "cloudbake_blender", "scene_format.py"))
        scene_format = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(scene_format)
        cls.jsonschema = jsonschema
        cls.scene_format = scene_format
        cls.schemas = {}
        for kind in ("template", "scene"):
            with open(os.path.join(ARGS.schema_dir, kind + ".schema.json"), encoding="utf-8") as f:
                cls.schemas[kind] = json.load(f)
        cls.tmp = tempfile.TemporaryDirectory(prefix="cloudbake-property-")
        cls.dir = cls.tmp.name
        os.makedirs(os.path.join(cls.dir, "meshes"))
        for name, text in (("cube.obj", CUBE_OBJ), ("meshes/cube.ply", CUBE_PLY)):
            with open(os.path.join(cls.dir, name), "w") as f:
                f.write(text)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def compare(self, what, python, cpp, ignore_missing=()):
        p, c = leaves(python), leaves(cpp)
        p.pop("/$schema", None)  # for editors; no reader takes a value from it
        # The schema's defaults of sections that mean something by being absent or excluded:
        # a template without "variation" is not varied, one without "animation" is one still
        # grid, a scene without "ocean" has no sea, a constant background has no gradient.
        # The C++ printout leaves those out so that it reads back as the same input.
        for key in list(p):
            if key.startswith("/variation/") and "/variation/seed" not in c:
                del p[key]
            if key.startswith("/ocean/") and "/ocean/altitude" not in c:  # absent: no sea
                del p[key]
            if key.startswith("/animation/") and "/animation/frames" not in c:  # absent: a still grid
                del p[key]
            if key in ("/background/zenith", "/background/horizon") and "/background/color" in p:
                del p[key]
        for key, value in p.items():
            self.assertIn(key, c, "%s: %s resolved by the add-on, not printed by the C++ reader" % (what, key))
            self.assertTrue(same(value, c[key]), "%s: %s is %r for the add-on, %r for the C++ reader" % (what, key, value, c[key]))
        for key, value in c.items():
            if key in p or key in ignore_missing or value == []:
                continue
            self.fail("%s: %s = %r read by the C++ reader, unknown to the add-on's reader" % (what, key, value))

    def write(self, name, doc):
        path = os.path.join(self.dir, name)
        with open(path, "w", encoding="utf-8") as f:
            json.dump(doc, f, ensure_ascii=False, indent=1)
        return path

    def template(self, rng, i):
        doc = fix_template(fix_animation(Generator(self.schemas["template"], rng).value(self.schemas["template"], "")))
        self.jsonschema.validate(doc, self.schemas["template"])
        return doc

    def test_templates(self):
        rng = random.Random(ARGS.seed)
        for i in range(ARGS.cases):
            doc = self.template(rng, i)
            path = self.write("t%d.json" % i, doc)
            with self.subTest(case=i, file=json.dumps(doc)[:2000]):
                cpp = run_json([ARGS.cloudbake, path, "--print-input"])
                python = self.scene_format.load(path, "template")
                self.compare("template %d" % i, python, cpp, ignore_missing={"/name"})
                again = run_json([ARGS.cloudbake, self.write("again.json", cpp), "--print-input"])
                self.assertEqual(again, cpp, "template %d: the printout does not read back as the same input" % i)

    def test_scenes(self):
        rng = random.Random(ARGS.seed + 1)
        templates = []
        for i in range(3):
            self.write("t%d.json" % i, self.template(rng, i))
            templates.append("t%d.json" % i)
        gen = Generator(self.schemas["scene"], rng, templates)
        for i in range(ARGS.cases):
            doc = fix_scene(gen.value(self.schemas["scene"], ""), rng)
            self.jsonschema.validate(doc, self.schemas["scene"])
            path = self.write("s%d.json" % i, doc)
            with self.subTest(case=i, file=json.dumps(doc)[:2000]):
                baked = run_json([ARGS.cloudbake, path, "--print-input"])
                again = run_json([ARGS.cloudbake, self.write("again.json", baked), "--print-input"])
                self.assertEqual(again, baked, "scene %d: the printout does not read back as the same input" % i)
                rendered = run_json([ARGS.cloudrender, "unused.vdb", "--scene", path, "--print-scene"])
                python = self.scene_format.load(path, "scene")
                self.compare("scene %d (cloudbake)" % i, python, baked, ignore_missing={"/name"})
                render_part = {k: python[k] for k in ("camera", "sun", "background", "shading")}
                if "ocean" in doc:
                    render_part["ocean"] = python["ocean"]
                if "color" in render_part["background"]:
                    # The resolved document carries the gradient's defaults beside a constant colour;
                    # both readers keep them (unused), as the add-on does.
                    pass
                self.compare("scene %d (cloudrender)" % i, render_part, rendered)

    def test_defaults(self):
        """With no scene file, cloudrender uses exactly the schema's defaults, as the add-on does."""
        rendered = run_json([ARGS.cloudrender, "unused.vdb", "--print-scene"])
        python = self.scene_format.resolve({"cloudbake": 1}, "scene")
        self.compare("defaults", {k: python[k] for k in ("camera", "sun", "background", "shading")}, rendered)


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--cloudbake", required=True)
    p.add_argument("--cloudrender", required=True)
    p.add_argument("--schema-dir", required=True)
    p.add_argument("--python-dir", required=True)
    p.add_argument("--cases", type=int, default=300)
    p.add_argument("--seed", type=int, default=2026)
    ARGS, rest = p.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
