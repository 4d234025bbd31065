"""Shared fixtures of the Python module's tests: the executables to compare with, the repository.

CTest (tests/python/CMakeLists.txt) passes the executables in CLOUDBAKE_EXE and
CLOUDRENDER_EXE and puts the built package on PYTHONPATH.
"""
import os
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _exe(var, name):
    path = os.environ.get(var) or os.path.join(ROOT, "build", name.split("/")[0], name.split("/")[1])
    if not os.access(path, os.X_OK):
        pytest.fail("%s: %s is not an executable (set %s)" % (name, path, var))
    return path


@pytest.fixture(scope="session")
def cloudbake_exe():
    return _exe("CLOUDBAKE_EXE", "bake/cloudbake")


@pytest.fixture(scope="session")
def cloudrender_exe():
    return _exe("CLOUDRENDER_EXE", "render/cloudrender")


def run(args, **kw):
    """Run a program; (exit status, stdout, stderr) as text."""
    p = subprocess.run(args, capture_output=True, **kw)
    return p.returncode, p.stdout.decode("utf-8", "replace"), p.stderr.decode("utf-8", "replace")


def read(path):
    with open(path, "rb") as f:
        return f.read()


def read_exr(path):
    """An EXR's pixels as cloudrender wrote them (half floats), as a NumPy array."""
    import numpy as np
    OIIO = pytest.importorskip("OpenImageIO")
    image = OIIO.ImageInput.open(path)
    assert image, OIIO.geterror()
    pixels = image.read_image("half")
    image.close()
    return np.asarray(pixels)
