#!/bin/sh
# Make dist/cloudbake_blender.zip (or the path given): the Blender add-on, installable
# from Edit > Preferences > Add-ons > Install... (the zip holds the folder
# cloudbake_blender/). Uses Python's zipfile, so it needs no `zip` program. Idempotent.
#   scripts/build-addon.sh [OUT.zip]
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
out="${1:-$root/dist/cloudbake_blender.zip}"
mkdir -p "$(dirname "$out")"
python3 - "$root/python" "$out" <<'PY'
import os, sys, zipfile
src, out = sys.argv[1], sys.argv[2]
tmp = out + ".tmp"
with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
    base = os.path.join(src, "cloudbake_blender")
    for folder, dirs, files in os.walk(base):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for f in sorted(files):
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                # Fixed timestamps: the same sources give the same zip.
                info = zipfile.ZipInfo(os.path.relpath(path, src), (2020, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                with open(path, "rb") as fh:
                    z.writestr(info, fh.read())
os.replace(tmp, out)
print("wrote %s (%d files)" % (out, len(zipfile.ZipFile(out).namelist())))
PY
