"""Shared pieces of the crosscheck tests (run by /usr/bin/python3 under CTest).

* main(options, argv): parse the test's own flags (an argparse parser built by
  `options`), leave the rest to unittest, run every TestCase of the calling module and
  exit 0 (all passed), 1 (a failure or error) or 77 (nothing failed but something was
  skipped, e.g. Blender or POV-Ray missing: CTest reports the test as Skipped through
  SKIP_RETURN_CODE 77). The parsed flags are in harness.args.
* on_success(callback): run `callback` after a run without failures (cleanup).
* need_program(path, what): the program's path, or unittest.SkipTest saying how to
  install it.
* read_image(path): an image as a float numpy array (height, width, channels), through
  OpenImageIO's Python bindings (Debian's python3-openimageio).
"""
import argparse
import os
import shutil
import sys
import unittest

SKIP = 77
args = argparse.Namespace()
_on_success = []


def on_success(callback):
    """Call `callback` after the run if every test passed (e.g. remove a work folder)."""
    _on_success.append(callback)


def need_program(path, what):
    """`path` if it names an executable (a path or a name on PATH), else SkipTest."""
    if path and os.path.isfile(path) and os.access(path, os.X_OK):
        return path
    found = shutil.which(path or what)
    if found:
        return found
    raise unittest.SkipTest("%s not found (%s); scripts/install-deps.sh installs it"
                            % (what, path))


def read_image(path):
    """(height, width, channels) float32 array in [0, 1] of a PNG/EXR file."""
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(path)
    if buf.has_error:
        raise OSError("%s: %s" % (path, buf.geterror()))
    pixels = buf.get_pixels(oiio.FLOAT)
    if pixels is None or buf.has_error:
        raise OSError("%s: cannot read pixels: %s" % (path, buf.geterror()))
    return pixels


def main(options=None, argv=None):
    """Run the calling module's TestCases; exit 0 / 1 / 77 (see the module docstring)."""
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(add_help=False)
    if options:
        options(parser)
    ns, rest = parser.parse_known_args(argv)
    vars(args).update(vars(ns))
    program = unittest.main(module="__main__", argv=[sys.argv[0]] + rest, exit=False,
                            verbosity=2)
    result = program.result
    if not result.wasSuccessful():
        sys.exit(1)
    for callback in _on_success:
        callback()
    if result.skipped:
        print("skipped: " + "; ".join("%s: %s" % (t.id(), why) for t, why in result.skipped))
        sys.exit(SKIP)
    sys.exit(0)
