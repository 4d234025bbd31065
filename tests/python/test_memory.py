"""The leaf buffers of a Grid live in a huge-page arena the Grid owns (bake/src/bake/leaf_arena.h):
the grid's values stay valid as long as any Grid object refers to them, whatever else is baked
or freed meanwhile; OpenVDB never frees a buffer it did not allocate; and a first bake in a
fresh process takes a page fault per huge page of leaves, not one per 4 KiB.
"""
import gc
import os
import subprocess
import sys

import numpy as np
import pytest

import cloudbake
from conftest import ROOT

HUMILIS = os.path.join(ROOT, "examples", "cumulus_humilis.json")


def test_grids_outlive_each_other(tmp_path):
    first = cloudbake.bake(HUMILIS, voxel_size=30, seed=1)
    reference = first.to_numpy()
    reference_bytes = first.to_bytes()
    others = [cloudbake.bake(HUMILIS, voxel_size=30, seed=s) for s in (2, 3, 4)]
    del others[1]
    gc.collect()
    # A copy of the Python object shares the grid; deleting one keeps the values for the other.
    alias = [first][0]
    del first
    gc.collect()
    assert np.array_equal(alias.to_numpy(), reference)
    assert alias.to_bytes() == reference_bytes
    assert all(g.active_voxel_count > 0 for g in others)
    # A sequence's frames (their velocity grids beside the density's arena) freed out of order.
    frames = cloudbake.bake(os.path.join(ROOT, "examples", "cumulus_congestus_growing.json"), voxel_size=150, frames="3-5")
    kept = frames[1]
    kept_bytes = kept.to_bytes()
    del frames
    gc.collect()
    assert kept.has_velocity and kept.to_bytes() == kept_bytes


def test_pyopenvdb_copy_is_independent():
    pyopenvdb = pytest.importorskip("pyopenvdb")
    grid = cloudbake.bake(HUMILIS, voxel_size=30)
    expected = grid.to_numpy()
    theirs = grid.to_pyopenvdb()
    lo, _ = grid.active_bbox
    del grid
    gc.collect()
    cloudbake.bake(HUMILIS, voxel_size=30, seed=9)  # reuses nothing of the freed arena
    dense = np.zeros(expected.shape, dtype=np.float32)
    theirs.copyToArray(dense, ijk=tuple(lo))
    assert isinstance(theirs, pyopenvdb.FloatGrid)
    assert np.array_equal(dense, expected)


FAULTS = """
import resource, sys
import cloudbake
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
grid = cloudbake.bake(sys.argv[1], voxel_size=6)
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before, grid.leaf_count)
"""


def thp_mode():
    try:
        with open("/sys/kernel/mm/transparent_hugepage/enabled") as f:
            return f.read().split("[")[1].split("]")[0]
    except (OSError, IndexError):
        return "never"


@pytest.mark.skipif(thp_mode() == "never", reason="transparent huge pages are off on this machine")
def test_first_bake_faults_per_huge_page():
    # A fresh process: nothing freed before that the heap could hand out again.
    out = subprocess.run([sys.executable, "-c", FAULTS, HUMILIS], capture_output=True, universal_newlines=True,
                         env=os.environ, check=True).stdout
    faults, leaves = (int(v) for v in out.split())
    # The leaves' values alone are leaves × 2 KiB: from 4 KiB pages that would be leaves / 2
    # faults. In huge pages they are a few dozen; what remains is the nodes, the task list and
    # the threads' stacks.
    assert leaves > 4000
    assert faults < leaves / 3, (faults, leaves)
