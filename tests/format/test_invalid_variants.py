"""Nothing silently ignored: schema-invalid variants of every example are refused by the
JSON Schema, by `cloudbake` and (for scenes) by `cloudrender`, with exit 2 and the key named.

From each file of examples/ (templates and scenes) the test derives, by walking the schema:
  - a misspelt key in every object the format has (absent sections are added for it):
    the message must name its JSON pointer and say "did you mean";
  - a value of the wrong type for every key (a string for a number, 1.5 for an integer,
    a 2-array for a 3-vector, a number for an object, ...);
  - values just outside every range (below the minimum, above the maximum, an open end
    itself, an array that is too short or too long);
  - every required key removed;
  - the keys that mean nothing where they stand (noise.scale in world space,
    noise.feature_size in ellipsoid space).
Each variant must be invalid for the schema (python3-jsonschema, draft 2020-12); `cloudbake
VARIANT -o OUT.vdb` must exit 2 naming the key as file:line:column: /pointer and write
nothing; misspelt keys also go through `cloudbake --print-input`; scene variants also
through `cloudrender IN.vdb --scene VARIANT --print-scene`. The first template and the first
scene are varied in full, sections they lack included; the others in the sections they have
(absent ones would repeat the first's variants), and scenes in all of the baker's sections.

    test_invalid_variants.py --cloudbake B --cloudrender R --schema-dir schema --examples examples
"""
import argparse
import concurrent.futures
import copy
import glob
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

ARGS = None


def deref(root, node):
    while isinstance(node, dict) and "$ref" in node:
        target = root["$defs"][node["$ref"][len("#/$defs/"):]]
        merged = dict(target)
        merged.update({k: v for k, v in node.items() if k != "$ref"})
        node = merged
    return node


def schema_keys(root):
    """[(pattern, schema, parent_required)] for every property, "*" for array items,
    and [(pattern, schema)] of every object (the document itself is "")."""
    keys, objects = [], []

    def walk(s, pattern):
        objects.append((pattern, s))
        required = set(s.get("required", []))
        for name, prop in s.get("properties", {}).items():
            p = deref(root, prop)
            ptr = pattern + "/" + name
            keys.append((ptr, p, name in required))
            if p.get("type") == "object":
                walk(p, ptr)
            elif p.get("type") == "array":
                items = deref(root, p["items"])
                if items.get("type") == "object":
                    walk(items, ptr + "/*")

    walk(root, "")
    return keys, objects


def split(pattern):
    return [p for p in pattern.split("/")[1:]] if pattern else []


def locate(doc, pattern, create):
    """(parent, name, concrete pointer) of `pattern` in `doc`: "*" is item 0 (None when
    the array is absent or empty); absent objects on the way are created when `create`."""
    parts = split(pattern)
    node, concrete = doc, ""
    for part in parts[:-1]:
        if part == "*":
            if not isinstance(node, list) or not node:
                return None
            node, concrete = node[0], concrete + "/0"
            continue
        if part not in node:
            if not create:
                return None
            node[part] = {}
        node, concrete = node[part], concrete + "/" + part
        if not isinstance(node, (dict, list)):
            return None
    last = parts[-1]
    if last == "*":
        return (node, 0, concrete + "/0") if isinstance(node, list) and node else None
    return (node, last, concrete + "/" + last) if isinstance(node, dict) else None


def misspelt(name):
    """A near miss of `name` that is no key: its last letter doubled."""
    return name + name[-1]


def wrong_types(s):
    t = s.get("type")
    if "const" in s:
        return [("a string for the version", "1"), ("another version", s["const"] + 1)]
    if "enum" in s:
        return [("a word not in the enum", "nonsense"), ("a number for an enum", 3)]
    if t == "number":
        return [("a string for a number", "1"), ("an array for a number", [1])]
    if t == "integer":
        return [("a fraction for an integer", 1.5), ("a string for an integer", "2")]
    if t == "boolean":
        return [("a number for a boolean", 1), ("a string for a boolean", "true")]
    if t == "string":
        return [("a number for a string", 5)]
    if t == "object":
        return [("a number for an object", 3), ("an array for an object", [])]
    if t == "array":
        items = s.get("items", {})
        if s.get("minItems") is not None and s.get("minItems") == s.get("maxItems"):
            n = s["minItems"]
            return [("%d numbers for %d" % (n - 1, n), [1.0] * (n - 1)), ("a string for a vector", "1,2,3"),
                    ("a string in a vector", ["x"] * n)]
        return [("an object for an array", {}), ("a number in an array of objects", [5])]
    raise AssertionError("schema type not understood: %s" % s)


