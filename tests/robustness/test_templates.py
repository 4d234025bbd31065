#!/usr/bin/python3
"""Bad templates, scenes and flags are refused with exit 2 and a located message.

Each case writes one file, runs `cloudbake FILE -o OUT/cloud.vdb` and checks:
  - exit status (2, or the listed alternatives where another kind is also right: docs/FORMATS.md, "Exit codes"),
  - stderr starts with "cloudbake:", names FILE:LINE:COLUMN at the expected position
    (a '§' marker in the case's text; several markers = any of them),
  - the JSON pointer of the field, and "found"/"expected" for wrong values,
  - the output folder is empty afterwards: no output file and no temporary file.
"""
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import robust  # noqa: E402

BASE = """{
  "cloudbake": 1,
  "name": "robust",
  "voxel_size": 20.0,
  "density_scale": 1.0,
  "noise": { "seed": 0, "space": "ellipsoid", "scale": 1.0, "octaves": 0 },
  "threshold": { "boundary": 0.6, "falloff": 2.0 },
  "ellipsoids": [
    { "center": [0, 1200, 0], "radii": [700, 350, 500] },
    { "center": [350, 1400, 100], "radii": [400, 300, 350] }
  ]
}
"""

SCENE = """{
  "cloudbake": 1,
  "name": "robust scene",
  "clouds": [
    { "template": "t.json", "translate": [0, 0, 0], "scale": 1.0, "rotate_y": 0.0, "seed": 1 }
  ]
}
"""

MARK = "§"


def sub(text, old, new, count=1):
    assert old in text, old
    return text.replace(old, new, count)


