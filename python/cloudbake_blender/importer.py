"""Import a fog-volume VDB as a Blender volume object with a Cycles volume material.

Units and conventions
---------------------
* cloudbake grids are y-up in metres. They get the object rotation R_x(+90 deg)
  (VDB (x, y, z) -> Blender (x, -z, y)) and the uniform object scale `scale`
  (scene units per metre). Grids without `cloudbake_version` metadata come from other
  tools and are imported as they are (no rotation).
* Extinction. cloudrender's kappa is extinction per metre per unit of density:
  tau = kappa * integral(rho ds), ds in metres (docs/CONVENTIONS.md). Cycles' Principled
  Volume `Density` is the extinction coefficient per unit of *world* length per unit of
  the density attribute when the volume's render space is WORLD (set below). A path of
  L metres is scale * L scene units long, so the multiplier that keeps tau is
      density_multiplier = kappa / scale          [per scene unit per unit density]
  (with render space OBJECT Cycles would undo the object scale itself; we use WORLD so
  that the number in the material is the physical one.) The object's live settings
  (properties.py: ob.cloudbake.kappa, .density_scale) keep it at
  kappa * density_scale / scale whenever either changes (update_material).
* Cycles 3.4 treats voxel (i, j, k) as the cell [i, i+1]^3 in index space, OpenVDB (and
  cloudrender, POV-Ray through our export) as the vertex i, i.e. the cell
  [i - 1/2, i + 1/2]. Measured here with a 10^3 unit box: the Blender picture sits
  +0.5 voxel off along each index axis. The importer moves the object by -1/2 voxel
  along each index axis (through the grid transform) to put the density back where the
  VDB says it is. `half_voxel='AUTO'` does that for cloudbake grids only.
"""
import math
import os
import re

import bpy
from mathutils import Matrix, Vector

from . import convert, grid_info, render_setup, scene_format

# 1/m per unit density: the scene schema's shading.kappa default, as cloudrender's.
DEFAULT_KAPPA = scene_format.defaults("scene", "shading")["kappa"]

_NUMBERED = re.compile(r"^(?P<stem>.*_)(?P<num>\d+)(?P<ext>\.vdb)$", re.IGNORECASE)


class ImportFailed(RuntimeError):
    """A user error while importing (bad file, no float grid, ...)."""


def find_sequence(filepath):
    """(first_number, count) of the numbered files around `filepath`, or None.

    cloudbake --variations K writes cloud_0001.vdb ... cloud_000K.vdb; Blender reads a
    volume sequence by substituting the frame number into the digits of the name.
    The run is the contiguous block of equally wide numbers that contains `filepath`;
    only names ending in `_<digits>.vdb` count, so c1.vdb and c2.vdb stay two clouds.
    """
    folder, name = os.path.split(os.path.abspath(filepath))
    m = _NUMBERED.match(name)
    if not m:
        return None
    stem, width, num = m.group("stem"), len(m.group("num")), int(m.group("num"))

    def exists(n):
        return os.path.isfile(os.path.join(folder, "%s%0*d%s" % (stem, width, n, m.group("ext"))))

    first = num
    while first > 0 and exists(first - 1):
        first -= 1
    last = num
    while exists(last + 1):
        last += 1
    count = last - first + 1
    return (first, count) if count > 1 else None


def set_scene_fps(scene, fps):
    """The scene plays at `fps` frames per second: Blender's rate is the integer render.fps
    divided by render.fps_base, so 12.5 fps is 13 / 1.04."""
    whole = max(1, int(round(fps)))
    scene.render.fps = whole
    scene.render.fps_base = whole / fps


def set_scene_rate(scene, fps, first, last):
    """The scene plays frames first..last at `fps` frames per second."""
    set_scene_fps(scene, fps)
    scene.frame_start = first
    scene.frame_end = last


def read_grids(path):
    """(grids, reader) of a VDB file (grid_info.read_grids), with the add-on's cloudbake."""
    try:
        from . import editor
        cloudbake = editor.find_cloudbake()
    except Exception:  # no bpy context (headless import): PATH and build/ only
        cloudbake = None
    return grid_info.read_grids(path, cloudbake)


