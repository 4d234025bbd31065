"""Live settings of an imported cloud: bpy.types.Object.cloudbake (a PropertyGroup).

    ob.cloudbake.kappa           extinction per metre per unit density (cloudrender's κ)
    ob.cloudbake.density_scale   multiplier of the grid's density values

Changing either rewrites the volume material (importer.update_material): the Principled
Volume's Density becomes kappa * density_scale / scale, scale being the import's scene
units per metre. The panel sits in the Properties editor's Volume data tab.
"""
import bpy
from bpy.props import FloatProperty, PointerProperty

from . import importer


def _update(self, context):
    ob = self.id_data
    if isinstance(ob, bpy.types.Object) and ob.type == "VOLUME":
        importer.update_material(ob)


class CloudbakeVolumeSettings(bpy.types.PropertyGroup):
    """cloudbake's extinction settings of a volume object"""
    kappa: FloatProperty(
        name="Kappa (1/m)", default=importer.DEFAULT_KAPPA, min=1e-9, soft_max=1.0,
        precision=5, update=_update,
        description="Extinction per metre per unit of density, as cloudrender's --kappa")
    density_scale: FloatProperty(
        name="Density scale", default=1.0, min=0.0, soft_max=10.0, precision=4,
        update=_update,
        description="Multiplier of the grid's density values (1: as baked)")


class DATA_PT_cloudbake(bpy.types.Panel):
    """cloudbake settings in the volume's data tab"""
    bl_idname = "DATA_PT_cloudbake"
    bl_label = "cloudbake"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "data"

    @classmethod
    def poll(cls, context):
        ob = context.object
        return ob is not None and ob.type == "VOLUME"

    def draw(self, context):
        ob = context.object
        layout = self.layout
        layout.use_property_split = True
        layout.prop(ob.cloudbake, "kappa")
        layout.prop(ob.cloudbake, "density_scale")
        pv = importer.volume_material_node(ob)
        row = layout.row()
        row.enabled = False
        row.label(text="Density %.6g per scene unit" % pv.inputs["Density"].default_value
                  if pv else "No Principled Volume material")


classes = (CloudbakeVolumeSettings, DATA_PT_cloudbake)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    bpy.types.Object.cloudbake = PointerProperty(type=CloudbakeVolumeSettings)


def unregister():
    del bpy.types.Object.cloudbake
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
