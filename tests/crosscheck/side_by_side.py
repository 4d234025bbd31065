#!/usr/bin/python3
"""Make docs/images/crosscheck_side_by_side.png: one cloud, one camera, rendered by
cloudrender, Blender (Cycles) and POV-Ray, composited left to right with oiiotool.

    /usr/bin/python3 tests/crosscheck/side_by_side.py --cloudbake build/bake/cloudbake \\
        --cloudrender build/render/cloudrender [--out docs/images/crosscheck_side_by_side.png]

With --masks-from DIR (the work folder of `crosscheck.py --keep`) it makes
docs/images/crosscheck_masks.png instead: for every cloud and view, the three alpha
channels as red (cloudrender), green (Blender) and blue (POV-Ray), so pixels covered by
all three are white and any disagreement shows in colour.

Not a test: it prints the commands it runs (docs/blender.md quotes them).
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"


def run(cmd, cwd=None):
    print("$ " + " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=cwd, check=True, stdout=subprocess.DEVNULL)


def masks(work, out):
    """Alpha channels of the three renderers as R, G, B; rows = clouds, columns = views."""
    tiles = []
    clouds = sorted({f.split("_")[0] for f in os.listdir(work) if f.endswith("_povray.png")})
    for cloud in clouds:
        for view in ("front", "oblique", "default"):
            stem = os.path.join(work, "%s_%s_" % (cloud, view))
            tile = stem + "masks.png"
            run(["oiiotool", stem + "cloudrender.png", "--ch", "A", stem + "blender.png",
                 "--ch", "A", "--chappend", stem + "povray.png", "--ch", "A", "--chappend",
                 "--chnames", "R,G,B", "-o", tile])
            tiles.append(tile)
    run(["oiiotool"] + tiles + ["--mosaic:pad=2", "3x%d" % len(clouds), "-d", "uint8",
                                "-o", out])
    print("wrote " + out)
    return 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cloudbake", required=True)
    ap.add_argument("--cloudrender", required=True)
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--povray", default="povray")
    ap.add_argument("--template", default=os.path.join(ROOT, "examples", "cumulus_humilis.json"))
    ap.add_argument("--voxel-size", default="16")
    ap.add_argument("--res", default="360x240")
    ap.add_argument("--blender-flags", default="", help="extra blender_render.py flags "
                    "(default none: its defaults are the docs' picture)")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "images",
                                                  "crosscheck_side_by_side.png"))
    ap.add_argument("--masks-from", help="crosscheck.py --keep work folder")
    a = ap.parse_args()
    if a.masks_from:
        return masks(a.masks_from, os.path.join(ROOT, "docs", "images", "crosscheck_masks.png"))
    w, h = a.res.split("x")
    tmp = tempfile.mkdtemp(prefix="side_by_side.")
    vdb = os.path.join(tmp, "cloud.vdb")
    run([a.cloudbake, a.template, "-o", vdb, "--voxel-size", a.voxel_size, "--quiet"])
    camera = ["--res", a.res, "--camera", "2600,2100,5200", "--look-at", "-60,1250,0",
              "--fov", "25"]
    run([a.cloudrender, vdb, "-o", os.path.join(tmp, "cloudrender.png"), "--quiet"] + camera)
    run([a.blender, "-b", "--factory-startup", "-P", os.path.join(ROOT, "python",
         "blender_render.py"), "--", vdb, os.path.join(tmp, "blender.png")] + a.blender_flags.split()
        + camera)
    run([a.cloudrender, vdb, "--export-pov", os.path.join(tmp, "cloud.pov"), "--quiet"] + camera)
    run([a.povray, "+Icloud.pov", "+Opovray.png", "+W" + w, "+H" + h, "-D", "-V"], cwd=tmp)
    tiles = []
    for name, label in (("cloudrender", "cloudrender"), ("blender", "Blender Cycles"),
                        ("povray", "POV-Ray")):
        src = os.path.join(tmp, name + ".png")
        tile = os.path.join(tmp, name + "_tile.png")
        cmd = ["oiiotool", src, "--ch", "R,G,B"]
        if os.path.exists(FONT):
            cmd += ["--text:x=8:y=22:size=16:color=1,1,1:font=" + FONT, label]
        run(cmd + ["-o", tile])
        tiles.append(tile)
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    run(["oiiotool"] + tiles + ["--mosaic:pad=4", "3x1", "-d", "uint8", "-o", a.out])
    shutil.rmtree(tmp)
    print("wrote " + a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