def bounds(s):
    """Out-of-range values of a numeric schema."""
    out = []
    if "minimum" in s:
        lo = s["minimum"]
        out.append(("below the minimum %g" % lo, lo - max(1.0, abs(lo))))
    if "exclusiveMinimum" in s:
        out.append(("the open lower end %g" % s["exclusiveMinimum"], s["exclusiveMinimum"]))
    if "maximum" in s:
        hi = s["maximum"]
        out.append(("above the maximum %g" % hi, hi + max(1.0, abs(hi))))
    if "exclusiveMaximum" in s:
        out.append(("the open upper end %g" % s["exclusiveMaximum"], s["exclusiveMaximum"]))
    return out


def range_variants(root, s, current):
    if s.get("type") in ("number", "integer"):
        return [(why, v) for why, v in bounds(s)]
    if s.get("type") == "array":
        items = deref(root, s.get("items", {}))
        out = []
        if items.get("type") in ("number", "integer"):
            n = s.get("minItems", 1)
            base = list(current) if isinstance(current, list) and len(current) == n else [1.0] * n
            for why, v in bounds(items):
                vec = list(base)
                vec[-1] = v
                out.append(("a component " + why, vec))
        elif s.get("minItems", 0) > 0:
            out.append(("an empty array (at least %d items)" % s["minItems"], []))
        return out
    return []


class Variant:
    def __init__(self, example, kind, why, doc, pointer, words=()):
        self.example, self.kind, self.why, self.doc, self.pointer, self.words = example, kind, why, doc, pointer, words

    def __str__(self):
        return "%s: %s at %s" % (self.example, self.why, self.pointer)


def variants(name, doc, kind, root, full):
    keys, objects = schema_keys(root)
    renderer = ("/camera", "/sun", "/background", "/shading")

    def needs_keys(pattern):
        """An absent top-level section with required keys: a variant made inside it would be
        refused for the missing keys first (the sections' own examples vary them)."""
        top = pattern.split("/")[1] if pattern.count("/") else ""
        s = deref(root, root.get("properties", {}).get(top, {}))
        return top not in doc and bool(s.get("required"))

    def wanted(pattern):
        if needs_keys(pattern):
            return False
        return full or (locate(doc, pattern, False) and (kind == "template" or not pattern.startswith(renderer)))

    out = []
    # A misspelt key in every object.
    for pattern, s in objects:
        if not wanted(pattern or "/"):
            continue
        names = [n for n in s.get("properties", {}) if n != "$schema"]
        d = copy.deepcopy(doc)
        if pattern:
            at = locate(d, pattern, True)
            if at is None:
                continue
            parent, last, concrete = at
            if isinstance(parent, dict):
                parent.setdefault(last, {})
            target = parent[last]
            if not isinstance(target, dict):
                continue
        else:
            target, concrete = d, ""
        bad = misspelt(names[0])
        target[bad] = target.get(names[0], 1)
        out.append(Variant(name, kind, "misspelt key %r" % bad, d, concrete + "/" + bad, ("did you mean", names[0])))
    for pattern, s, required in keys:
        if pattern == "/$schema" or not wanted(pattern):
            continue
        at = locate(copy.deepcopy(doc), pattern, True)
        if at is None:
            continue
        current = at[0].get(at[1]) if isinstance(at[0], dict) else None
        for why, value in wrong_types(s) + range_variants(root, s, current):
            d = copy.deepcopy(doc)
            parent, last, concrete = locate(d, pattern, True)
            parent[last] = value
            out.append(Variant(name, kind, why, d, concrete))
        if required:
            d = copy.deepcopy(doc)
            parent, last, concrete = locate(d, pattern, True)
            if isinstance(parent, dict) and last in parent:
                del parent[last]
                # Named at the object that lacks it ("/" for the document).
                out.append(Variant(name, kind, "required key removed", d, concrete[:concrete.rfind("/")] or "/",
                                   ('missing required field "%s"' % last,)))
    if kind == "scene":
        # The motivating example: a misspelt kappa in the shading of a scene cloudbake bakes.
        d = copy.deepcopy(doc)
        d.setdefault("shading", {})["kapa"] = 0.02
        out.append(Variant(name, kind, "shading.kapa", d, "/shading/kapa", ("did you mean", '"kappa"')))
    if kind == "template":
        # The frequency key of the other noise space means nothing: refused.
        d = copy.deepcopy(doc)
        d.setdefault("noise", {}).update(space="world", scale=2.0)
        d["noise"].pop("feature_size", None)
        out.append(Variant(name, kind, "noise.scale in world space", d, "/noise/scale", ("did you mean", "feature_size")))
        d = copy.deepcopy(doc)
        d.setdefault("noise", {}).pop("space", None)
        d["noise"].pop("scale", None)
        d["noise"]["feature_size"] = 300.0
        out.append(Variant(name, kind, "noise.feature_size in ellipsoid space", d, "/noise/feature_size",
                           ("did you mean", "scale")))
    return out


