"""The JSON Schemas in schema/ say what the parser's key table says (format/src/keys.cpp).

For templates and scenes: the same keys (JSON-pointer patterns, "*" for array items), and
for each the same type, presence (required / defaulted / optional), default, range and
vector length. The table comes from `cloudbake_format_table`, built from the table itself.

    test_schema_table.py --table-tool build/format/cloudbake_format_table --schema-dir schema
"""
import argparse
import json
import math
import os
import subprocess
import sys
import unittest

ARGS = None


def resolve_ref(root, node):
    """The schema of a property with its $ref followed; the property's own keywords win."""
    while "$ref" in node:
        ref = node["$ref"]
        assert ref.startswith("#/$defs/"), ref
        target = root["$defs"][ref[len("#/$defs/"):]]
        merged = dict(target)
        merged.update({k: v for k, v in node.items() if k != "$ref"})
        node = merged
    return node


def number_range(s):
    """(min, max, min_open, max_open) of a numeric schema; None where unbounded."""
    lo, lo_open = s.get("minimum"), False
    if "exclusiveMinimum" in s:
        lo, lo_open = s["exclusiveMinimum"], True
    hi, hi_open = s.get("maximum"), False
    if "exclusiveMaximum" in s:
        hi, hi_open = s["exclusiveMaximum"], True
    return lo, hi, lo_open, hi_open


def schema_keys(root):
    """The schema as a list of table-like entries."""
    out = []

    def walk(obj_schema, prefix):
        required = set(obj_schema.get("required", []))
        for name, prop in obj_schema.get("properties", {}).items():
            s = resolve_ref(root, prop)
            pointer = prefix + "/" + name
            e = {"pointer": pointer, "integral": False}
            if name in required:
                e["presence"] = "required"
            elif "default" in s:
                e["presence"] = "defaulted"
                e["default"] = s["default"]
            else:
                e["presence"] = "optional"
            if "const" in s:
                e.update(type="integer", integral=True, min=s["const"], max=s["const"], min_open=False, max_open=False)
            elif "enum" in s:
                e.update(type="enum", choices=list(s["enum"]))
            elif s.get("type") in ("number", "integer"):
                lo, hi, lo_open, hi_open = number_range(s)
                e.update(type=s["type"], integral=s["type"] == "integer", min=lo, max=hi, min_open=lo_open, max_open=hi_open)
            elif s.get("type") == "string":
                e.update(type="string")
            elif s.get("type") == "boolean":
                e.update(type="boolean")
            elif s.get("type") == "object":
                e.update(type="object")
                out.append(e)
                walk(s, pointer)
                continue
            elif s.get("type") == "array":
                items = resolve_ref(root, s["items"])
                if items.get("type") == "object":
                    e.update(type="array", integral=False, min=s.get("minItems", 0), max=s.get("maxItems"),
                             min_open=False, max_open=False)
                    out.append(e)
                    item = {"pointer": pointer + "/*", "type": "object", "presence": "optional", "integral": False}
                    out.append(item)
                    walk(items, pointer + "/*")
                    continue
                if items.get("type") == "string":  # a list of file names: the items are one string key
                    e.update(type="array", integral=False, min=s.get("minItems", 0), max=s.get("maxItems"),
                             min_open=False, max_open=False)
                    out.append(e)
                    out.append({"pointer": pointer + "/*", "type": "string", "presence": "optional", "integral": False})
                    continue
                assert s.get("minItems") == s.get("maxItems"), pointer
                lo, hi, lo_open, hi_open = number_range(items)
                e.update(type="vector", components=s["minItems"], integral=items.get("type") == "integer",
                         min=lo, max=hi, min_open=lo_open, max_open=hi_open)
            else:
                raise AssertionError("%s: schema type not understood: %s" % (pointer, s))
            out.append(e)

    walk(root, "")
    return out


def same_number(a, b):
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)


class SchemaAgreesWithTable(unittest.TestCase):
    def check(self, kind):
        with open(os.path.join(ARGS.schema_dir, kind + ".schema.json"), encoding="utf-8") as f:
            root = json.load(f)
        table = json.loads(subprocess.run([ARGS.table_tool, kind], check=True, capture_output=True, text=True).stdout)
        from_schema = {e["pointer"]: e for e in schema_keys(root)}
        from_table = {e["pointer"]: e for e in table}
        self.assertEqual(sorted(from_schema), sorted(from_table), "%s: the schema and the table list different keys" % kind)
        for pointer, t in from_table.items():
            s = from_schema[pointer]
            with self.subTest(kind=kind, key=pointer):
                self.assertEqual(s["type"], t["type"], "type")
                self.assertEqual(s["presence"], t["presence"], "required / defaulted / optional")
                self.assertEqual(s.get("components"), t.get("components"), "vector length")
                self.assertEqual(s["integral"], t["integral"], "integer or number")
                self.assertEqual(s.get("choices"), t.get("choices"), "enum values")
                for bound in ("min", "max"):
                    if bound in t or bound in s:
                        self.assertTrue(same_number(s.get(bound), t.get(bound)),
                                        "%s: schema %s, table %s" % (bound, s.get(bound), t.get(bound)))
                for flag in ("min_open", "max_open"):
                    if flag in t:
                        self.assertEqual(bool(s.get(flag)), t[flag], flag)
                if "default" in t or "default" in s:
                    sd, td = s.get("default"), t.get("default")
                    if isinstance(td, list):
                        self.assertEqual(len(sd), len(td), "default")
                        for a, b in zip(sd, td):
                            self.assertTrue(same_number(a, b), "default: schema %s, table %s" % (sd, td))
                    elif isinstance(td, bool) or isinstance(sd, bool):
                        self.assertIs(sd, td, "default: schema %s, table %s" % (sd, td))
                    elif isinstance(td, str):
                        self.assertEqual(sd, td, "default")
                    else:
                        self.assertTrue(same_number(sd, td), "default: schema %s, table %s" % (sd, td))

    def test_template(self):
        self.check("template")

    def test_scene(self):
        self.check("scene")


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--table-tool", required=True)
    p.add_argument("--schema-dir", required=True)
    ARGS, rest = p.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
