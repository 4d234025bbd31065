"""cloudbake for Blender: import baked clouds (OpenVDB fog volumes) and cloudbake scenes.

File > Import > cloudbake VDB (.vdb)     -> bpy.ops.import_scene.cloudbake_vdb(filepath=...)
File > Import > cloudbake scene (.json)  -> bpy.ops.import_scene.cloudbake_scene(filepath=...)
    camera, sun and sky; the cloud's albedo and phase anisotropy; a render that looks like
    the docs' pictures (scene_setup.setup_render: Cycles, 32 volume bounces, Standard view
    transform, the denoiser only where Blender has one); the start-up cube and light
    removed from an otherwise untouched start-up scene.

Both operators work from the interface and headless (`blender -b`). The cloud editor
(the editor/ package: templates as collections of ellipsoid empties, bpy.ops.cloudbake.*) is in
the 3D view's sidebar, tab cloudbake. Conventions
(y-up metres, kappa, half-voxel shift) are documented in importer.py and docs/blender.md.
Scene files are read through scene_format.py by schema/scene.schema.json (defaults
included). An imported cloud has live settings, ob.cloudbake.kappa and
.density_scale (properties.py), shown in the Volume data tab; changing them rewrites
the material.
"""

bl_info = {
    "name": "cloudbake",
    "author": "cloudbake developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "File > Import > cloudbake VDB / cloudbake scene",
    "description": "Import clouds baked by cloudbake (OpenVDB) upright with a Cycles "
                   "volume material, and camera, sun and sky from a cloudbake scene file",
    "category": "Import-Export",
}

if "bpy" in locals():  # support F3 > Reload Scripts
    import importlib
    importlib.reload(scene_format)  # noqa: F821
    importlib.reload(grid_info)  # noqa: F821
    importlib.reload(convert)  # noqa: F821
    importlib.reload(importer)  # noqa: F821
    importlib.reload(render_setup)  # noqa: F821
    importlib.reload(ocean_setup)  # noqa: F821
    importlib.reload(scene_setup)  # noqa: F821
    importlib.reload(properties)  # noqa: F821
    importlib.reload(template_io)  # noqa: F821
    importlib.reload(editor)  # noqa: F821

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from . import convert, grid_info, importer, properties, scene_format  # noqa: F401
from . import ocean_setup, render_setup, scene_setup  # noqa: F401
from . import editor, template_io  # noqa: F401


class IMPORT_SCENE_OT_cloudbake_vdb(bpy.types.Operator, ImportHelper):
    """Import a cloudbake VDB (or any fog-volume VDB) with a Cycles volume material"""
    bl_idname = "import_scene.cloudbake_vdb"
    bl_label = "Import cloudbake VDB"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filename_ext = ".vdb"
    filter_glob: StringProperty(default="*.vdb", options={"HIDDEN"})

    kappa: FloatProperty(
        name="Kappa (1/m)", default=importer.DEFAULT_KAPPA, min=1e-9, soft_max=1.0,
        precision=5,
        description="Extinction per metre per unit of density, as cloudrender's --kappa")
    scale: FloatProperty(
        name="Scale (units/m)", default=1.0, min=1e-9, soft_min=1e-4, soft_max=10.0,
        precision=5, description="Scene units per metre; the density multiplier is "
                                 "kappa / scale so the cloud's optical depth is kept")
    sequence: BoolProperty(
        name="Numbered files as sequence", default=True,
        description="Read cloud_0001.vdb, cloud_0002.vdb, ... (cloudbake --variations) "
                    "as a volume sequence, one file per frame")
    half_voxel: EnumProperty(
        name="Half-voxel shift",
        items=[("AUTO", "cloudbake grids", "Shift cloudbake grids only"),
               ("ON", "Always", "Shift every grid by -1/2 voxel"),
               ("OFF", "Never", "Place the grid as Blender reads it")],
        default="AUTO",
        description="Move the object by -1/2 voxel so Cycles' cell-centred sampling "
                    "matches OpenVDB's vertex-centred voxels")
    grid: StringProperty(
        name="Grid", default="",
        description="Grid to render (empty: 'density', else the first float grid)")

    def execute(self, context):
        try:
            ob = importer.import_vdb(context, self.filepath, kappa=self.kappa,
                                     scale=self.scale, sequence=self.sequence,
                                     half_voxel=self.half_voxel, grid_name=self.grid)
        except importer.ImportFailed as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        for o in context.selected_objects:
            o.select_set(False)
        ob.select_set(True)
        context.view_layer.objects.active = ob
        self.report({"INFO"}, "Imported %s (%s)" % (ob.name, "cloudbake grid, upright"
                    if "cloudbake_version" in ob else "foreign grid, as is"))
        return {"FINISHED"}


class IMPORT_SCENE_OT_cloudbake_scene(bpy.types.Operator, ImportHelper):
    """Set up camera, sun, sky, the cloud's shading and a Cycles render from a cloudbake
    scene file (a camera without a position frames the active volume, else the scene's
    cloudbake volume; the start-up cube and light go from an untouched start-up scene)"""
    bl_idname = "import_scene.cloudbake_scene"
    bl_label = "Set up cloudbake scene"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})
    scale: FloatProperty(name="Scale (units/m)", default=1.0, min=1e-9, precision=5,
                         description="Scene units per metre, as for the VDB import")

    def execute(self, context):
        try:
            _, made = scene_setup.setup_from_scene(context, self.filepath, self.scale)
        except scene_setup.SceneError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, "Set up %s" % ", ".join(made))
        return {"FINISHED"}


def _menu_import(self, context):
    self.layout.operator(IMPORT_SCENE_OT_cloudbake_vdb.bl_idname, text="cloudbake VDB (.vdb)")
    self.layout.operator(IMPORT_SCENE_OT_cloudbake_scene.bl_idname,
                         text="cloudbake scene (.json)")


_classes = (IMPORT_SCENE_OT_cloudbake_vdb, IMPORT_SCENE_OT_cloudbake_scene)


def register():
    properties.register()
    editor.register()
    for c in _classes:
        bpy.utils.register_class(c)
    bpy.types.TOPBAR_MT_file_import.append(_menu_import)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(_menu_import)
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
    editor.unregister()
    properties.unregister()
