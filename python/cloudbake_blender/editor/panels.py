"""The sidebar panel (3D view, N > cloudbake): the active template's settings and the
editor's operators."""
import bpy

from .baking import CLOUDBAKE_OT_bake
from .fields import CLOUDBAKE_OT_make_field, CLOUDBAKE_OT_scene_export
from .settings import active_template
from .templates import (CLOUDBAKE_OT_ellipsoid_add, CLOUDBAKE_OT_template_export,
                        CLOUDBAKE_OT_template_import, CLOUDBAKE_OT_template_new)
from .variations import CLOUDBAKE_OT_variation_next


class VIEW3D_PT_cloudbake_template(bpy.types.Panel):
    bl_label = "Cloud template"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "cloudbake"

    def draw(self, context):
        layout = self.layout
        layout.prop(context.scene, "cloudbake_active_template", text="Template")
        row = layout.row(align=True)
        row.operator(CLOUDBAKE_OT_template_new.bl_idname, text="New", icon="ADD")
        row.operator(CLOUDBAKE_OT_template_import.bl_idname, text="Import", icon="IMPORT")
        row.operator(CLOUDBAKE_OT_template_export.bl_idname, text="Export", icon="EXPORT")
        coll = active_template(context)
        if coll is None:
            return
        t = coll.cloudbake_template
        layout.operator(CLOUDBAKE_OT_ellipsoid_add.bl_idname, icon="MESH_UVSPHERE")
        col = layout.column()
        for prop in ("template_name", "voxel_size", "preview_voxel_size", "density_scale"):
            col.prop(t, prop)
        box = layout.box()
        box.label(text="Noise")
        for prop in ("noise_seed", "noise_space", "noise_scale", "noise_feature_size", "noise_octaves"):
            box.prop(t, prop)
        box = layout.box()
        box.label(text="Threshold")
        box.prop(t, "threshold_boundary")
        box.prop(t, "threshold_falloff")
        box = layout.box()
        box.label(text="Variation (eq. 2.50-2.55)")
        for prop in ("variation_seed", "variation_position", "variation_radius", "variation_connected"):
            box.prop(t, prop)
        row = box.row(align=True)
        row.operator(CLOUDBAKE_OT_variation_next.bl_idname, text="Previous", icon="TRIA_LEFT").step = -1
        row.operator(CLOUDBAKE_OT_variation_next.bl_idname, text="Next variation", icon="TRIA_RIGHT").step = 1
        box = layout.box()
        box.label(text="Animation (bakes the current frame)")
        for prop in ("animation_frames", "animation_fps", "animation_wind", "animation_evolution"):
            box.prop(t, prop)
        row = layout.row(align=True)
        row.operator(CLOUDBAKE_OT_make_field.bl_idname, icon="OUTLINER_OB_GROUP_INSTANCE")
        row.operator(CLOUDBAKE_OT_scene_export.bl_idname, text="Export scene", icon="EXPORT")
        row = layout.row(align=True)
        op = row.operator(CLOUDBAKE_OT_bake.bl_idname, text="Preview", icon="PLAY")
        op.preview = True
        row.operator(CLOUDBAKE_OT_bake.bl_idname, text="Bake", icon="RENDER_STILL")
