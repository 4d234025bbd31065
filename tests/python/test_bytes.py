"""cloudbake.bake() + Grid.write() give the CLI's bytes, for every example.

Each example is baked at a coarse voxel size (a few seconds for all of them): the CLI with
--voxel-size, the module with voxel_size=. Also: seeds, a sequence's frames, NanoVDB and
half floats, 1 thread against 2, and what a Grid says of itself against its file.
"""
import glob
import os

import numpy as np
import pytest

import cloudbake
from conftest import ROOT, read, run

# Coarse voxel sizes (metres) that keep each bake well under a second; examples not listed
# get DEFAULT_VOXEL.
COARSE = {
    "cumulus_congestus.json": 48, "cumulus_congestus_growing.json": 48, "cumulus_humilis.json": 32,
    "cumulus_mediocris.json": 36, "sky_100km.json": 200,
}
DEFAULT_VOXEL = 100
# Sequences: two frames are enough to compare numbering, times and velocity.
FRAMES = {"cumulus_congestus_growing.json": "3-4"}


def examples():
    files = sorted(glob.glob(os.path.join(ROOT, "examples", "**", "*.json"), recursive=True))
    assert len(files) >= 10, "the examples were not found under " + ROOT
    return files


@pytest.mark.parametrize("path", examples(), ids=lambda p: os.path.relpath(p, os.path.join(ROOT, "examples")))
def test_example_bytes(path, tmp_path, cloudbake_exe):
    name = os.path.basename(path)
    voxel = COARSE.get(name, DEFAULT_VOXEL)
    frames = FRAMES.get(name)
    cli = str(tmp_path / "cli.vdb")
    args = [cloudbake_exe, path, "--voxel-size", str(voxel), "-o", cli, "-q"]
    if frames:
        args += ["--frames", frames]
    status, _, err = run(args)
    assert status == 0, err
    result = cloudbake.bake(path, voxel_size=voxel, frames=frames)
    if frames:
        first, last = (int(f) for f in frames.split("-"))
        assert isinstance(result, list) and [g.frame for g in result] == list(range(first, last + 1))
        for g in result:
            ours = str(tmp_path / ("py_%04d.vdb" % g.frame))
            g.write(ours)
            assert g.has_velocity
            assert read(ours) == read(str(tmp_path / ("cli_%04d.vdb" % g.frame))), "frame %d differs" % g.frame
    else:
        assert isinstance(result, cloudbake.Grid) and result.frame is None
        ours = str(tmp_path / "py.vdb")
        result.write(ours)
        assert read(ours) == read(cli)
        assert result.to_bytes() == read(cli)


def test_seed_half_and_nanovdb(tmp_path, cloudbake_exe):
    path = os.path.join(ROOT, "examples", "cumulus_mediocris.json")
    for ext, flags in ((".vdb", ["--half"]), (".nvdb", []), (".nvdb", ["--half"])):
        cli = str(tmp_path / ("cli" + ext))
        status, _, err = run([cloudbake_exe, path, "--voxel-size", "45", "--seed", "17", "-o", cli, "-q"] + flags)
        assert status == 0, err
        ours = str(tmp_path / ("py" + ext))
        cloudbake.bake(path, voxel_size=45, seed=17).write(ours, half="--half" in flags)
        assert read(ours) == read(cli), (ext, flags)
    # Another seed is another cloud: the comparison above can fail.
    assert cloudbake.bake(path, voxel_size=45, seed=18).to_bytes() != cloudbake.bake(path, voxel_size=45, seed=17).to_bytes()


def test_threads_identical():
    path = os.path.join(ROOT, "examples", "field_humilis.json")
    one = cloudbake.bake(path, voxel_size=60, threads=1)
    two = cloudbake.bake(path, voxel_size=60, threads=2)
    assert one.active_voxel_count > 1000
    assert one.to_bytes() == two.to_bytes()
    assert np.array_equal(one.to_numpy(), two.to_numpy())


def test_grid_properties_match_pyopenvdb(tmp_path):
    vdb = pytest.importorskip("pyopenvdb")
    g = cloudbake.bake(os.path.join(ROOT, "examples", "cumulus_humilis.json"), voxel_size=40)
    theirs = g.to_pyopenvdb()
    assert theirs.activeVoxelCount() == g.active_voxel_count > 0
    lo, hi = theirs.evalActiveVoxelBoundingBox()
    assert (tuple(lo), tuple(hi)) == (tuple(g.active_bbox[0]), tuple(g.active_bbox[1]))
    assert np.allclose(np.array(theirs.transform.indexToWorld((1, 2, 3))), np.array([1, 2, 3, 1]) @ g.transform[:, :3])
    assert theirs.transform.voxelSize()[0] == g.voxel_size == 40
    for key, value in g.metadata.items():
        assert theirs[key] == value, key
    # to_numpy() is pyopenvdb's copyToArray: [x, y, z] from the box's minimum.
    dense = g.to_numpy()
    expected = np.zeros(dense.shape, dtype=np.float32)
    theirs.copyToArray(expected, ijk=tuple(lo))
    assert dense.shape == tuple(h - l + 1 for l, h in zip(lo, hi))
    assert np.array_equal(dense, expected)
    box = ((lo[0] + 3, lo[1] + 2, lo[2] + 1), (lo[0] + 9, lo[1] + 5, lo[2] + 4))
    assert np.array_equal(g.to_numpy(box), dense[3:10, 2:6, 1:5])
