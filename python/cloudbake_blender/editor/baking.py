"""Baking: cloudbake run on the template written to a temporary file (in-process through the
cloudbake module where it imports, inprocess.py; else as a subprocess), the
bake operator (in the background with progress from the interface, to completion from a
script) and the baked grid shown as a volume object in place of the previous one.

From the interface, Esc cancels: the process is stopped and leaves no file. An error's JSON
pointers (/ellipsoids/N, /meshes/N) select the objects they name.
"""
import json
import os
import queue
import re
import shutil
import subprocess
import tempfile
import threading

import bpy
from bpy.props import BoolProperty, FloatProperty, StringProperty

from .. import importer
from . import inprocess
from .errors import TemplateError, select_only
from .meshes import _meshes
from .settings import active_template, find_cloudbake
from .templates import _ellipsoids, export_template

_POINTER = re.compile(r"/(ellipsoids|meshes)/(\d+)")
_PROGRESS = re.compile(r"progress (\d+)%")


def bake_command(coll, template_path, output, voxel_size):
    exe = find_cloudbake()
    if not exe:
        raise TemplateError("cloudbake not found: set its path in the add-on's preferences "
                            "(Edit > Preferences > Add-ons > cloudbake) or put it on PATH")
    cmd = [exe, template_path, "-o", output]
    if voxel_size > 0:
        cmd += ["--voxel-size", repr(float(voxel_size))]
    return cmd


def objects_named_by_error(coll, message):
    """The ellipsoid and mesh objects a cloudbake error's JSON pointers name (/ellipsoids/N,
    /meshes/N)."""
    kinds = {"ellipsoids": _ellipsoids(coll), "meshes": _meshes(coll)}
    out = []
    for m in _POINTER.finditer(message):
        obs, i = kinds[m.group(1)], int(m.group(2))
        if i < len(obs) and obs[i] not in out:
            out.append(obs[i])
    return out


def show_baked(context, coll, output):
    """Import the baked grid as a volume object, replacing the template's previous one."""
    old = coll.get("cloudbake_baked_object")
    if old and old in bpy.data.objects:
        ob_old = bpy.data.objects[old]
        data = ob_old.data
        bpy.data.objects.remove(ob_old, do_unlink=True)
        if data is not None and data.users == 0:
            bpy.data.volumes.remove(data)
    ob = importer.import_vdb(context, output, sequence=False)
    ob.name = "%s (baked)" % coll.name
    coll["cloudbake_baked_object"] = ob.name
    return ob


class _Bake:
    """One cloudbake run on a template written to a temporary file."""

    def __init__(self, coll, output, voxel_size):
        self.folder = tempfile.mkdtemp(prefix="cloudbake-editor-")
        self.template = os.path.join(self.folder, "%s.json" % bpy.path.clean_name(coll.name))
        export_template(coll, self.template)
        self.cmd = bake_command(coll, self.template, output, voxel_size)
        self.output = output
        self.voxel_size = voxel_size
        self.frames = None
        with open(self.template) as f:
            animated = "animation" in json.load(f)
        if animated:
            # An animated template: the bake previews the scene's current frame, OUT_000F.vdb.
            frame = max(0, bpy.context.scene.frame_current)
            self.cmd += ["--frames", str(frame)]
            self.frames = frame
            base, ext = os.path.splitext(output)
            self.output = "%s_%04d%s" % (base, frame, ext)

    def env(self):
        env = dict(os.environ)
        env["CLOUDBAKE_PROGRESS"] = "lines"
        return env

    def cleanup(self):
        shutil.rmtree(self.folder, ignore_errors=True)


def _error_text(stderr):
    lines = [ln for ln in stderr.splitlines() if ln.strip() and not _PROGRESS.search(ln)]
    return "\n".join(lines[-4:]) or "cloudbake failed"


