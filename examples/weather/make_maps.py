#!/usr/bin/python3
"""Writes the example weather maps (small PNGs beside this script): red = coverage, green =
cloud type (0: the scene's first template, 1: its last), blue unused. Seen from above:
columns run along +x, rows along +z, the top row at the area's min z.

    /usr/bin/python3 examples/weather/make_maps.py      (numpy and OpenImageIO, Debian's)
"""
import os

import numpy as np
import OpenImageIO as oiio

N = 64
HERE = os.path.dirname(os.path.abspath(__file__))


def lattice():
    """u along x, v along z, both in [0, 1] at the pixel centres."""
    c = (np.arange(N) + 0.5) / N
    return np.meshgrid(c, c)  # u[row, col] = x, v[row, col] = z


def write(name, coverage, cloud_type):
    rgb = np.zeros((N, N, 3), np.float32)
    rgb[..., 0] = np.clip(coverage, 0, 1)
    rgb[..., 1] = np.clip(cloud_type, 0, 1)
    # Coverage quantized to 1/255 as the PNG stores it: exact 0 stays 0.
    out = oiio.ImageOutput.create(os.path.join(HERE, name))
    out.open(os.path.join(HERE, name), oiio.ImageSpec(N, N, 3, oiio.UINT8))
    out.write_image(rgb)
    out.close()


def front():
    """A cold front along a line from north-west to south-east: a band of towering cells,
    scattered small cumulus ahead of it (east), clear air behind it (west)."""
    u, v = lattice()
    d = (u - 0.45) + 0.35 * (v - 0.5)  # signed distance-like: < 0 behind, > 0 ahead
    band = np.exp(-(d / 0.07) ** 2)
    ahead = np.where(d > 0, 0.25 * np.exp(-d / 0.35), 0.0)
    coverage = np.where(d < -0.18, 0.0, 0.85 * band + ahead)
    return coverage, band


def gradient():
    """Scattered cumulus in the west thickening into congestus in the east: coverage and type
    both grow with x; the westmost eighth is clear."""
    u, v = lattice()
    coverage = np.where(u < 0.125, 0.0, 0.1 + 0.6 * (u - 0.125) / 0.875)
    return coverage, u


def island():
    """A painted island: cumulus over the land (coverage 0.6, congestus over the hills in its
    middle), none over the sea."""
    u, v = lattice()
    x, z = u - 0.5, v - 0.5
    ang = np.arctan2(z, x)
    r = np.hypot(x * 1.0, z * 1.4)
    coast = 0.3 + 0.05 * np.sin(3 * ang) + 0.03 * np.cos(5 * ang + 1)
    land = r < coast
    coverage = np.where(land, 0.6, 0.0)
    hills = np.clip(1 - r / coast, 0, 1)
    return coverage, np.where(land, hills, 0.0)


if __name__ == "__main__":
    for name, f in (("front.png", front), ("gradient.png", gradient), ("island.png", island)):
        c, t = f()
        write(name, c, t)
        print("%s: mean coverage %.3f" % (name, float(np.mean(np.clip(c, 0, 1)))))
