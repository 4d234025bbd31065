"""Coordinate conventions shared by the importer, the scene operator and blender_render.py.

cloudbake's world is y-up, lengths in metres (docs/CONVENTIONS.md). Blender is z-up.
A +90 degree rotation about X maps VDB (x, y, z) to Blender (x, -z, y):

    R_x(+90) = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]

Nothing here imports bpy except through mathutils, so it can be reused anywhere in Blender.
"""
import math

from mathutils import Matrix, Vector

# R_x(+90 deg): the object rotation that stands a y-up grid upright in Blender.
YUP_TO_ZUP_EULER = (math.pi / 2.0, 0.0, 0.0)
YUP_TO_ZUP = Matrix.Rotation(math.pi / 2.0, 3, "X")


def yup_to_zup(v, scale=1.0):
    """A point or direction in cloudbake's y-up metres -> Blender z-up scene units."""
    x, y, z = v
    return Vector((x * scale, -z * scale, y * scale))


def as_is(v, scale=1.0):
    """A point or direction of a grid imported without rotation, in scene units."""
    return Vector(v) * scale


def look_at_matrix(position, target, up):
    """World matrix of a Blender camera at `position` looking at `target` (all z-up).

    Blender cameras look down their local -Z with local +Y up, so the columns are
    right, true up, and -forward.
    """
    position, target, up = Vector(position), Vector(target), Vector(up)
    forward = target - position
    if forward.length < 1e-12:
        raise ValueError("camera position and look-at point coincide")
    forward.normalize()
    right = forward.cross(up)
    if right.length < 1e-9:
        raise ValueError("the up vector is parallel to the viewing direction")
    right.normalize()
    true_up = right.cross(forward)
    m = Matrix.Identity(4)
    for row in range(3):
        m[row][0] = right[row]
        m[row][1] = true_up[row]
        m[row][2] = -forward[row]
        m[row][3] = position[row]
    return m


def sun_rotation(direction_zup):
    """Rotation (quaternion) of a Blender sun whose light comes from `direction_zup`.

    A sun lamp shines along its local -Z; `direction_zup` points from the scene
    towards the sun, so the lamp's +Z must point along it.
    """
    d = Vector(direction_zup)
    if d.length < 1e-12:
        raise ValueError("sun direction is the zero vector")
    return d.normalized().to_track_quat("Z", "Y")


def zup_to_yup(v, scale=1.0):
    """A Blender z-up point in scene units -> cloudbake's y-up metres (yup_to_zup's inverse)."""
    x, y, z = v
    return (x / scale, z / scale, -y / scale)


def radii_yup_to_zup(r, scale=1.0):
    """An axis-aligned ellipsoid's radii along y-up x, y, z -> Blender scale along x, y, z
    (Blender's y is the file's -z, Blender's z the file's y)."""
    a, b, c = r
    return (a * scale, c * scale, b * scale)


def radii_zup_to_yup(s, scale=1.0):
    """Blender scale along x, y, z -> radii along the file's x, y, z (radii_yup_to_zup's inverse)."""
    sx, sy, sz = s
    return (sx / scale, sz / scale, sy / scale)
