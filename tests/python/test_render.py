"""cloudbake.render() returns cloudrender's pixels; write_image() writes cloudrender's files.

The CLI renders a baked file to EXR (half floats) and PNG; the module renders the same grid
in memory and the same file by path. The arrays, rounded to half floats, must equal the EXR
read with OpenImageIO, and write_image() must give the CLI's PNG and EXR bytes.
"""
import os

import numpy as np
import pytest

import cloudbake
from conftest import ROOT, read, read_exr, run

OIIO = pytest.importorskip("OpenImageIO")

VARIANTS = {
    "default": dict(cli=[], py={}),
    "scene, physical, 2 samples": dict(cli=["--scene", "examples/field_humilis.json", "--lighting", "physical", "--samples", "2"],
                                       py=dict(scene="examples/field_humilis.json", lighting="physical", samples=2)),
    "camera, look-at, fov": dict(cli=["--camera", "2000,1800,14000", "--look-at", "0,1200,0", "--fov", "40"],
                                 py=dict(camera=(2000, 1800, 14000), look_at=(0, 1200, 0), fov=40)),
    "transparent, kappa": dict(cli=["--transparent", "--kappa", "0.02"], py=dict(transparent=True, kappa=0.02)),
}


@pytest.fixture(scope="module")
def baked(tmp_path_factory, cloudbake_exe):
    folder = tmp_path_factory.mktemp("render")
    path = os.path.join(ROOT, "examples", "field_humilis.json")
    vdb = str(folder / "field.vdb")
    status, _, err = run([cloudbake_exe, path, "--voxel-size", "80", "-o", vdb, "-q"])
    assert status == 0, err
    return cloudbake.bake(path, voxel_size=80), vdb, folder


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_array_equals_cli_exr(name, baked, cloudrender_exe):
    grid, vdb, folder = baked
    v = VARIANTS[name]
    exr = str(folder / ("cli_%s.exr" % name.replace(" ", "_").replace(",", "")))
    status, _, err = run([cloudrender_exe, vdb, "--res", "96x64", "-o", exr, "-q"] + v["cli"], cwd=ROOT)
    assert status == 0, err
    expected = read_exr(exr)
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        from_grid = cloudbake.render(grid, res=(96, 64), **v["py"])
        from_file = cloudbake.render(vdb, res=(96, 64), **v["py"])
    finally:
        os.chdir(cwd)
    assert from_grid.shape == (64, 96, 4) and from_grid.dtype == np.float32
    assert np.array_equal(from_grid, from_file)
    assert np.array_equal(from_grid.astype(np.float16), expected)
    # A picture, not an empty frame: some pixels show the clouds.
    assert from_grid[..., 3].max() > 0.5
    # write_image: the CLI's EXR and PNG bytes from the same array.
    ours = str(folder / "ours.exr")
    cloudbake.write_image(from_grid, ours, transparent=v["py"].get("transparent", False))
    assert read(ours) == read(exr)
    if "physical" not in name:  # cloudrender tone-maps a physical image for its PNG
        png = exr[:-4] + ".png"
        status, _, err = run([cloudrender_exe, vdb, "--res", "96x64", "-o", png, "-q"] + v["cli"], cwd=ROOT)
        assert status == 0, err
        ours = str(folder / "ours.png")
        cloudbake.write_image(from_grid, ours, transparent=v["py"].get("transparent", False))
        assert read(ours) == read(png)


def test_threads_identical(baked):
    grid = baked[0]
    assert np.array_equal(cloudbake.render(grid, res=(80, 50), threads=1), cloudbake.render(grid, res=(80, 50), threads=2))


def test_render_errors(baked, tmp_path):
    grid = baked[0]
    with pytest.raises(cloudbake.InputError):
        cloudbake.render(grid, res=(0, 10))
    with pytest.raises(cloudbake.InputError):
        cloudbake.render(grid, lighting="flat")
    with pytest.raises(cloudbake.InputError) as caught:
        cloudbake.render(str(tmp_path / "missing.vdb"))
    assert caught.value.exit_code == 3
    with pytest.raises(ValueError):
        cloudbake.write_image(np.zeros((4, 4, 3), np.float32), str(tmp_path / "x.png"))
    with pytest.raises(cloudbake.InputError):
        cloudbake.write_image(np.zeros((4, 4, 4), np.float32), str(tmp_path / "x.tif"))
    assert os.listdir(str(tmp_path)) == []


@pytest.mark.parametrize("name", ["default", "scene, physical, 2 samples", "transparent, kappa"])
@pytest.mark.parametrize("ext", ["png", "exr"])
def test_output_is_the_cli_file(name, ext, baked, cloudrender_exe):
    # render(output=...) writes what cloudrender -o writes, a physically lit PNG included
    # (tone-mapped as cloudrender does), from a Grid and from its file.
    grid, vdb, folder = baked
    v = VARIANTS[name]
    stem = "out_%s_%s" % (name.replace(" ", "_").replace(",", ""), ext)
    cli = str(folder / (stem + "_cli." + ext))
    status, _, err = run([cloudrender_exe, vdb, "--res", "96x64", "-o", cli, "-q"] + v["cli"], cwd=ROOT)
    assert status == 0, err
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        for source in (grid, vdb):
            ours = str(folder / (stem + "_py." + ext))
            assert cloudbake.render(source, res=(96, 64), output=ours, **v["py"]) is None
            assert read(ours) == read(cli)
            os.unlink(ours)
    finally:
        os.chdir(cwd)


def test_output_refused_leaves_nothing(baked, tmp_path):
    with pytest.raises(cloudbake.OutputError) as caught:
        cloudbake.render(baked[1], res=(32, 24), output=str(tmp_path / "missing" / "x.png"))
    assert caught.value.exit_code == 5
    with pytest.raises(cloudbake.InputError):
        cloudbake.render(baked[1], res=(32, 24), output=str(tmp_path / "x.tif"))
    assert os.listdir(str(tmp_path)) == []


def test_output_without_numpy(baked, tmp_path):
    # import cloudbake and a render to a file import neither NumPy nor OpenVDB's bindings;
    # a render of a path does not load _cloudbake (OpenVDB) either.
    import subprocess
    import sys
    script = ("import sys, cloudbake\n"
              "assert cloudbake.render(sys.argv[1], res=(32, 24), output=sys.argv[2]) is None\n"
              "print(sorted(m for m in ('numpy', 'cloudbake._cloudbake', 'cloudbake._cloudrender') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", script, baked[1], str(tmp_path / "x.png")], capture_output=True,
                         universal_newlines=True, check=True).stdout
    assert out.strip() == "['cloudbake._cloudrender']"
    assert os.path.getsize(str(tmp_path / "x.png")) > 0
