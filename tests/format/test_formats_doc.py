#!/usr/bin/python3
"""docs/FORMATS.md documents every key of the format's key table (format/src/keys.cpp),
with the table's type, range and default, and no key the table does not have.

    test_formats_doc.py --table build/format/cloudbake_format_table --doc docs/FORMATS.md

The key tables of FORMATS.md follow a `<!-- keys: template -->` or `<!-- keys: scene -->`
marker (until the next marker or `<!-- /keys -->`); each row is

    | `/json/pointer` | type | range | default | meaning |

A failure names the key and prints the row the table expects (its first four cells), so a
new key's row can be pasted and given a meaning.
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None


def short(v):
    """A range end as FORMATS.md writes it: 1e-6, 0.9, 1e12, 65536, 1048576 (an integer that
    six digits would round is written whole)."""
    if v == int(v) and (abs(v) < 1e6 or float("%.6g" % v) != v):
        return str(int(v))
    s = "%.6g" % v
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m.group(1) == "-" else "") + m.group(2), s)


def type_text(k):
    t = k["type"]
    if t == "vector":
        return "%d %s" % (k["components"], "integers" if k["integral"] else "numbers")
    return t


def range_text(k):
    t = k["type"]
    if t in ("string", "object"):
        return "—"
    if t == "enum":
        return ", ".join(k["choices"])
    lo, hi = k.get("min"), k.get("max")
    if t == "array":
        return "%s–%s items" % (short(lo), short(hi))
    if lo is not None and hi is not None:
        if lo == hi:
            return short(lo)
        return "%s%s, %s%s" % ("(" if k["min_open"] else "[", short(lo), short(hi), ")" if k["max_open"] else "]")
    if lo is not None:
        return ("> " if k["min_open"] else "≥ ") + short(lo)
    if hi is not None:
        return ("< " if k["max_open"] else "≤ ") + short(hi)
    return "any"


def default_text(k):
    if k["presence"] == "required":
        return "required"
    if "default" in k:
        return json.dumps(k["default"])
    return "(absent: …)"


def cells(line):
    # Split a Markdown table row at unescaped pipes; strip code marks.
    parts = re.split(r"(?<!\\)\|", line.strip())[1:-1]
    return [p.strip().replace("`", "").replace("\\|", "|") for p in parts]


def doc_rows(path):
    """{kind: {pointer: [cells]}} of the key tables, and rows seen twice."""
    rows = {"template": {}, "scene": {}}
    twice = []
    kind = None
    for line in open(path, encoding="utf-8"):
        m = re.match(r"\s*<!--\s*keys:\s*(\w+)\s*-->", line)
        if m:
            kind = m.group(1)
            continue
        if re.match(r"\s*<!--\s*/keys\s*-->", line):
            kind = None
            continue
        if kind and line.startswith("| `/"):
            c = cells(line)
            if c[0] in rows[kind]:
                twice.append((kind, c[0]))
            rows[kind][c[0]] = c
    return rows, twice


def same_default(doc_cell, key):
    if key["presence"] == "required":
        return doc_cell == "required"
    if "default" not in key:
        return doc_cell != "required" and doc_cell != ""
    try:
        got = json.loads(doc_cell)
    except ValueError:
        return False
    want = key["default"]
    if isinstance(want, str) or isinstance(got, str):
        return got == want
    want = want if isinstance(want, list) else [want]
    got = got if isinstance(got, list) else [got]
    return len(got) == len(want) and all(
        isinstance(g, (int, float)) and math.isclose(g, w, rel_tol=1e-12, abs_tol=0) for g, w in zip(got, want))


class FormatsDoc(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tables = {kind: json.loads(subprocess.run([ARGS.table, kind], check=True, capture_output=True,
                                                      text=True).stdout) for kind in ("template", "scene")}
        cls.rows, cls.twice = doc_rows(ARGS.doc)

    def check(self, kind):
        rows = self.rows[kind]
        self.assertTrue(rows, "no `<!-- keys: %s -->` table in %s" % (kind, ARGS.doc))
        for key in self.tables[kind]:
            p = key["pointer"]
            expected = "| `%s` | %s | %s | %s |" % (p, type_text(key), range_text(key), default_text(key))
            with self.subTest(kind=kind, key=p):
                self.assertTrue(p in rows, "%s key %s is not documented; its row starts\n  %s" % (kind, p, expected))
                c = rows[p]
                self.assertGreaterEqual(len(c), 5, "row of %s needs 5 cells: key, type, range, default, meaning" % p)
                self.assertEqual(c[1], type_text(key), "type of %s; expected row\n  %s" % (p, expected))
                self.assertEqual(c[2], range_text(key), "range of %s; expected row\n  %s" % (p, expected))
                self.assertTrue(same_default(c[3], key), "default of %s: found %r; expected row\n  %s" % (p, c[3], expected))
                self.assertTrue(c[4], "%s has no meaning" % p)
        table_keys = {k["pointer"] for k in self.tables[kind]}
        self.assertEqual(sorted(set(rows) - table_keys), [], "%s keys documented but not in the table" % kind)

    def test_template(self):
        self.check("template")

    def test_scene(self):
        self.check("scene")

    def test_each_key_once(self):
        self.assertEqual(self.twice, [], "keys documented twice")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", required=True, help="the cloudbake_format_table executable")
    ap.add_argument("--doc", required=True, help="docs/FORMATS.md")
    ARGS, rest = ap.parse_known_args()
    sys.exit(ctest_unittest.main(rest))
