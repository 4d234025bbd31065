"""Levels of detail and motion blur through the module: bake(lod=N) writes the bytes of
`cloudbake --lod N`; render() with lod_bias / no_lod and with a shutter gives cloudrender's
pixels for the same flags.
"""
import os

import numpy as np
import pytest

import cloudbake
from conftest import ROOT, read, read_exr, run

OIIO = pytest.importorskip("OpenImageIO")

HUMILIS = os.path.join(ROOT, "examples", "cumulus_humilis.json")
GROWING = os.path.join(ROOT, "examples", "cumulus_congestus_growing.json")


def half(a):
    return np.asarray(a, dtype=np.float16)


@pytest.mark.parametrize("lod", [2, 4])
def test_lod_bytes(lod, tmp_path, cloudbake_exe):
    cli = str(tmp_path / "cli.vdb")
    status, _, err = run([cloudbake_exe, HUMILIS, "--voxel-size", "25", "--lod", str(lod), "-o", cli, "-q"])
    assert status == 0, err
    grid = cloudbake.bake(HUMILIS, voxel_size=25, lod=lod)
    assert grid.metadata["cloudbake_lod_levels"] == lod
    ours = str(tmp_path / "py.vdb")
    grid.write(ours)
    assert read(ours) == read(cli)
    # Without lod the file is the grid alone: shorter, and not the same bytes.
    assert len(cloudbake.bake(HUMILIS, voxel_size=25).to_bytes()) < len(read(cli))


def test_lod_frames_bytes(tmp_path, cloudbake_exe):
    status, _, err = run([cloudbake_exe, GROWING, "--voxel-size", "100", "--frames", "3-3", "--lod", "2",
                          "-o", str(tmp_path / "cli.vdb"), "-q"])
    assert status == 0, err
    (grid,) = cloudbake.bake(GROWING, voxel_size=100, frames=3, lod=2)
    assert grid.to_bytes() == read(str(tmp_path / "cli_0003.vdb"))


@pytest.mark.parametrize("lod", [0, 17])
def test_bad_lod(lod):
    with pytest.raises(cloudbake.InputError) as e:
        cloudbake.bake(HUMILIS, voxel_size=100, lod=lod)
    assert e.value.exit_code == 2
    assert str(e.value).startswith("lod %d: expected 1 to 16 levels" % lod)


# A far camera, so that the levels of detail are used, with the flags under test.
FAR = dict(cli=["--camera", "0,1200,20000", "--look-at", "0,1200,0", "--fov", "20"],
           py=dict(camera=(0, 1200, 20000), look_at=(0, 1200, 0), fov=20))
VARIANTS = {
    "levels": dict(cli=[], py={}),
    "lod bias -1": dict(cli=["--lod-bias", "-1"], py=dict(lod_bias=-1)),
    "no lod": dict(cli=["--no-lod"], py=dict(no_lod=True)),
}


@pytest.fixture(scope="module")
def lod_grid(tmp_path_factory, cloudbake_exe):
    folder = tmp_path_factory.mktemp("lod")
    vdb = str(folder / "lod.vdb")
    status, _, err = run([cloudbake_exe, HUMILIS, "--voxel-size", "12", "--lod", "4", "-o", vdb, "-q"])
    assert status == 0, err
    return cloudbake.bake(HUMILIS, voxel_size=12, lod=4), vdb, folder


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_lod_render_equals_cli(name, lod_grid, cloudrender_exe):
    grid, vdb, folder = lod_grid
    v = VARIANTS[name]
    exr = str(folder / (name.replace(" ", "_").replace(".", "") + ".exr"))
    status, _, err = run([cloudrender_exe, vdb, "--res", "96x64", "-o", exr, "-q"] + FAR["cli"] + v["cli"])
    assert status == 0, err
    expected = read_exr(exr)
    ours = cloudbake.render(grid, res=(96, 64), **FAR["py"], **v["py"])
    assert np.array_equal(half(ours), expected)
    assert np.array_equal(half(cloudbake.render(vdb, res=(96, 64), **FAR["py"], **v["py"])), expected)


def test_lod_options_change_the_image(lod_grid):
    grid = lod_grid[0]
    levels = cloudbake.render(grid, res=(96, 64), **FAR["py"])
    assert not np.array_equal(levels, cloudbake.render(grid, res=(96, 64), no_lod=True, **FAR["py"]))
    assert not np.array_equal(levels, cloudbake.render(grid, res=(96, 64), lod_bias=-1, **FAR["py"]))


@pytest.mark.parametrize("shutter", [0.5, 2])
def test_shutter_equals_cli(shutter, tmp_path, cloudbake_exe, cloudrender_exe):
    status, _, err = run([cloudbake_exe, GROWING, "--voxel-size", "100", "--frames", "3-3", "-o", str(tmp_path / "c.vdb"), "-q"])
    assert status == 0, err
    vdb = str(tmp_path / "c_0003.vdb")
    exr = str(tmp_path / "blur.exr")
    status, _, err = run([cloudrender_exe, vdb, "--res", "96x64", "--samples", "8", "--shutter", str(shutter),
                          "--fps", "0.1", "-o", exr, "-q"])
    assert status == 0, err
    (grid,) = cloudbake.bake(GROWING, voxel_size=100, frames=3)
    blurred = cloudbake.render(grid, res=(96, 64), samples=8, shutter=shutter, fps=0.1)
    assert np.array_equal(half(blurred), read_exr(exr))
    assert not np.array_equal(blurred, cloudbake.render(grid, res=(96, 64), samples=8))