def run(cmd):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60)


class InvalidVariants(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        import jsonschema
        cls.tmp = tempfile.TemporaryDirectory(prefix="cloudbake-invalid-")
        cls.dir = cls.tmp.name
        cls.schemas, cls.validators = {}, {}
        for kind in ("template", "scene"):
            with open(os.path.join(ARGS.schema_dir, kind + ".schema.json"), encoding="utf-8") as f:
                cls.schemas[kind] = json.load(f)
            cls.validators[kind] = jsonschema.Draft202012Validator(cls.schemas[kind])
        # Scenes name their templates relative to themselves: the variants sit beside copies.
        cls.examples = sorted(glob.glob(os.path.join(ARGS.examples, "*.json")))
        for path in cls.examples:
            shutil.copy(path, cls.dir)
        # ... and the mesh files the templates name (examples/meshes/).
        cls.meshes = os.path.join(ARGS.examples, "meshes")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def check(self, index, v):
        """The problems with one variant ([] when it is refused everywhere as it should be)."""
        problems = []
        if self.validators[v.kind].is_valid(v.doc):
            problems.append("the schema accepts it")
        folder = os.path.join(self.dir, "v%d" % index)
        os.mkdir(folder)
        for path in self.examples:  # the scene's templates beside it
            os.symlink(os.path.join(self.dir, os.path.basename(path)), os.path.join(folder, os.path.basename(path)))
        os.symlink(self.meshes, os.path.join(folder, "meshes"))
        path = os.path.join(folder, "variant.json")
        with open(path, "w", encoding="utf-8") as f:
            json.dump(v.doc, f, indent=1)
        # The key itself, or a part of it (a vector's component, an array's item).
        located = re.compile(r"variant\.json:\d+:\d+: " + re.escape(v.pointer) + r"(/[^:\s]*)?:", re.M)
        out = os.path.join(folder, "out.vdb")
        cmds = [("cloudbake -o", [ARGS.cloudbake, path, "-o", out, "--quiet"])]
        if v.words:
            cmds.append(("cloudbake --print-input", [ARGS.cloudbake, path, "--print-input"]))
        if v.kind == "scene":
            cmds.append(("cloudrender --print-scene", [ARGS.cloudrender, out, "--scene", path, "--print-scene"]))
        for what, cmd in cmds:
            r = run(cmd)
            if r.returncode != 2:
                problems.append("%s: exit %d, expected 2 (%s)" % (what, r.returncode, r.stderr.strip()[:300]))
                continue
            if not located.search(r.stderr):
                problems.append("%s: the message does not name %s at a line and column: %s"
                                % (what, v.pointer, r.stderr.strip()[:300]))
            for w in v.words:
                if w not in r.stderr:
                    problems.append("%s: the message lacks %r: %s" % (what, w, r.stderr.strip()[:300]))
        left = sorted(set(os.listdir(folder)) - {"variant.json", "meshes"} - {os.path.basename(p) for p in self.examples})
        if left:
            problems.append("files left behind: %s" % left)
        shutil.rmtree(folder)
        return problems

    def test_every_variant_is_refused(self):
        all_variants = []
        first = {"template": True, "scene": True}
        for path in self.examples:
            with open(path, encoding="utf-8") as f:
                doc = json.load(f)
            kind = "template" if "ellipsoids" in doc or "meshes" in doc else "scene"
            full = first[kind]
            first[kind] = False
            all_variants += variants(os.path.basename(path), doc, kind, self.schemas[kind], full)
        kinds = {k: sum(v.kind == k for v in all_variants) for k in ("template", "scene")}
        self.assertGreater(kinds["template"], 100)
        self.assertGreater(kinds["scene"], 200)
        with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
            results = list(pool.map(lambda iv: (iv[1], self.check(*iv)), enumerate(all_variants)))
        failed = [(v, p) for v, p in results if p]
        print("%d variants (%d of templates, %d of scenes), %d refused as expected"
              % (len(results), kinds["template"], kinds["scene"], len(results) - len(failed)))
        for v, problems in failed[:40]:
            print("FAIL %s:\n    %s\n    %s" % (v, "\n    ".join(problems), json.dumps(v.doc)[:400]))
        self.assertEqual(len(failed), 0, "%d of %d variants not refused as expected (first 40 above)"
                         % (len(failed), len(results)))


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--cloudbake", required=True)
    p.add_argument("--cloudrender", required=True)
    p.add_argument("--schema-dir", required=True)
    p.add_argument("--examples", required=True)
    ARGS, rest = p.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
