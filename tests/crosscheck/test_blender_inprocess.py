#!/usr/bin/python3
"""The editor's preview bake through the cloudbake module inside Blender, and through the
executable when CLOUDBAKE_BLENDER_SUBPROCESS=1 forces it (blender_inprocess_checks.py).
    test_blender_inprocess.py --blender BLENDER --cloudbake CLOUDBAKE --work DIR
Exit 0 / 1, or 77 (CTest: skipped) without Blender.
"""
import argparse
import os
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--cloudbake", required=True)
    ap.add_argument("--work", required=True)
    a = ap.parse_args()
    if not shutil.which(a.blender):
        print("no blender: skipped")
        return 77
    shutil.rmtree(a.work, ignore_errors=True)
    os.makedirs(a.work)
    python_dir = os.path.normpath(os.path.join(HERE, "..", "..", "python"))
    p = subprocess.run([a.blender, "-b", "--factory-startup", "--python-exit-code", "1", "-P",
                        os.path.join(HERE, "blender_inprocess_checks.py"), "--", python_dir,
                        os.path.abspath(a.cloudbake), a.work],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, universal_newlines=True, timeout=300)
    print(p.stdout[-6000:])
    return 0 if p.returncode == 0 and " OK" in p.stdout.replace("\nOK", " OK") else 1


if __name__ == "__main__":
    sys.exit(main())
