"""The editor's bake in Blender's own process, through the `cloudbake` Python module, where
it imports (Debian's Blender runs the system Python, for which the module is built); the
cloudbake executable as a subprocess where it does not.

The module is looked for on sys.path, then beside the executable the add-on found: the build
tree's python/ (build/bake/cloudbake → build/python) and an install's
lib/python3/dist-packages (bin/cloudbake → lib/python3/dist-packages).
CLOUDBAKE_BLENDER_SUBPROCESS=1 forces the subprocess (for tests, and to compare the routes).

popen() and run() stand in for subprocess.Popen and subprocess.run on a _Bake (baking.py):
the same progress lines ("baking: progress N%") and error text ("cloudbake: message") the
executable writes on stderr, the same exit codes, the same file; terminate() stops the bake
at its next progress report, before anything is written.
"""
import os
import queue
import sys
import threading

from .settings import find_cloudbake

_module = None
_looked = False


def module():
    """The cloudbake module, or None (not found, not importable here, or the subprocess forced)."""
    global _module, _looked
    if os.environ.get("CLOUDBAKE_BLENDER_SUBPROCESS") == "1":
        return None
    if _looked:
        return _module
    _looked = True
    exe = find_cloudbake()
    extra = []
    if exe:
        here = os.path.dirname(os.path.realpath(exe))
        extra = [os.path.normpath(os.path.join(here, "..", "python")),
                 os.path.normpath(os.path.join(here, "..", "lib", "python3", "dist-packages"))]
    for folder in [None] + extra:
        if folder is not None:
            if not os.path.isfile(os.path.join(folder, "cloudbake", "__init__.py")):
                continue
            if folder not in sys.path:
                sys.path.insert(0, folder)
        try:
            import cloudbake
        except ImportError:
            continue
        if hasattr(cloudbake, "bake") and hasattr(cloudbake, "Grid"):
            _module = cloudbake
            return _module
    return None


class _Stop(Exception):
    pass


class InProcess:
    """A bake on a thread of Blender's process, with subprocess.Popen's interface."""

    def __init__(self, cb, bake):
        self._cb, self._bake = cb, bake
        self._lines = queue.Queue()
        self._stop = threading.Event()
        self._percent = -1
        self.returncode = None
        self.stderr = iter(self._lines.get, None)  # lines until the bake ends
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _progress(self, fraction):
        if self._stop.is_set():
            raise _Stop()
        percent = int(fraction * 100)
        if percent != self._percent:
            self._percent = percent
            self._lines.put("baking: progress %d%%\n" % percent)

    def _run(self):
        b = self._bake
        try:
            grids = self._cb.bake(b.template, voxel_size=b.voxel_size or None, frames=b.frames,
                                  progress=self._progress)
            if self._stop.is_set():
                raise _Stop()
            (grids[0] if isinstance(grids, list) else grids).write(b.output)
            self.returncode = 0
        except _Stop:
            self.returncode = 143  # what cloudbake exits with on SIGTERM
        except self._cb.CloudbakeError as e:
            self._lines.put("cloudbake: %s\n" % e)
            self.returncode = e.exit_code
        except Exception as e:  # an internal error, as the executable reports one
            self._lines.put("cloudbake: internal error: %s\n" % e)
            self.returncode = 1
        finally:
            self._lines.put(None)

    def poll(self):
        return None if self._thread.is_alive() else self.returncode

    def wait(self, timeout=None):
        self._thread.join(timeout)
        return self.returncode

    def terminate(self):
        self._stop.set()


class _Completed:
    def __init__(self, returncode, stderr):
        self.returncode, self.stderr = returncode, stderr


def popen(bake):
    """An InProcess bake of `bake` (a baking._Bake), or None where the module is not available."""
    cb = module()
    return InProcess(cb, bake) if cb else None


def run(bake):
    """The bake to completion, like subprocess.run (returncode, stderr), or None without the module."""
    p = popen(bake)
    if p is None:
        return None
    stderr = "".join(p.stderr)
    p.wait()
    return _Completed(p.returncode, stderr)
