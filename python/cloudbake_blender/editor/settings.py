"""The editor's settings: a template collection's parameters (Collection.cloudbake_template),
the scene's active template, and the add-on preference that finds the cloudbake program."""
import os
import shutil

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, IntVectorProperty, PointerProperty, StringProperty)

# The preferences are looked up by the add-on's own module name (cloudbake_blender), the
# package above this one.
ADDON = __package__.rpartition(".")[0]


class CloudbakeTemplateSettings(bpy.types.PropertyGroup):
    is_template: BoolProperty(default=False, options={"HIDDEN"})
    template_name: StringProperty(name="Name", default="cloud")
    voxel_size: FloatProperty(name="Voxel size (m)", default=8.0, min=1e-4, precision=3,
                              description="The template's voxel size in metres")
    preview_voxel_size: FloatProperty(
        name="Preview voxel size (m)", default=24.0, min=1e-4, precision=3,
        description="A coarse voxel size for a bake in seconds")
    density_scale: FloatProperty(name="Density scale", default=1.0, min=0.0, precision=4)
    noise_seed: IntProperty(name="Noise seed", default=0)
    noise_space: EnumProperty(name="Noise space", default="ellipsoid",
                              items=[("ellipsoid", "Ellipsoid", "Noise in each ellipsoid's own space"),
                                     ("world", "World", "Noise in world space")])
    noise_scale: FloatProperty(name="Noise scale", default=1.0, min=0.0, precision=4)
    noise_feature_size: FloatProperty(name="Feature size (m)", default=200.0, min=0.0, precision=3)
    noise_octaves: IntProperty(name="Octaves", default=0, min=0, max=32,
                               description="0: as many as the voxel size resolves")
    threshold_boundary: FloatProperty(name="Boundary", default=0.6, precision=4)
    threshold_falloff: FloatProperty(name="Falloff", default=2.0, precision=4)
    variation_seed: IntProperty(name="Variation seed", default=0)
    variation_position: FloatProperty(name="Position", default=0.0, min=0.0, precision=4)
    variation_radius: FloatProperty(name="Radius", default=0.0, min=0.0, precision=4)
    variation_connected: BoolProperty(
        name="Connected", default=True,
        description="Redraw a variation whose ellipsoids no longer overlap as the template's do "
                    "(off: the thesis's plain eq. 2.50-2.55, which may tear the cloud apart)")
    animation_frames: IntVectorProperty(name="Frames", size=2, default=(1, 48), min=0,
                                        description="First and last frame of the sequence")
    animation_fps: FloatProperty(name="fps", default=24.0, min=1e-3, max=1000.0, precision=3,
                                 description="Frames per second: frame f is at t = (f - first) / fps")
    animation_wind: FloatVectorProperty(name="Wind (m/s, y-up)", size=3, default=(0.0, 0.0, 0.0), precision=3,
                                        description="The cloud and its noise drift with it (the file's y-up axes)")
    animation_evolution: FloatProperty(name="Evolution (rad/s)", default=0.0, min=0.0, precision=4,
                                       description="How fast the noise's gradients turn (flow noise); 0: frozen")


class CloudbakePreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON
    cloudbake_path: StringProperty(
        name="cloudbake", subtype="FILE_PATH", default="",
        description="The cloudbake program (empty: found on PATH, else in the build folder)")

    def draw(self, context):
        self.layout.prop(self, "cloudbake_path")
        self.layout.label(text="Using: %s" % (find_cloudbake() or "not found"))


def find_cloudbake():
    """The add-on preference, else `cloudbake` on PATH, else the repository's build/."""
    prefs = bpy.context.preferences.addons.get(ADDON)
    if prefs and prefs.preferences.cloudbake_path:
        p = bpy.path.abspath(prefs.preferences.cloudbake_path)
        return p if os.path.isfile(p) else None
    found = shutil.which("cloudbake")
    if found:
        return found
    here = os.path.dirname(os.path.abspath(__file__))  # python/cloudbake_blender/editor
    for p in (os.path.join(here, "..", "..", "..", "build", "bake", "cloudbake"),):
        p = os.path.normpath(p)
        if os.path.isfile(p) and os.access(p, os.X_OK):
            return p
    return None


def active_template(context):
    coll = context.scene.cloudbake_active_template
    if coll is not None and coll.cloudbake_template.is_template:
        return coll
    return None


def _is_template(self, coll):
    return coll.cloudbake_template.is_template


def register():
    bpy.utils.register_class(CloudbakeTemplateSettings)
    bpy.utils.register_class(CloudbakePreferences)
    bpy.types.Collection.cloudbake_template = PointerProperty(type=CloudbakeTemplateSettings)
    bpy.types.Scene.cloudbake_active_template = PointerProperty(
        type=bpy.types.Collection, name="Active cloud template", poll=_is_template)


def unregister():
    del bpy.types.Scene.cloudbake_active_template
    del bpy.types.Collection.cloudbake_template
    bpy.utils.unregister_class(CloudbakePreferences)
    bpy.utils.unregister_class(CloudbakeTemplateSettings)
