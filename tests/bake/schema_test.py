#!/usr/bin/python3
"""Every example validates against its JSON Schema (draft 2020-12), and the schemas refuse
what cloudbake refuses (so this test can fail).

usage: schema_test.py SCHEMA_DIR EXAMPLES_DIR
"""
import copy
import json
import os
import sys

import jsonschema

schema_dir, examples = sys.argv[1], sys.argv[2]
schemas = {}
for kind in ("template", "scene"):
    s = json.load(open(os.path.join(schema_dir, f"{kind}.schema.json")))
    jsonschema.Draft202012Validator.check_schema(s)
    schemas[kind] = jsonschema.Draft202012Validator(s)


def kind_of(doc):
    return "template" if "ellipsoids" in doc or "meshes" in doc else "scene"


def errors(doc):
    return list(schemas[kind_of(doc)].iter_errors(doc))


failures = []
seen = {"template": 0, "scene": 0}
names = sorted(os.listdir(examples)) + sorted("thesis/" + n for n in os.listdir(os.path.join(examples, "thesis")))
for name in names:
    if not name.endswith(".json"):
        continue
    doc = json.load(open(os.path.join(examples, name)))
    seen[kind_of(doc)] += 1
    errs = errors(doc)
    if errs:
        failures.append(f"{name}: " + "; ".join(f"{'/'.join(map(str, e.path))}: {e.message}" for e in errs))
if seen["template"] < 3 or seen["scene"] < 3:
    failures.append(f"expected at least 3 templates and 3 scenes in examples/, found {seen}")

# Documents cloudbake refuses must fail the schema too.
tmpl = json.load(open(os.path.join(examples, "cumulus_humilis.json")))
scene = json.load(open(os.path.join(examples, "field_humilis.json")))


def mutated(doc, edit):
    d = copy.deepcopy(doc)
    edit(d)
    return d


bad = {
    "unknown key": mutated(tmpl, lambda d: d.update(voxelsize=3)),
    "version 2": mutated(tmpl, lambda d: d.update(cloudbake=2)),
    "zero voxel": mutated(tmpl, lambda d: d.update(voxel_size=0)),
    "empty ellipsoids": mutated(tmpl, lambda d: d.update(ellipsoids=[])),
    "zero radius": mutated(tmpl, lambda d: d["ellipsoids"][0].update(radii=[1, 0, 1])),
    "octaves 31": mutated(tmpl, lambda d: d["noise"].update(octaves=31)),
    "bad space": mutated(tmpl, lambda d: d["noise"].update(space="cube")),
    "variation radius 1": mutated(tmpl, lambda d: d["variation"].update(radius=1.0)),
    "scene without clouds": mutated(scene, lambda d: d.pop("fields")),
    "scene unknown key": mutated(scene, lambda d: d["fields"][0].update(cont=3)),
    "scene count 0": mutated(scene, lambda d: d["fields"][0].update(count=0)),
    "scene missing area": mutated(scene, lambda d: d["fields"][0].pop("area")),
}
for what, doc in bad.items():
    if not errors(doc):
        failures.append(f"schema accepts a document cloudbake refuses: {what}")

if failures:
    print("FAIL:\n  " + "\n  ".join(failures))
    sys.exit(1)
print(f"ok: {seen['template']} templates and {seen['scene']} scenes validate; {len(bad)} bad documents refused")