def _pick_grid(grids, path, grid_name):
    names = ", ".join("%s (%s)" % (g["name"], g["type"]) for g in grids) or "none"
    if grid_name:
        for g in grids:
            if g["name"] == grid_name:
                if not grid_info.is_float_grid(g):
                    raise ImportFailed("%s: grid '%s' is not a float grid; grids: %s"
                                       % (path, grid_name, names))
                return g
        raise ImportFailed("%s: no grid named '%s'; grids: %s" % (path, grid_name, names))
    floats = [g for g in grids if grid_info.is_float_grid(g)]
    for g in floats:
        if g["name"] == "density":
            return g
    fogs = [g for g in floats if g["metadata"].get("class") == "fog volume"]
    if fogs or floats:
        return (fogs or floats)[0]
    raise ImportFailed("%s: no float grid to render; grids: %s" % (path, names))


def make_material(name, grid_name, density_multiplier):
    """Principled Volume reading `grid_name`, white scattering, no emission."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    out.location = (300, 0)
    pv = nodes.new("ShaderNodeVolumePrincipled")
    pv.location = (0, 0)
    pv.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    pv.inputs["Density"].default_value = density_multiplier
    pv.inputs["Density Attribute"].default_value = grid_name
    pv.inputs["Absorption Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    links.new(pv.outputs["Volume"], out.inputs["Volume"])
    return mat


# cloudrender --export-light's grids (docs/FORMATS.md "Light grids").
LIGHT_GRIDS = ("sun_transmittance", "multiple_scattering")


def light_grids(grids, grid_name):
    """The light grids' metadata when the file holds both for `grid_name`, else None:
    {"sun_irradiance": (r, g, b), "albedo": a, "kappa": k, "phase": p}, p the sun's phase
    function {"kind": "henyey_greenstein" | "cornette_shanks", "g": g, "sun_direction":
    (x, y, z) in the grid's world}, or None for a file written without them (isotropic)."""
    by_name = {g["name"]: g for g in grids}
    if not all(n in by_name for n in LIGHT_GRIDS):
        return None
    meta = by_name["sun_transmittance"]["metadata"]
    if meta.get("density_grid", grid_name) != grid_name:
        return None
    try:
        e = tuple(float(v) for v in str(meta["sun_irradiance"]).split(","))
        out = {"sun_irradiance": e, "albedo": float(meta["albedo"]), "kappa": float(meta["kappa"]), "phase": None}
    except (KeyError, ValueError):
        return None
    try:
        d = tuple(float(v) for v in str(meta["sun_direction"]).split(","))
        kind = str(meta["phase"])
        if len(d) == 3 and kind in PHASES:
            out["phase"] = {"kind": kind, "g": float(meta["anisotropy"]), "sun_direction": d}
    except (KeyError, ValueError):
        pass
    return out


PHASES = ("henyey_greenstein", "cornette_shanks")


def phase_nodes(nodes, links, phase):
    """Nodes whose output is the sun's phase function p(mu) at the shading point, mu the
    cosine between the sunlight's direction of travel and the way to the eye (Geometry
    Incoming, taken into the object's space, the grid's world, where sun_direction is given:
    the cloud may be moved or rotated after the import). As render/src/integrators/phase.cpp:
    Henyey-Greenstein (1 - g^2) / (4 pi x^1.5), Cornette-Shanks
    3 (1 - g^2) / (8 pi (2 + g^2)) (1 + mu^2) / x^1.5, x = 1 + g^2 - 2 g mu."""
    g = phase["g"]
    geo = nodes.new("ShaderNodeNewGeometry")
    geo.location = (-900, -500)
    tr = nodes.new("ShaderNodeVectorTransform")
    tr.vector_type, tr.convert_from, tr.convert_to = "VECTOR", "WORLD", "OBJECT"
    tr.location = (-700, -500)
    links.new(geo.outputs["Incoming"], tr.inputs["Vector"])
    unit = nodes.new("ShaderNodeVectorMath")
    unit.operation = "NORMALIZE"
    unit.location = (-550, -500)
    links.new(tr.outputs["Vector"], unit.inputs[0])
    dot = nodes.new("ShaderNodeVectorMath")  # mu = dot(incoming, -sun_direction)
    dot.operation = "DOT_PRODUCT"
    dot.location = (-400, -500)
    links.new(unit.outputs["Vector"], dot.inputs[0])
    sx, sy, sz = phase["sun_direction"]
    norm = math.sqrt(sx * sx + sy * sy + sz * sz) or 1.0
    dot.inputs[1].default_value = (-sx / norm, -sy / norm, -sz / norm)

    def math_node(op, a, b, c=None, x=-250):
        n = nodes.new("ShaderNodeMath")
        n.operation = op
        n.location = (x, -500)
        for i, v in enumerate((a, b, c)):
            if v is None:
                continue
            if isinstance(v, float):
                n.inputs[i].default_value = v
            else:
                links.new(v, n.inputs[i])
        return n.outputs["Value"]
    # As phase.cpp: mu clamped to [-1, 1] (a normalized vector's dot can pass 1 by a rounding)
    # and x kept above 1e-12, so that a g near 1 gives no 0 or NaN from POWER and DIVIDE.
    mu = math_node("MINIMUM", math_node("MAXIMUM", dot.outputs["Value"], -1.0, x=-300), 1.0, x=-300)
    x = math_node("MAXIMUM", math_node("MULTIPLY_ADD", mu, -2.0 * g, 1.0 + g * g), 1e-12)
    x15 = math_node("POWER", x, 1.5, x=-100)
    if phase["kind"] == "cornette_shanks":
        c = 3.0 * (1.0 - g * g) / (8.0 * math.pi * (2.0 + g * g))
        num = math_node("MULTIPLY_ADD", mu, mu, 1.0, x=-100)  # 1 + mu^2
        num = math_node("MULTIPLY", num, c, x=50)
    else:
        num = (1.0 - g * g) / (4.0 * math.pi)
    return math_node("DIVIDE", num, x15, x=150)


def make_light_material(name, grid_name, density_multiplier, albedo, sun_irradiance, phase=None):
    """The physical look as emission from the light grids (FORMATS.md "Light grids"):
    absorption only (black colour: no light of the scene reaches the cloud, the grids hold
    it), extinction density_multiplier * rho, and emission per scene unit
        albedo * density_multiplier * rho * (E_sun * T_sun * p(mu) + L_ms)
    as Emission Strength (albedo * multiplier, rewritten by update_material) times Emission
    Color (rho * (E_sun * T_sun * p(mu) + L_ms), from Attribute nodes). p(mu) is the sun's
    phase function towards the eye (phase_nodes) when `phase` is given (light_grids), else
    its mean 1/(4 pi). Cycles and EEVEE."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    out.location = (600, 0)
    pv = nodes.new("ShaderNodeVolumePrincipled")
    pv.location = (300, 0)
    pv.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    pv.inputs["Absorption Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    pv.inputs["Density"].default_value = density_multiplier
    pv.inputs["Density Attribute"].default_value = grid_name
    pv.inputs["Emission Strength"].default_value = albedo * density_multiplier
    attrs = {}
    for i, n in enumerate((grid_name,) + LIGHT_GRIDS):
        a = nodes.new("ShaderNodeAttribute")
        a.attribute_name = n
        a.location = (-600, 200 - 200 * i)
        attrs[n] = a
    mad = nodes.new("ShaderNodeVectorMath")  # T_sun * p(mu) * E_sun + L_ms
    mad.operation = "MULTIPLY_ADD"
    mad.location = (-300, -100)
    if phase:
        tp = nodes.new("ShaderNodeMath")
        tp.operation = "MULTIPLY"
        tp.location = (300, -400)
        links.new(attrs["sun_transmittance"].outputs["Fac"], tp.inputs[0])
        links.new(phase_nodes(nodes, links, phase), tp.inputs[1])
        links.new(tp.outputs["Value"], mad.inputs[0])
        mad.inputs[1].default_value = tuple(sun_irradiance)
    else:
        links.new(attrs["sun_transmittance"].outputs["Fac"], mad.inputs[0])
        mad.inputs[1].default_value = tuple(e / (4.0 * math.pi) for e in sun_irradiance)
    links.new(attrs["multiple_scattering"].outputs["Vector"], mad.inputs[2])
    rho = nodes.new("ShaderNodeVectorMath")  # times rho
    rho.operation = "SCALE"
    rho.location = (0, -100)
    links.new(mad.outputs["Vector"], rho.inputs[0])
    links.new(attrs[grid_name].outputs["Fac"], rho.inputs["Scale"])
    links.new(rho.outputs["Vector"], pv.inputs["Emission Color"])
    links.new(pv.outputs["Volume"], out.inputs["Volume"])
    mat["cloudbake_light_albedo"] = albedo
    return mat


def density_multiplier(kappa, density_scale=1.0, scale=1.0):
    """Principled Volume `Density` in WORLD render space: kappa * density_scale / scale
    (extinction per scene unit per unit of the grid's density; see the docstring)."""
    return kappa * density_scale / scale


def volume_material_node(ob):
    """The Principled Volume of a volume object's first material, or None."""
    vol = ob.data
    mat = vol.materials[0] if len(vol.materials) else None
    if mat is None or not mat.use_nodes or mat.node_tree is None:
        return None
    return next((n for n in mat.node_tree.nodes if n.type == "PRINCIPLED_VOLUME"), None)


def update_material(ob):
    """Rewrite the volume material's density from the object's live settings
    (ob.cloudbake.kappa, .density_scale) and its import scale; rebuild the material
    when it is gone or has no Principled Volume. Returns the multiplier set."""
    settings = ob.cloudbake
    scale = float(ob.get("cloudbake_scale", 1.0))
    value = density_multiplier(settings.kappa, settings.density_scale, scale)
    ob["cloudbake_kappa"] = settings.kappa
    pv = volume_material_node(ob)
    if pv is None:
        vol = ob.data
        grid = vol.grids[vol.grids.active_index].name if len(vol.grids) else "density"
        mat = make_material(ob.name + " volume", grid, value)
        if len(vol.materials):
            vol.materials[0] = mat
        else:
            vol.materials.append(mat)
    else:
        pv.inputs["Density"].default_value = value
        mat = ob.data.materials[0]
        if "cloudbake_light_albedo" in mat:  # emission scales with the extinction
            pv.inputs["Emission Strength"].default_value = float(mat["cloudbake_light_albedo"]) * value
    return value


def import_vdb(context, filepath, kappa=DEFAULT_KAPPA, scale=1.0, sequence=True,
               half_voxel="AUTO", grid_name=""):
    """Import `filepath`; returns the new object. Raises ImportFailed on bad input."""
    if not os.path.isfile(filepath):
        raise ImportFailed("%s: no such file" % filepath)
    if not (kappa > 0.0):
        raise ImportFailed("kappa must be > 0 (got %r)" % kappa)
    if not (scale > 0.0):
        raise ImportFailed("scale must be > 0 (got %r)" % scale)
    try:
        grids, reader = read_grids(filepath)
    except (OSError, grid_info.VDBFormatError) as e:
        raise ImportFailed("%s: cannot read VDB file: %s" % (filepath, e))
    grid = _pick_grid(grids, filepath, grid_name)
    meta = {k: v for k, v in grid["metadata"].items() if k.startswith("cloudbake_")}
    is_cloudbake = "cloudbake_version" in meta

    # Volume data-block (Blender 3.4 has no volumes.load: set filepath, then load).
    base = os.path.splitext(os.path.basename(filepath))[0]
    name = str(meta.get("cloudbake_name") or base)
    vol = bpy.data.volumes.new(name)
    vol.filepath = filepath
    if not vol.grids.load() or len(vol.grids) == 0:
        msg = vol.grids.error_message or "Blender found no grids"
        bpy.data.volumes.remove(vol)
        raise ImportFailed("%s: Blender cannot load the file: %s" % (filepath, msg))
    blender_grid = vol.grids.get(grid["name"])
    if blender_grid is None:
        bpy.data.volumes.remove(vol)
        raise ImportFailed("%s: Blender does not see grid '%s'" % (filepath, grid["name"]))
    vol.grids.active_index = list(vol.grids).index(blender_grid)
    # Copy what we need now: changing is_sequence below frees the loaded grids, and
    # touching `blender_grid` afterwards would crash Blender 3.4.
    index_to_object = blender_grid.matrix_object.to_3x3()
    del blender_grid
    # Make it a sequence only after the grids are loaded from the file itself: the
    # original data-block has no frame yet and would look for frame 0's file.
    seq = find_sequence(filepath) if sequence else None
    # An animation (cloudbake --frames, or a template's animation section): the files are
    # numbered by frame, and scene frame f shows frame f at the sequence's own rate.
    animation = seq is not None and "cloudbake_frame" in meta and "cloudbake_fps" in meta
    if seq:
        first, count = seq
        vol.is_sequence = True
        vol.frame_duration = count
        # Variations start at scene frame 1; an animation's frame f plays at scene frame f.
        vol.frame_start = first if animation else 1
        # Blender 3.4 reads file number f - frame_start + 1 + frame_offset at scene frame f.
        vol.frame_offset = first - 1 if not animation else vol.frame_start - 1
        vol.sequence_mode = "EXTEND"
        if animation:
            set_scene_rate(context.scene, float(meta["cloudbake_fps"]), first, first + count - 1)
    # An animated bake's velocity grid (m/s in the grid's y-up metres): Cycles moves each
    # point by velocity * velocity_scale * dt in the volume's object space, which the object's
    # rotation and scale then carry to the scene, as they carry the density; so the import's
    # R_x(+90 deg) and `scale` apply to the velocity already and velocity_scale stays 1.
    # Cycles turns metres per second into a displacement with the *scene's* rate
    # (shutter / (fps / fps_base) seconds), so the scene plays at the bake's rate whenever
    # the grid has velocity, a sequence or not: a lone frame (blender_render.py imports one
    # file) kept Blender's 24 fps and blurred 24/fps times too little.
    # Cycles reads the velocity at the shading point (and again at the advected point), so a
    # point where the velocity grid is inactive does not move: the smear reaches only as far
    # as the grid's active voxels. cloudbake writes its velocity on a shell beyond the
    # density for that reason (docs/blender.md, "Motion blur in Cycles").
    has_velocity = any(g["name"] == "velocity" for g in grids)
    # Blender renders at half precision unless told otherwise.
    vol.render.precision = "FULL"
    vol.render.space = "WORLD"
    light = light_grids(grids, grid["name"])
    if light:
        # A file of cloudrender --export-light: its physical look as emission.
        vol.materials.append(make_light_material(name + " light", grid["name"], density_multiplier(kappa, 1.0, scale),
                                                 light["albedo"], light["sun_irradiance"], light["phase"]))
    else:
        vol.materials.append(make_material(name + " volume", grid["name"],
                                           density_multiplier(kappa, 1.0, scale)))

    ob = bpy.data.objects.new(name, vol)
    context.collection.objects.link(ob)
    if seq:
        # Setting is_sequence unloaded the grids; one depsgraph update gives the
        # data-block its current frame, and then the grid list loads again.
        context.view_layer.update()
        vol.grids.load()
    # (Set once the grids are loaded again: Blender checks that the velocity grid exists.)
    if has_velocity:
        vol.velocity_grid = "velocity"
        vol.velocity_unit = "SECOND"
        vol.velocity_scale = 1.0
        context.scene.render.use_motion_blur = True
        if "cloudbake_fps" in meta and not animation:
            set_scene_fps(context.scene, float(meta["cloudbake_fps"]))
    rotation = convert.YUP_TO_ZUP if is_cloudbake else Matrix.Identity(3)
    if is_cloudbake:
        ob.rotation_euler = convert.YUP_TO_ZUP_EULER
    ob.scale = (scale, scale, scale)
    # Move the picture back by half a voxel (see the module docstring).
    if half_voxel == "ON" or (half_voxel == "AUTO" and is_cloudbake):
        offset = index_to_object @ Vector((-0.5, -0.5, -0.5))
        ob.location = scale * (rotation @ offset)
        ob["cloudbake_half_voxel_shift"] = True
    ob["cloudbake_kappa"] = kappa
    ob["cloudbake_scale"] = scale
    if hasattr(ob, "cloudbake"):  # the add-on's live settings (registered)
        ob.cloudbake.density_scale = 1.0
        ob.cloudbake.kappa = kappa  # its update writes the same multiplier
    if not light:
        # How dense the cloud is decides the volume bounces Cycles needs to render it white
        # (render_setup.volume_bounces_for): raised for it, never lowered.
        depth = grid_info.density_depth(filepath, grid["name"])
        if depth is not None:
            ob["cloudbake_depth_per_kappa"] = depth
            needed = render_setup.scene_volume_bounces(context.scene) or render_setup.VOLUME_BOUNCES
            render_setup.set_volume_bounces(context.scene, max(context.scene.cycles.volume_bounces, needed))
    ob["cloudbake_metadata_reader"] = reader
    ob["cloudbake_velocity"] = has_velocity
    for k in ("cloudbake_version", "cloudbake_name", "cloudbake_seed",
              "cloudbake_noise_seed", "cloudbake_voxel_size", "cloudbake_up_axis",
              "cloudbake_fps"):
        if k in meta:
            v = meta[k]
            # Blender's ID properties hold 32-bit ints; keep larger seeds as text.
            if isinstance(v, int) and not -2**31 <= v < 2**31:
                v = str(v)
            ob[k] = v
    return ob
