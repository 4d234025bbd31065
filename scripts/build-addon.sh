#!/bin/sh
# Make dist/cloudbake_blender.zip (or the path given): the Blender add-on, installable
# from Edit > Preferences > Add-ons > Install... (the zip holds the folder
# cloudbake_blender/), with schema/scene.schema.json and schema/template.schema.json
# copied into that folder (scene_format.py reads them from there). Uses Python's
# zipfile, so it needs no `zip` program. Idempotent.
#   scripts/build-addon.sh [OUT.zip]
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
out="${1:-$root/dist/cloudbake_blender.zip}"
mkdir -p "$(dirname "$out")"
python3 - "$root/python" "$root/schema" "$out" <<'PY'
import os, sys, zipfile
src, schema, out = sys.argv[1], sys.argv[2], sys.argv[3]
tmp = out + ".tmp"


def add(z, path, name):
    # Fixed timestamps: the same sources give the same zip.
    info = zipfile.ZipInfo(name, (2020, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    with open(path, "rb") as fh:
        z.writestr(info, fh.read())


with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
    base = os.path.join(src, "cloudbake_blender")
    for folder, dirs, files in os.walk(base):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for f in sorted(files):
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                add(z, path, os.path.relpath(path, src))
    for kind in ("scene", "template"):
        add(z, os.path.join(schema, kind + ".schema.json"),
            "cloudbake_blender/%s.schema.json" % kind)
os.replace(tmp, out)
print("wrote %s (%d files)" % (out, len(zipfile.ZipFile(out).namelist())))
PY
