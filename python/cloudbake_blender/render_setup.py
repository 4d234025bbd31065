"""Render settings under which an imported cloud looks as the docs show it: Cycles, its
samples and volume bounces, the view transform, the denoiser and path guiding where this
Blender has them; and the start-up scene's cube and light, recognised and removed.
Shared by the scene operator (scene_setup.py) and python/blender_render.py.
"""
import math

import bpy

# Cycles volume bounces for a white cloud: light scatters many times inside a cumulus, and a
# path cut short paints it grey. Measured on the three example templates at the default
# kappa (docs/blender.md): the mean luminance inside the cloud is within 0.2 % of its
# 128-bounce value at 32 bounces, 0.97-1.00 at 16, 0.32-0.47 at 1 and 0.17-0.26 at
# Blender's default of 0. A denser cloud needs more (volume_bounces_for()); 32 is the
# least the add-on sets, and what it sets when no imported cloud says otherwise.
VOLUME_BOUNCES = 32
# Cycles' own upper limit of the volume bounces.
MAX_VOLUME_BOUNCES = 1024
# The phase function's g the bounce estimate assumes: g(u = 0.75) of eq. 3.14-3.15, the
# scene format's default anisotropy (a smaller g needs fewer bounces).
BOUNCE_G = 0.6918
# The diffusion limit's extrapolated boundary (Milne problem, in transport mean free paths)
# and how far the remaining light is let decay: e^-4, 2 %.
_EXTRAPOLATION = 0.7104
_DECAY = 4.0
# Cycles samples of a final render: enough for a clean cloud without a denoiser (Debian's
# Blender has none); the viewport previews with fewer.
RENDER_SAMPLES = 128
PREVIEW_SAMPLES = 32
# EEVEE's volumetric froxels for a cloud: slices spread linearly over the cloud's own depth
# range, 2-pixel tiles. A cloud with light grids is all emission in a skin a voxel or two
# deep; measured on it (docs/blender.md "Light grids on thick clouds").
EEVEE_TILE = "2"
EEVEE_SLICES = 256


def volume_bounces_for(tau, g=BOUNCE_G):
    """Cycles volume bounces that carry a cloud of optical depth `tau` (its thinnest
    direction) to within about 2 % of its converged brightness.

    In the diffusion limit a slab of transport optical depth T = (1 - g) * tau (the
    similarity relation: a forward-peaked phase function with g is an isotropic one with
    the scattering coefficient times 1 - g) loses its light after n isotropic scatterings
    like exp(-n * pi^2 / (3 * (T + 2 * z0)^2)), z0 = 0.7104 the extrapolated boundary: the
    number of scattering events grows as tau^2. The light left after n is e^-4 (2 %) at
    n = 12 / pi^2 * (T + 2 z0)^2, and each isotropic event is 1 / (1 - g) real ones.
    Clamped to [VOLUME_BOUNCES, MAX_VOLUME_BOUNCES]."""
    if tau is None or not (tau > 0.0):  # None: the depth is unknown (no pyopenvdb)
        return VOLUME_BOUNCES
    transport = (1.0 - g) * tau
    n = 3.0 * _DECAY / math.pi ** 2 * (transport + 2.0 * _EXTRAPOLATION) ** 2 / (1.0 - g)
    return int(min(MAX_VOLUME_BOUNCES, max(VOLUME_BOUNCES, math.ceil(n))))


def cloud_optical_depth(ob):
    """An imported cloud's optical depth across its thinnest side (kappa x the grid's largest
    density x that side, in metres: ob["cloudbake_depth_per_kappa"] from the import) at its
    current kappa and density scale (ob.cloudbake); None for other objects."""
    depth = ob.get("cloudbake_depth_per_kappa")
    if ob.type != "VOLUME" or depth is None:
        return None
    settings = getattr(ob, "cloudbake", None)
    kappa = settings.kappa if settings is not None else float(ob.get("cloudbake_kappa", 0.0))
    density_scale = settings.density_scale if settings is not None else 1.0
    return kappa * density_scale * float(depth)


def scene_volume_bounces(scene):
    """The volume bounces the scene's densest imported cloud needs (volume_bounces_for()), or
    None when no cloud of the add-on is in the scene."""
    taus = [t for t in (cloud_optical_depth(ob) for ob in scene.objects) if t is not None]
    return max(volume_bounces_for(t) for t in taus) if taus else None


def set_volume_bounces(scene, bounces):
    """Cycles' volume bounces, with the total limit (which caps them) raised to match."""
    cycles = scene.cycles
    cycles.volume_bounces = bounces
    cycles.max_bounces = max(cycles.max_bounces, bounces)
    return bounces


def _cycles_built_with(feature):
    """Cycles' own build flag `with_<feature>` (bpy.app.build_options does not list them)."""
    try:
        import _cycles
    except ImportError:
        return False
    return bool(getattr(_cycles, "with_" + feature, False))


def has_denoiser():
    """Whether this Blender's Cycles was built with OpenImageDenoise (Debian's 3.4 is not:
    rendering with denoising on then fails with "Build without OpenImageDenoiser")."""
    return _cycles_built_with("openimagedenoise")


def has_path_guiding():
    """Whether this Blender's Cycles was built with Open PGL path guiding (CPU only)."""
    return _cycles_built_with("path_guiding")