class CLOUDBAKE_OT_bake(bpy.types.Operator):
    """Bake the active cloud template with cloudbake and show the result as a volume"""
    bl_idname = "cloudbake.bake"
    bl_label = "Bake cloud"
    filepath: StringProperty(subtype="FILE_PATH", description="The .vdb to write")
    voxel_size: FloatProperty(name="Voxel size (m)", default=0.0, min=0.0,
                              description="0: the template's own voxel size")
    preview: BoolProperty(name="Preview", default=False,
                          description="Bake at the template's preview voxel size")

    _timer = None
    _proc = None
    _bake = None
    _lines = None

    def _setup(self, context):
        coll = active_template(context)
        if coll is None:
            raise TemplateError("no active cloud template: make one with cloudbake.template_new")
        out = bpy.path.abspath(self.filepath) if self.filepath else os.path.join(
            bpy.app.tempdir or tempfile.gettempdir(), bpy.path.clean_name(coll.name) + ".vdb")
        voxel = self.voxel_size if self.voxel_size > 0 else (
            coll.cloudbake_template.preview_voxel_size if self.preview else 0.0)
        return coll, _Bake(coll, out, voxel)

    def _finish(self, context, coll, bake, returncode, stderr):
        bake.cleanup()
        if returncode != 0:
            msg = _error_text(stderr)
            obs = objects_named_by_error(coll, msg)
            if obs:
                select_only(context, obs)
                msg += " (selected: %s)" % ", ".join(o.name for o in obs)
            self.report({"ERROR"}, msg)
            return {"CANCELLED"}
        show_baked(context, coll, bake.output)
        self.report({"INFO"}, "Baked %s" % bake.output)
        return {"FINISHED"}

    def execute(self, context):
        try:
            coll, bake = self._setup(context)
        except TemplateError as e:
            select_only(context, e.objects)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        # In Blender's process where the cloudbake module imports (inprocess.py), else the executable.
        p = inprocess.run(bake) or subprocess.run(bake.cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                                  universal_newlines=True, env=bake.env())
        return self._finish(context, coll, bake, p.returncode, p.stderr)

    def invoke(self, context, event):
        try:
            self._coll, self._bake = self._setup(context)
        except TemplateError as e:
            select_only(context, e.objects)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self._proc = inprocess.popen(self._bake) or subprocess.Popen(
            self._bake.cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, universal_newlines=True, env=self._bake.env())
        self._lines = queue.Queue()
        self._stderr = []

        def pump(stream, q):
            for line in stream:
                q.put(line)
            if hasattr(stream, "close"):
                stream.close()

        threading.Thread(target=pump, args=(self._proc.stderr, self._lines), daemon=True).start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 100)
        context.workspace.status_text_set("cloudbake: baking %s (Esc cancels)" % self._coll.name)
        return {"RUNNING_MODAL"}

    def _end(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == "ESC":
            self._proc.terminate()  # cloudbake removes its temporary output on SIGTERM
            self._proc.wait()
            self._end(context)
            self._bake.cleanup()
            self.report({"WARNING"}, "Bake cancelled: nothing written")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        while not self._lines.empty():
            line = self._lines.get()
            self._stderr.append(line)
            m = _PROGRESS.search(line)
            if m:
                percent = int(m.group(1))
                context.window_manager.progress_update(percent)
                context.workspace.status_text_set("cloudbake: baking %s %d%% (Esc cancels)" % (self._coll.name, percent))
        if self._proc.poll() is None:
            return {"RUNNING_MODAL"}
        self._proc.wait()
        while not self._lines.empty():
            self._stderr.append(self._lines.get())
        self._end(context)
        return self._finish(context, self._coll, self._bake, self._proc.returncode, "".join(self._stderr))


def run_cloudbake(args, cwd=None):
    exe = find_cloudbake()
    if not exe:
        raise TemplateError("cloudbake not found: set its path in the add-on's preferences or put it on PATH")
    p = subprocess.run([exe] + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                       universal_newlines=True, cwd=cwd)
    if p.returncode != 0:
        raise TemplateError(_error_text(p.stderr))
    return p.stdout
