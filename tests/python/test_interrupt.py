"""Progress and interruption of cloudbake.bake(): a progress callback that raises, and
Ctrl-C (SIGINT, and _thread.interrupt_main), stop the bake cleanly and leave no file.

The bakes are long enough that the interruption, raised at the first
progress report, comes long before the bake's end: the last fraction seen is below 1.
"""
import _thread
import os
import signal

import pytest

import cloudbake
from conftest import ROOT

# At 6 m (about 2.3 M active voxels, most of a second on two cores) the first progress
# report, after 50 ms, comes long before the end.
LONG = os.path.join(ROOT, "examples", "cumulus_humilis.json")
LONG_VOXEL = 6.0


class Stop(Exception):
    pass


def bake_and_write(folder, progress):
    grid = cloudbake.bake(LONG, voxel_size=LONG_VOXEL, progress=progress)
    grid.write(os.path.join(folder, "cloud.vdb"))


def test_progress_fractions():
    seen = []
    grid = cloudbake.bake(LONG, voxel_size=12, progress=seen.append)
    assert grid.active_voxel_count > 0
    assert seen and seen[-1] == 1.0
    assert all(0.0 <= f <= 1.0 for f in seen)
    assert seen == sorted(seen)
    done, total = cloudbake._cloudbake._last_bake_work()
    assert done == total > 0


@pytest.mark.parametrize("how", ["raise", "interrupt_main", "SIGINT"])
def test_interruption_leaves_nothing(how, tmp_path):
    seen = []

    def progress(fraction):
        seen.append(fraction)
        if len(seen) > 1:
            return  # after an interrupt_main/SIGINT: the bake must stop at the next check
        if how == "raise":
            raise Stop("stop at %g" % fraction)
        if how == "interrupt_main":
            _thread.interrupt_main()
        else:
            os.kill(os.getpid(), signal.SIGINT)

    expected = Stop if how == "raise" else KeyboardInterrupt
    with pytest.raises(expected):
        bake_and_write(str(tmp_path), progress)
    assert seen and seen[-1] < 1.0
    done, total = cloudbake._cloudbake._last_bake_work()
    assert 0 < done < total, (done, total)  # stopped, not finished and then raised
    assert os.listdir(str(tmp_path)) == []
    # The module is usable afterwards, and the next bake is whole.
    assert cloudbake.bake(LONG, voxel_size=40).active_voxel_count > 0


# A render of many tiles with several rays per pixel: the first report, after 50 ms, comes
# long before its end. From a file, so that each test pays only the render.
@pytest.fixture(scope="module")
def render_input(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("render") / "cloud.vdb")
    cloudbake.bake(LONG, voxel_size=20).write(path)
    return path


def test_render_progress_fractions(render_input):
    seen = []
    image = cloudbake.render(render_input, res=(160, 120), progress=seen.append)
    assert image.shape == (120, 160, 4)
    assert seen and seen[-1] == 1.0
    assert all(0.0 <= f <= 1.0 for f in seen)
    assert seen == sorted(seen)
    done, total = cloudbake._cloudrender._last_render_work()
    assert done == total > 0


@pytest.mark.parametrize("how", ["raise", "SIGINT"])
def test_render_interruption(how, render_input):
    seen = []

    def progress(fraction):
        seen.append(fraction)
        if len(seen) > 1:
            return
        if how == "raise":
            raise Stop("stop at %g" % fraction)
        os.kill(os.getpid(), signal.SIGINT)

    expected = Stop if how == "raise" else KeyboardInterrupt
    with pytest.raises(expected):
        cloudbake.render(render_input, res=(1920, 1080), samples=16, progress=progress)
    assert seen and seen[-1] < 1.0
    done, total = cloudbake._cloudrender._last_render_work()
    assert 0 < done < total, (done, total)  # stopped at a tile, not finished and then raised
    # The module renders again afterwards.
    assert cloudbake.render(render_input, res=(32, 24)).shape == (24, 32, 4)
