"""The cloud editor: templates as Blender objects (the thesis's figure 2.9 editor).

A template is a collection whose `cloudbake_template` settings (voxel size, density
scale, noise, threshold, variation) are shown in the 3D view's sidebar (N > cloudbake),
and whose ellipsoids are empties displayed as spheres of radius 1, moved and scaled with
Blender's own tools (the scale is the radii). Blender's quad view (Ctrl+Alt+Q) gives the
side, front and top views and the shaded perspective of the thesis's editor.

Operators (all usable headless from scripts):
    bpy.ops.cloudbake.template_new(name="cloud")
    bpy.ops.cloudbake.ellipsoid_add(center=(x, y, z), radii=(a, b, c))   y-up metres
    bpy.ops.cloudbake.template_import(filepath=...)
    bpy.ops.cloudbake.template_export(filepath=...)
    bpy.ops.cloudbake.bake(filepath=..., voxel_size=0)   0: the template's own
    bpy.ops.cloudbake.variation_next(step=1)   outlines of the next variation
    bpy.ops.cloudbake.make_field(count=12, ...)  linked duplicates placed by the field rules
    bpy.ops.cloudbake.scene_export(filepath=...)  clouds, camera, sun and sky as a scene file
    bpy.ops.cloudbake.weather_plane_add(...), bpy.ops.cloudbake.weather_bake(filepath=...)
                                                 a painted weather map's sky (weather.py)
From the interface, bake runs cloudbake in the background (progress in the status bar,
Esc cancels: the process is stopped and leaves no file); from a script it runs to
completion. The baked grid replaces the template's previous one as a volume object
with the add-on's material.

One concept per module:
    settings.py    the template's settings, the active template, the add-on preferences
    errors.py      TemplateError and how operators show it (the objects it names selected)
    meshes.py      a template's mesh objects: read on import, checked and written as OBJ
    templates.py   collection <-> template document, import and export, and their operators
    baking.py      the cloudbake subprocess, the bake operator, the baked grid shown
    variations.py  outlines of a variation before a bake
    fields.py      make_field and scene_document (scene export), and their operators
    weather.py     a weather map painted on a ground plane, baked into a sky
    panels.py      the sidebar panel
This package re-exports the names the add-on, the tests and the scripts use as editor.X.
"""

if "settings" in locals():  # F3 > Reload Scripts reloads this package: its modules too
    import importlib
    for _m in (settings, errors, meshes, templates, baking, variations, fields, weather, panels):  # noqa: F821
        importlib.reload(_m)

import bpy

from . import baking, errors, fields, meshes, panels, settings, templates, variations, weather  # noqa: F401
from .baking import (CLOUDBAKE_OT_bake, _Bake, _error_text, bake_command,  # noqa: F401
                     objects_named_by_error, run_cloudbake, show_baked)
from .errors import TemplateError, require_template, select_only  # noqa: F401
from .fields import (CLOUDBAKE_OT_make_field, CLOUDBAKE_OT_scene_export, make_field,  # noqa: F401
                     scene_document)
from .meshes import _mesh_entries, _mesh_fingerprint, _meshes, add_mesh  # noqa: F401
from .panels import VIEW3D_PT_cloudbake_template
from .settings import (ADDON, CloudbakePreferences, CloudbakeTemplateSettings,  # noqa: F401
                       active_template, find_cloudbake)
from .templates import (CLOUDBAKE_OT_ellipsoid_add, CLOUDBAKE_OT_template_export,  # noqa: F401
                        CLOUDBAKE_OT_template_import, CLOUDBAKE_OT_template_new, _ellipsoids,
                        add_ellipsoid, export_template, import_template, new_template,
                        template_document, write_json_atomic)
from .variations import CLOUDBAKE_OT_variation_next, show_variation, variation_ellipsoids  # noqa: F401

# Registered after the settings (settings.register), which the operators and the panel read.
_classes = (CLOUDBAKE_OT_template_new, CLOUDBAKE_OT_ellipsoid_add, CLOUDBAKE_OT_template_import,
            CLOUDBAKE_OT_template_export, CLOUDBAKE_OT_bake, CLOUDBAKE_OT_variation_next,
            CLOUDBAKE_OT_make_field, CLOUDBAKE_OT_scene_export, *weather.classes, VIEW3D_PT_cloudbake_template)


def register():
    settings.register()
    for c in _classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
    settings.unregister()