def positions(data):
    """Strip '§' markers; return (bytes, [(line, col)]) with 1-based byte columns."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    mark = MARK.encode("utf-8")
    out, locs = b"", []
    parts = raw.split(mark)
    for i, part in enumerate(parts):
        out += part
        if i < len(parts) - 1:
            line = out.count(b"\n") + 1
            col = len(out) - (out.rfind(b"\n") + 1) + 1
            locs.append((line, col))
    return out, locs


def eof_position(raw):
    line = raw.count(b"\n") + 1
    return line, len(raw) - (raw.rfind(b"\n") + 1) + 1


class Case:
    def __init__(self, name, data, pointer=None, words=(), codes=(2,), regex=(), kind="template",
                 located=True, extra_args=(), files=None):
        self.name, self.pointer, self.words, self.codes = name, pointer, words, codes
        self.regex, self.kind, self.located, self.extra_args = regex, kind, located, extra_args
        self.raw, self.locs = positions(data)
        self.files = files or {}


def template_cases():
    c = []
    # --- syntax --------------------------------------------------------------------
    c.append(Case("empty file", MARK, words=["empty"]))
    c.append(Case("whitespace only", "  \n\n" + MARK, words=["empty"]))
    base = BASE.rstrip().encode()
    for k in sorted({1, 10, 25, len(base) // 3, len(base) // 2, 2 * len(base) // 3, len(base) - 3, len(base) - 1}):
        cut = base[:k]
        line, col = eof_position(cut)
        case = Case("truncated at byte %d of %d" % (k, len(base)), cut, regex=[r"(?i)truncat|end of (file|input)"])
        case.locs = [(line, col)]
        c.append(case)
    c.append(Case("trailing comma in object",
                  sub(BASE, '350] }\n  ]\n}', '350] }\n  ],\n' + MARK + '}'), words=["comma"]))
    c.append(Case("trailing comma in array",
                  sub(BASE, '350] }\n  ]', '350] },\n  ' + MARK + ']'), words=["comma"]))
    c.append(Case("trailing comma in vec3",
                  sub(BASE, '[700, 350, 500]', '[700, 350, 500, ' + MARK + ']'), words=["comma"]))
    c.append(Case("UTF-8 byte-order mark", b"\xef\xbb\xbf" + BASE.encode(), regex=[r"(?i)byte.order mark|BOM"]))
    c[-1].locs = [(1, 1)]
    c.append(Case("UTF-16 file", b"\xff\xfe" + BASE.encode("utf-16-le"), regex=[r"(?i)UTF-16|byte.order|BOM"]))
    c[-1].locs = [(1, 1)]
    c.append(Case("invalid UTF-8 in a string", sub(BASE, '"robust"', '"rob' + MARK + '\udcff' + 'ust"')
                  .encode("utf-8", "surrogateescape"), pointer="/name", words=["UTF-8"]))
    c.append(Case("overlong UTF-8 in a string", sub(BASE, '"robust"', '"rob' + MARK + '\udcc0\udcaf' + 'ust"')
                  .encode("utf-8", "surrogateescape"), pointer="/name", words=["UTF-8"]))
    c.append(Case("UTF-8 encoded surrogate", sub(BASE, '"robust"', '"rob' + MARK + '\udced\udca0\udc80' + 'ust"')
                  .encode("utf-8", "surrogateescape"), pointer="/name", words=["UTF-8"]))
    c.append(Case("invalid UTF-8 between tokens", sub(BASE, '"name"', MARK + '\udcc3"name"')
                  .encode("utf-8", "surrogateescape"), words=["expected"]))
    c.append(Case("NUL byte in a string", sub(BASE, '"robust"', '"rob' + MARK + '\x00ust"'), pointer="/name",
                  words=["control character"]))
    c.append(Case("duplicate key", sub(BASE, '"density_scale"', MARK + '"voxel_size": 10.0,\n  "density_scale"'),
                  pointer="/voxel_size", words=["duplicate"]))
    c.append(Case("duplicate nested key", sub(BASE, '"seed": 0,', '"seed": 0, ' + MARK + '"seed": 1,'),
                  pointer="/noise/seed", words=["duplicate"]))
    c.append(Case("number 1e400", sub(BASE, '"voxel_size": 20.0', '"voxel_size": ' + MARK + '1e400'),
                  pointer="/voxel_size", words=["1e400", "finite"]))
    c.append(Case("number -1e400", sub(BASE, '"density_scale": 1.0', '"density_scale": ' + MARK + '-1e400'),
                  pointer="/density_scale", words=["finite"]))
    c.append(Case("1e400 in a vector", sub(BASE, '[0, 1200, 0]', '[0, ' + MARK + '1e400, 0]'),
                  pointer="/ellipsoids/0/center/1", words=["finite"]))
    c.append(Case("NaN literal", sub(BASE, '[700, 350, 500]', '[' + MARK + 'NaN, 350, 500]'),
                  pointer="/ellipsoids/0/radii/0", words=["NaN", "finite"]))
    c.append(Case("Infinity literal", sub(BASE, '"falloff": 2.0', '"falloff": ' + MARK + 'Infinity'),
                  pointer="/threshold/falloff", words=["finite"]))
    c.append(Case("-Infinity literal", sub(BASE, '"boundary": 0.6', '"boundary": ' + MARK + '-' + MARK + 'Infinity'),
                  pointer="/threshold/boundary",
                  words=["expected"]))
    c.append(Case("nesting 100000 deep", "[" * 100000, words=["nesting"], located=False))
    c.append(Case("top-level array", MARK + "[1, 2]", words=["expected an object"]))
    c.append(Case("top-level null", MARK + "null", words=["expected an object"]))
    # --- fields ----------------------------------------------------------------------
    c.append(Case("unknown key (typo)", sub(BASE, '"voxel_size"', MARK + '"voxel_sise"'),
                  pointer="/voxel_sise", words=['did you mean "voxel_size"']))
    c.append(Case("unknown nested key", sub(BASE, '"seed": 0', MARK + '"sed": 0'),
                  pointer="/noise/sed", words=['did you mean "seed"']))
    c.append(Case("unknown key in ellipsoid", sub(BASE, '"center": [350', MARK + '"centre": [350'),
                  pointer="/ellipsoids/1/centre", words=['did you mean "center"']))
    c.append(Case("unknown key far from any", sub(BASE, '"name"', MARK + '"colour": [1, 1, 1],\n  "name"'),
                  pointer="/colour", words=["unknown"]))
    c.append(Case("wrong type: string voxel_size", sub(BASE, '20.0', MARK + '"20"'),
                  pointer="/voxel_size", words=["found", "expected", "number"]))
    c.append(Case("wrong type: number name", sub(BASE, '"robust"', MARK + '5'),
                  pointer="/name", words=["found", "expected", "string"]))
    c.append(Case("wrong type: noise not an object",
                  sub(BASE, '{ "seed": 0, "space": "ellipsoid", "scale": 1.0, "octaves": 0 }', MARK + '"abc"'),
                  pointer="/noise", words=["found", "expected", "object"]))
    c.append(Case("wrong type: ellipsoids an object",
                  BASE[:BASE.index('"ellipsoids": [')] + '"ellipsoids": ' + MARK + '{}\n}\n',
                  pointer="/ellipsoids", words=["found", "expected", "array"]))
    c.append(Case("wrong type: ellipsoid a number",
                  sub(BASE, '{ "center": [0, 1200, 0], "radii": [700, 350, 500] }', MARK + '5'),
                  pointer="/ellipsoids/0", words=["found", "expected", "object"]))
    c.append(Case("wrong type: string in vector", sub(BASE, '[0, 1200, 0]', '[0, ' + MARK + '"1200", 0]'),
                  pointer="/ellipsoids/0/center/1", words=["found", "expected", "number"]))
    c.append(Case("wrong length: 2-vector center", sub(BASE, '[0, 1200, 0]', MARK + '[0, 1200]'),
                  pointer="/ellipsoids/0/center", words=["found", "expected", "3"]))
    c.append(Case("wrong type: scalar radii", sub(BASE, '[700, 350, 500]', MARK + '700'),
                  pointer="/ellipsoids/0/radii", words=["found", "expected"]))
    c.append(Case("wrong type: fractional seed", sub(BASE, '"seed": 0', '"seed": ' + MARK + '1.5'),
                  pointer="/noise/seed", words=["found", "expected", "integer"]))
    c.append(Case("wrong value: noise space", sub(BASE, '"ellipsoid"', MARK + '"cube"'),
                  pointer="/noise/space", words=["found", "expected", "ellipsoid", "world"]))
    c.append(Case("wrong value: negative octaves", sub(BASE, '"octaves": 0', '"octaves": ' + MARK + '-1'),
                  pointer="/noise/octaves", words=["found", "expected"]))
    c.append(Case("wrong type: boolean version", sub(BASE, '"cloudbake": 1', '"cloudbake": ' + MARK + 'true'),
                  pointer="/cloudbake", words=["found", "expected"]))
    c.append(Case("missing version", sub(BASE, '  "cloudbake": 1,\n', '').replace('{', MARK + '{', 1),
                  words=["missing", "cloudbake"]))
    c.append(Case("missing ellipsoids (neither template nor scene)",
                  BASE[:BASE.index(',\n  "ellipsoids"')].replace('{', MARK + '{', 1) + '\n}\n',
                  words=["ellipsoids"]))
    c.append(Case("missing center", sub(BASE, '{ "center": [0, 1200, 0], "radii"', MARK + '{ "radii"'),
                  pointer="/ellipsoids/0", words=["missing", "center"]))
    c.append(Case("missing radii", sub(BASE, '{ "center": [350, 1400, 100], "radii": [400, 300, 350] }',
                                       MARK + '{ "center": [350, 1400, 100] }'),
                  pointer="/ellipsoids/1", words=["missing", "radii"]))
    c.append(Case("unknown format version 2", sub(BASE, '"cloudbake": 1', '"cloudbake": ' + MARK + '2'),
                  pointer="/cloudbake", words=["found", "expected", "1"]))
    c.append(Case("unknown format version 0", sub(BASE, '"cloudbake": 1', '"cloudbake": ' + MARK + '0'),
                  pointer="/cloudbake", words=["found", "expected"]))
    c.append(Case("version as a string", sub(BASE, '"cloudbake": 1', '"cloudbake": ' + MARK + '"1"'),
                  pointer="/cloudbake", words=["found", "expected"]))
    c.append(Case("voxel_size 0", sub(BASE, '20.0', MARK + '0'), pointer="/voxel_size",
                  words=["found", "expected"]))
    c.append(Case("voxel_size -0.0", sub(BASE, '20.0', MARK + '-0.0'), pointer="/voxel_size",
                  words=["found", "expected"]))
    c.append(Case("voxel_size negative", sub(BASE, '20.0', MARK + '-10'), pointer="/voxel_size",
                  words=["found", "expected"]))
    # 1e-300 is > 0: refused either by the range check (2) or by the voxel estimate (4).
    c.append(Case("voxel_size 1e-300", sub(BASE, '20.0', MARK + '1e-300'), codes=(2, 4),
                  words=["voxel"], located=None))
    c.append(Case("voxel_size 1e-320 (denormal)", sub(BASE, '20.0', MARK + '1e-320'), codes=(2, 4),
                  words=["voxel"], located=None))
    c.append(Case("empty ellipsoid list",
                  BASE[:BASE.index('"ellipsoids": [')] + '"ellipsoids": ' + MARK + '[]\n}\n',
                  pointer="/ellipsoids", words=["expected"]))
    c.append(Case("radius 0", sub(BASE, '[700, 350, 500]', '[700, ' + MARK + '0, 500]'),
                  pointer="/ellipsoids/0/radii/1", words=["found", "expected"]))
    c.append(Case("radius negative", sub(BASE, '[400, 300, 350]', '[400, 300, ' + MARK + '-350]'),
                  pointer="/ellipsoids/1/radii/2", words=["found", "expected"]))
    c.append(Case("density_scale negative", sub(BASE, '"density_scale": 1.0', '"density_scale": ' + MARK + '-1'),
                  pointer="/density_scale", words=["found", "expected"]))
    c.append(Case("variation: unknown key",
                  sub(BASE, '\n  ]\n}', '\n  ],\n  "variation": { "seed": 1, ' + MARK + '"positon": 0.5 }\n}'),
                  pointer="/variation/positon", words=['did you mean "position"']))
    return c


def scene_cases():
    t = BASE
    c = []
    c.append(Case("scene: unknown key in cloud", sub(SCENE, '"template"', MARK + '"tempalte"'), kind="scene",
                  pointer="/clouds/0/tempalte", words=['did you mean "template"'], files={"t.json": t}))
    c.append(Case("scene: missing template file", sub(SCENE, '"t.json"', MARK + '"missing.json"'), kind="scene",
                  codes=(2, 3), words=["missing.json"], located=None, files={}))
    bad, locs = positions(sub(BASE, '"voxel_size"', MARK + '"voxel_sise"'))
    c.append(Case("scene: template with an error", SCENE, kind="scene", pointer="/voxel_sise",
                  words=["bad_t.json", 'did you mean "voxel_size"'], files={"bad_t.json": bad}))
    c[-1].raw = c[-1].raw.replace(b'"t.json"', b'"bad_t.json"')
    c[-1].inner = ("bad_t.json", locs)
    c.append(Case("scene: empty clouds and no fields",
                  sub(SCENE, SCENE[SCENE.index('[\n'):SCENE.index(']\n}') + 1], MARK + '[]').replace('{', MARK + '{', 1),
                  kind="scene", words=["clouds", "expected"], files={"t.json": t}))
    c.append(Case("scene: scale 0", sub(SCENE, '"scale": 1.0', '"scale": ' + MARK + '0'), kind="scene",
                  pointer="/clouds/0/scale", words=["found", "expected"], files={"t.json": t}))
    c.append(Case("scene: translate wrong type", sub(SCENE, '[0, 0, 0]', MARK + '"up"'), kind="scene",
                  pointer="/clouds/0/translate", words=["found", "expected"], files={"t.json": t}))
    c.append(Case("scene: translate 1e400", sub(SCENE, '[0, 0, 0]', '[' + MARK + '1e400, 0, 0]'), kind="scene",
                  pointer="/clouds/0/translate/0", words=["finite"], files={"t.json": t}))
    c.append(Case("scene: rotate_y NaN", sub(SCENE, '"rotate_y": 0.0', '"rotate_y": ' + MARK + 'NaN'),
                  kind="scene", pointer="/clouds/0/rotate_y", words=["finite"], files={"t.json": t}))
    field = ('"fields": [ { "template": "t.json", "count": 3, "area": { "min": [-8000, -8000], '
             '"max": [8000, 8000] }, "altitude": 0.0, "min_spacing": 2000.0, "seed": 7 } ]')
    fscene = '{\n  "cloudbake": 1,\n  "name": "field",\n  ' + field + '\n}\n'
    c.append(Case("field: negative count", sub(fscene, '"count": 3', '"count": ' + MARK + '-1'), kind="scene",
                  pointer="/fields/0/count", words=["found", "expected"], files={"t.json": t}))
    c.append(Case("field: fractional count", sub(fscene, '"count": 3', '"count": ' + MARK + '2.5'), kind="scene",
                  pointer="/fields/0/count", words=["found", "expected"], files={"t.json": t}))
    c.append(Case("field: area min > max", sub(fscene, '"min": [-8000, -8000]', '"min": [9000, 9000]'),
                  kind="scene", pointer="/fields/0/area", words=["expected"], located=None, files={"t.json": t}))
    c.append(Case("field: negative spacing", sub(fscene, '"min_spacing": 2000.0', '"min_spacing": ' + MARK + '-1'),
                  kind="scene", pointer="/fields/0/min_spacing", words=["found", "expected"], files={"t.json": t}))
    c.append(Case("field: unknown key", sub(fscene, '"altitude"', MARK + '"altitdue"'), kind="scene",
                  pointer="/fields/0/altitdue", words=['did you mean "altitude"'], files={"t.json": t}))
    c.append(Case("scene uses itself as template", sub(SCENE, '"t.json"', '"self.json"'), kind="scene",
                  words=["self.json"], located=None, files={}))
    c[-1].self_name = "self.json"
    both = sub(BASE, '"ellipsoids"', '"clouds": [ { "template": "t.json" } ],\n  "ellipsoids"')
    c.append(Case("both ellipsoids and clouds", both, words=["clouds", "ellipsoids"], located=None,
                  files={"t.json": t}))
    c.append(Case("scene: wrong type in camera (read by cloudrender, must still be JSON)",
                  sub(SCENE, '"clouds"', '"camera": { "fov": 30, ' + MARK + '"fov": 40 },\n  "clouds"'),
                  kind="scene", words=["duplicate"], files={"t.json": t}))
    return c


def usage_cases(tpl):
    """(name, args, codes, words): flag errors, checked before any work."""
    return [
        ("no arguments", [], (2,), []),
        ("unknown flag", [tpl, "-o", "OUT/c.vdb", "--frobnicate"], (2,), ["frobnicate"]),
        ("-o without a value", [tpl, "-o"], (2,), []),
        ("no -o", [tpl], (2,), []),
        ("--threads -1", [tpl, "-o", "OUT/c.vdb", "--threads", "-1"], (2,), ["threads"]),
        ("--threads abc", [tpl, "-o", "OUT/c.vdb", "--threads", "abc"], (2,), ["threads"]),
        ("--voxel-size 0", [tpl, "-o", "OUT/c.vdb", "--voxel-size", "0"], (2,), ["voxel"]),
        ("--voxel-size -5", [tpl, "-o", "OUT/c.vdb", "--voxel-size", "-5"], (2,), ["voxel"]),
        ("--voxel-size nan", [tpl, "-o", "OUT/c.vdb", "--voxel-size", "nan"], (2,), ["voxel"]),
        ("--voxel-size inf", [tpl, "-o", "OUT/c.vdb", "--voxel-size", "inf"], (2,), ["voxel"]),
        ("--voxel-size 1e-300", [tpl, "-o", "OUT/c.vdb", "--voxel-size", "1e-300"], (2, 4), ["voxel"]),
        ("--voxel-size abc", [tpl, "-o", "OUT/c.vdb", "--voxel-size", "abc"], (2,), ["voxel"]),
        ("--seed abc", [tpl, "-o", "OUT/c.vdb", "--seed", "abc"], (2,), ["seed"]),
        ("--seed 1e30", [tpl, "-o", "OUT/c.vdb", "--seed", "1000000000000000000000000000000"], (2,), ["seed"]),
        ("--max-voxels -1", [tpl, "-o", "OUT/c.vdb", "--max-voxels", "-1"], (2,), ["max-voxels"]),
        ("--max-voxels abc", [tpl, "-o", "OUT/c.vdb", "--max-voxels", "abc"], (2,), ["max-voxels"]),
        ("unknown output extension", [tpl, "-o", "OUT/c.txt"], (2,), [".txt"]),
        ("input file missing", ["IN/nope.json", "-o", "OUT/c.vdb"], (3,), ["nope.json"]),
        ("input is a folder", ["IN", "-o", "OUT/c.vdb"], (3,), ["IN"]),
    ]


class Templates(robust.RobustCase):
    title = "templates, scenes and flags"
    scratch_prefix = "robust-templates-"

    def test_refused_with_a_located_message(self):
        args, scratch = self.args, self.scratch
        self.need("cloudbake")
        out = scratch.sub("out")
        for i, case in enumerate(template_cases() + scene_cases()):
            if not self.wanted(case.name):
                continue
            with self.case(case.name):
                folder = scratch.sub("in%03d" % i)
                fname = getattr(case, "self_name", "%s.json" % re.sub(r"[^a-z0-9]+", "_", case.name.lower()).strip("_"))
                path = os.path.join(folder, fname)
                with open(path, "wb") as f:
                    f.write(case.raw)
                for n, data in case.files.items():
                    with open(os.path.join(folder, n), "wb" if isinstance(data, bytes) else "w") as f:
                        f.write(data)
                r = robust.run([args.cloudbake, path, "-o", os.path.join(out, "cloud.vdb")] + list(case.extra_args),
                               timeout=120 if args.sanitized else 60)
                problems = robust.check_error(r, case.codes, "cloudbake", case.words, case.regex)
                named = inner = None
                if getattr(case, "inner", None):
                    named, locs = case.inner
                else:
                    named, locs = fname, case.locs
                found = re.findall(r"(\S*%s):(\d+):(\d+):" % re.escape(named), r.err)
                if case.located is not False:
                    if not found and case.located is not None:
                        problems.append("no %s:LINE:COLUMN in the message" % named)
                    elif locs and found:
                        got = {(int(a), int(b)) for _, a, b in found}
                        if not got & set(locs):
                            problems.append("position %s, expected %s" % (
                                ",".join("%d:%d" % g for g in sorted(got)), " or ".join("%d:%d" % l for l in locs)))
                # The pointer of the field, or of a value inside it ("/fields/0/area/max").
                if case.pointer and not re.search(r"(^|[\s'\"])%s(/\S*)?[:'\"]" % re.escape(case.pointer), r.err):
                    problems.append("no JSON pointer %s" % case.pointer)
                left = robust.listing(out)
                if left:
                    problems.append("left in output folder: %s" % left)
                    for n in left:
                        os.unlink(os.path.join(out, n))
                self.add(case.name, r, problems, files_left=",".join(left) or "none")

        # Flags: usage errors before any work.
        tpl = scratch.write("IN/t.json", BASE)
        for name, argv, codes, words in usage_cases(tpl):
            if not self.wanted(name):
                continue
            with self.case("flags: " + name):
                argv = [a.replace("OUT/", out + "/") if isinstance(a, str) else a for a in argv]
                argv = [os.path.join(scratch.path, a) if a.startswith("IN") else a for a in argv]
                r = robust.run([args.cloudbake] + argv, timeout=60)
                problems = robust.check_error(r, codes, "cloudbake", words)
                left = robust.listing(out)
                if left:
                    problems.append("left in output folder: %s" % left)
                    for n in left:
                        os.unlink(os.path.join(out, n))
                self.add("flags: " + name, r, problems, files_left=",".join(left) or "none")


if __name__ == "__main__":
    robust.main()
