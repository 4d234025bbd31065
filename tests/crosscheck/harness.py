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

What the light crosschecks (test_light_*.py) share, two renders of one cloud compared:
* light_options(parser): their common flags (the programs, the examples, --work, --res,
  --threads).
* g_of_u(u): the phase function's g of the thesis's u (eq. 3.14-3.15).
* downsample2(img), luminance(img): a 2x2 box filter; Rec. 709 luminance.
* compare_luminance(ours, theirs, min_pixels): inside the cloud (our alpha > 0.1), the mean
  luminance of both, their ratio and the per-pixel Pearson correlation.
* side_by_side(images, path): linear RGBA images over the sky, side by side as a PNG.
* write_table(path, header, rows, fmt): a Markdown table to stdout and `path`.
"""
import argparse
import math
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


LUMA = (0.2126, 0.7152, 0.0722)
SKY = [0.45, 0.58, 0.85]


def light_options(p):
    """The flags every light crosscheck takes."""
    p.add_argument("--cloudbake", required=True)
    p.add_argument("--cloudrender", required=True)
    p.add_argument("--blender", default="blender")
    p.add_argument("--python-dir", required=True)
    p.add_argument("--examples", required=True)
    p.add_argument("--work", required=True)
    p.add_argument("--res", type=lambda s: tuple(int(v) for v in s.split("x")), default=(160, 107))
    p.add_argument("--threads", type=int, default=2)


def g_of_u(u):
    """Taxen eq. 3.14-3.15 (as render/src/integrators/phase.cpp anisotropyFromU)."""
    x = 5 / 9 * u + 125 / 729 * u ** 3 + math.sqrt(64 / 27 - 325 / 243 * u * u + 1250 / 2187 * u ** 4)
    return 5 / 9 * u - (4 / 3 - 25 / 81 * u * u) * x ** (-1 / 3) + x ** (1 / 3)


def luminance(img):
    import numpy as np
    return img[..., :3] @ np.array(LUMA)


def downsample2(img):
    h, w = img.shape[0] // 2, img.shape[1] // 2
    return img[:2 * h, :2 * w].reshape(h, 2, w, 2, -1).mean(axis=(1, 3))


def compare_luminance(ours, theirs, min_pixels):
    """Rec. 709 luminance inside the cloud (ours' alpha > 0.1): a dict of pixels, ours and
    theirs (means), ratio (ours / theirs) and corr (per-pixel Pearson correlation).
    AssertionError if the images differ in size or the cloud covers min_pixels or fewer."""
    import numpy as np
    if ours.shape[:2] != theirs.shape[:2]:
        raise AssertionError("image sizes differ: %s and %s" % (ours.shape[:2], theirs.shape[:2]))
    mask = ours[..., 3] > 0.1
    if mask.sum() <= min_pixels:
        raise AssertionError("the cloud covers too few pixels (%d, at least %d expected)" % (mask.sum(), min_pixels + 1))
    la, lb = luminance(ours)[mask], luminance(theirs)[mask]
    return {"pixels": int(mask.sum()), "ours": float(la.mean()), "theirs": float(lb.mean()),
            "ratio": float(la.mean() / lb.mean()), "corr": float(np.corrcoef(la, lb)[0, 1])}


def side_by_side(images, path, sky=SKY):
    """Linear RGBA images composited over `sky`, soft-clipped above 0.8, sRGB, in a row."""
    import numpy as np
    from PIL import Image
    rows = []
    for a in images:
        rgb = a[..., :3] + (1 - a[..., 3:4]) * np.array(sky)
        y = np.where(rgb <= 0.8, rgb, 0.8 + 0.2 * (1 - np.exp(-(np.maximum(rgb, 0.8) - 0.8) / 0.2)))
        y = np.clip(y, 0, 1)
        s = np.where(y <= 0.0031308, 12.92 * y, 1.055 * np.power(y, 1 / 2.4) - 0.055)
        rows.append((np.clip(s, 0, 1) * 255 + 0.5).astype(np.uint8))
    Image.fromarray(np.concatenate(rows, axis=1)).save(path)


def write_table(path, header, rows, fmt):
    """A Markdown table: `header` the column names, each row a tuple formatted by `fmt`
    ("| %s | %d | ... |"); printed and written to `path`."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += [fmt % tuple(r) for r in rows]
    text = "\n".join(lines) + "\n"
    with open(path, "w") as f:
        f.write(text)
    print(text)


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
