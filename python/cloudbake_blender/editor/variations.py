"""Variations before a bake: the template's ellipsoids varied by its variation seed
(eq. 2.50-2.55) as cloudbake varies them, outlined as wire spheres, and the operator that
steps the seed."""
import json
import os
import shutil
import tempfile

import bpy
from bpy.props import IntProperty

from .. import convert
from .baking import run_cloudbake
from .errors import TemplateError, require_template, select_only
from .templates import export_template


def variation_ellipsoids(coll):
    """The template's ellipsoids varied by its variation seed (eq. 2.50-2.55), as cloudbake
    varies them (`cloudbake --print-instances`): [(center, radii)] in y-up metres."""
    folder = tempfile.mkdtemp(prefix="cloudbake-editor-")
    try:
        path = os.path.join(folder, "template.json")
        export_template(coll, path)
        out = json.loads(run_cloudbake([path, "--print-instances"]))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    inst = out["instances"][0]
    return [(e["center"], e["radii"]) for e in inst["ellipsoids"]]


def show_variation(context, coll):
    """Outlines of the varied ellipsoids in the template's child collection "… variation"
    (wire spheres, not part of the template), replacing the previous preview."""
    name = "%s variation" % coll.name
    prev = coll.children.get(name)
    if prev is None:
        prev = bpy.data.collections.new(name)
        coll.children.link(prev)
    for ob in list(prev.objects):
        bpy.data.objects.remove(ob, do_unlink=True)
    for i, (c, r) in enumerate(variation_ellipsoids(coll)):
        ob = bpy.data.objects.new("%s.%d" % (name, i), None)
        ob.empty_display_type = "SPHERE"
        ob.empty_display_size = 1.0
        ob.location = convert.yup_to_zup(c)
        ob.scale = convert.radii_yup_to_zup(r)
        ob.hide_select = True
        ob.hide_render = True
        prev.objects.link(ob)
    return prev


class CLOUDBAKE_OT_variation_next(bpy.types.Operator):
    """Next variation: increase the template's variation seed and outline the varied
    ellipsoids (eq. 2.50-2.55) before any bake"""
    bl_idname = "cloudbake.variation_next"
    bl_label = "Next variation"
    bl_options = {"REGISTER", "UNDO"}
    step: IntProperty(name="Step", default=1, description="How much to add to the seed (-1: previous)")

    def execute(self, context):
        coll = require_template(self, context)
        if coll is None:
            return {"CANCELLED"}
        t = coll.cloudbake_template
        t.variation_seed = max(0, t.variation_seed + self.step)
        if t.variation_position == 0 and t.variation_radius == 0:
            # The thesis's factors (eq. 2.50-2.55) when the template has none.
            t.variation_position, t.variation_radius = 0.5, 0.1
        try:
            show_variation(context, coll)
        except TemplateError as e:
            select_only(context, e.objects)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, "Variation seed %d" % t.variation_seed)
        return {"FINISHED"}
