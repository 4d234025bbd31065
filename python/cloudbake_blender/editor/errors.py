"""How the editor reports a problem: TemplateError names the objects at fault, and the
operators select them (select_only) so the user sees which ellipsoid or mesh it is."""
from .settings import active_template


class TemplateError(ValueError):
    """A template the editor cannot export or bake; the message names the object."""

    def __init__(self, message, objects=()):
        super().__init__(message)
        self.objects = list(objects)


def select_only(context, obs):
    for o in context.view_layer.objects:
        o.select_set(False)
    for o in obs:
        if o.name in context.view_layer.objects:
            o.select_set(True)
            context.view_layer.objects.active = o


def require_template(op, context):
    """The active template, or None after reporting that there is none."""
    coll = active_template(context)
    if coll is None:
        op.report({"ERROR"}, "no active cloud template: make one with cloudbake.template_new")
    return coll
