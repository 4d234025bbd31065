#!/usr/bin/python3
"""Write a closed torus as a Wavefront OBJ: examples/meshes/torus.obj.

    examples/meshes/make_torus.py [--major 2] [--minor 1] [--rings 48] [--sides 24] [-o torus.obj]

y-up (cloudbake's world): the torus lies in the x/z plane around the y axis, its points
satisfy (sqrt(x^2 + z^2) - major)^2 + y^2 = minor^2. Vertices lie on that surface, so the
polygonal torus is inside the analytic one. Quads, consistently oriented (normals outwards).
"""
import argparse
import math


def torus(major, minor, rings, sides):
    verts, faces = [], []
    for i in range(rings):
        u = 2 * math.pi * i / rings
        for j in range(sides):
            v = 2 * math.pi * j / sides
            rr = major + minor * math.cos(v)
            verts.append((rr * math.cos(u), minor * math.sin(v), -rr * math.sin(u)))
    for i in range(rings):
        for j in range(sides):
            a = i * sides + j
            b = ((i + 1) % rings) * sides + j
            c = ((i + 1) % rings) * sides + (j + 1) % sides
            d = i * sides + (j + 1) % sides
            faces.append((a, b, c, d))
    return verts, faces


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--major", type=float, default=2.0)
    p.add_argument("--minor", type=float, default=1.0)
    p.add_argument("--rings", type=int, default=48)
    p.add_argument("--sides", type=int, default=24)
    p.add_argument("-o", "--output", default="torus.obj")
    a = p.parse_args()
    verts, faces = torus(a.major, a.minor, a.rings, a.sides)
    with open(a.output, "w") as f:
        f.write("# torus: major radius %g, minor radius %g, %d x %d quads (examples/meshes/make_torus.py)\n"
                % (a.major, a.minor, a.rings, a.sides))
        for v in verts:
            f.write("v %.9g %.9g %.9g\n" % v)
        for q in faces:
            f.write("f %d %d %d %d\n" % tuple(k + 1 for k in q))


if __name__ == "__main__":
    main()