def is_factory_scene(scene):
    """True when `scene` holds Blender's start-up objects (the cube, the point light and the
    camera, untouched) and otherwise only volumes: the start-up file, perhaps with clouds
    imported. Anything else is the user's scene and is left alone."""
    factory = {"Cube": "MESH", "Light": "LIGHT", "Camera": "CAMERA"}
    seen = set()
    for ob in scene.objects:
        if ob.type == "VOLUME":
            continue
        if factory.get(ob.name) != ob.type:
            return False
        seen.add(ob.name)
    if seen != set(factory):
        return False
    cube, light = scene.objects["Cube"], scene.objects["Light"]
    return (len(cube.data.vertices) == 8 and tuple(cube.location) == (0.0, 0.0, 0.0)
            and tuple(cube.scale) == (1.0, 1.0, 1.0) and len(cube.modifiers) == 0
            and light.data.type == "POINT")


def remove_factory_objects(scene):
    """Remove the start-up cube and point light; call it only for a scene is_factory_scene()
    called untouched (the camera is kept and reused). Returns the names removed."""
    removed = []
    for name in ("Cube", "Light"):
        ob = scene.objects[name]
        data = ob.data
        bpy.data.objects.remove(ob, do_unlink=True)
        if data is not None and data.users == 0:
            (bpy.data.meshes if name == "Cube" else bpy.data.lights).remove(data)
        removed.append(name)
    return removed


def setup_eevee_volumetrics(scene, ob, camera=None):
    """EEVEE's volumetrics over the depth range of the volume object `ob` seen from `camera`
    (default: the scene's camera; nothing is done without one): EEVEE integrates volumes only
    between volumetric start and end, view depths along the camera's axis, in EEVEE_SLICES
    slices, so a cloud kilometres away needs them there, not spread from the camera on.
    The depth is linear in the position, so the box's corners bound it (their distances do
    not: a field's nearest cloud, in front of the camera, is nearer than any corner, and was
    cut off). Linear slices (distribution 0), tiles of EEVEE_TILE pixels, volumetric
    shadows; the camera's clip end raised to reach past the cloud. Returns (start, end) or
    None."""
    from mathutils import Vector
    camera = camera or scene.camera
    if camera is None:
        return None
    bpy.context.view_layer.update()
    to_view = camera.matrix_world.inverted()
    depth = [-(to_view @ (ob.matrix_world @ Vector(c))).z for c in ob.bound_box]
    eevee = scene.eevee
    eevee.use_volumetric_shadows = True
    eevee.volumetric_start = max(0.01, 0.98 * min(depth))
    eevee.volumetric_end = max(eevee.volumetric_start + 0.01, 1.02 * max(depth))
    eevee.volumetric_sample_distribution = 0.0
    eevee.volumetric_tile_size = EEVEE_TILE
    eevee.volumetric_samples = EEVEE_SLICES
    camera.data.clip_end = max(camera.data.clip_end, 1.1 * eevee.volumetric_end)
    return eevee.volumetric_start, eevee.volumetric_end


def setup_render(scene, samples=None, volume_bounces=None, distance=None):
    """Render settings under which a cloud looks as the docs show it (docs/blender.md):

    * Cycles on the CPU with `volume_bounces` volume bounces (default: what the scene's
      densest imported cloud needs, scene_volume_bounces(), else VOLUME_BOUNCES), the
      total bounce limit raised to match (it caps the volume bounces), `samples` (default
      RENDER_SAMPLES) without adaptive sampling;
    * the denoiser on only where the build has one (has_denoiser()), path guiding likewise;
    * view transform Standard, look None, exposure 0, gamma 1: the scene's colours are
      linear RGB and reach the image as sRGB, as in cloudrender's PNGs (Filmic washes the
      sky's blue out to grey and darkens the sunlit cloud; measured in docs/blender.md);
    * EEVEE, should the user switch to it: volumetrics over `distance` (the camera's
      distance to the cloud, doubled), with volumetric shadows; the scene operator then
      narrows them to the cloud's depth range (setup_eevee_volumetrics), which a cloud with
      light grids needs. EEVEE scatters light once, so a cloud without light grids stays
      darker than in Cycles.
    """
    cycles = scene.cycles
    scene.render.engine = "CYCLES"
    cycles.device = "CPU"
    cycles.samples = RENDER_SAMPLES if samples is None else samples
    cycles.preview_samples = min(PREVIEW_SAMPLES, cycles.samples)
    cycles.use_adaptive_sampling = False
    if volume_bounces is None:
        volume_bounces = scene_volume_bounces(scene) or VOLUME_BOUNCES
    bounces = set_volume_bounces(scene, volume_bounces)
    denoise = has_denoiser()
    cycles.use_denoising = denoise
    cycles.use_preview_denoising = denoise
    # Path guiding (Open PGL) lowers the noise of forward-scattering volumes, where built
    # (not in Debian's 3.4).
    guiding = has_path_guiding()
    cycles.use_guiding = guiding
    cycles.use_volume_guiding = guiding
    view = scene.view_settings
    view.view_transform = "Standard"
    view.look = "None"
    view.exposure = 0.0
    view.gamma = 1.0
    eevee = scene.eevee
    eevee.use_volumetric_shadows = True
    eevee.volumetric_tile_size = "4"
    eevee.volumetric_samples = 64
    if distance:
        eevee.volumetric_start = max(0.1, 0.01 * distance)
        eevee.volumetric_end = 2.0 * distance
    return {"engine": scene.render.engine, "samples": cycles.samples, "volume_bounces": bounces,
            "denoising": denoise, "view_transform": view.view_transform}
