"""Bad input raises cloudbake.InputError with exactly the CLI's message.

The bad templates and scenes are the robustness suite's (tests/robustness/test_templates.py):
each is given to `cloudbake FILE -o OUT.vdb` and to cloudbake.bake(FILE); the exception's
text must be what the CLI prints after "cloudbake: ", its exit_code the CLI's status, and its
attributes the parts of the message.
"""
import os
import sys

import pytest

import cloudbake
from conftest import ROOT, run

sys.path.insert(0, os.path.join(ROOT, "tests", "robustness"))
import test_templates  # noqa: E402

CASES = test_templates.template_cases() + test_templates.scene_cases()


def write_case(case, folder):
    for name, data in case.files.items():
        with open(os.path.join(folder, name), "wb") as f:
            f.write(data if isinstance(data, bytes) else data.encode("utf-8"))
    path = os.path.join(folder, getattr(case, "self_name", None) or case.kind + ".json")
    with open(path, "wb") as f:
        f.write(case.raw)
    return path


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_same_message_as_cli(case, tmp_path, cloudbake_exe):
    path = write_case(case, str(tmp_path))
    out = str(tmp_path / "out")
    os.mkdir(out)
    status, _, err = run([cloudbake_exe, path, "-o", os.path.join(out, "cloud.vdb"), "-q"])
    assert status in case.codes, err
    with pytest.raises(cloudbake.CloudbakeError) as caught:
        cloudbake.bake(path)
    e = caught.value
    assert err == "cloudbake: %s\n" % e
    assert e.exit_code == status
    if status in (2, 3):
        assert isinstance(e, cloudbake.InputError) and isinstance(e, ValueError)
    if case.located and case.locs and e.file == path:
        assert (e.line, e.column) in case.locs, (e.line, e.column, case.locs)
    if case.pointer and e.file == path:
        assert e.pointer.startswith(case.pointer)
    assert os.listdir(out) == []


def test_limit_same_message_as_cli(tmp_path, cloudbake_exe):
    path = os.path.join(ROOT, "examples", "cumulus_humilis.json")
    status, _, err = run([cloudbake_exe, path, "--max-voxels", "10000", "-o", str(tmp_path / "x.vdb"), "-q"])
    assert status == 4, err
    with pytest.raises(cloudbake.LimitError) as caught:
        cloudbake.bake(path, max_voxels=10000)
    assert isinstance(caught.value, MemoryError) and caught.value.exit_code == 4
    assert err == "cloudbake: %s\n" % caught.value
    # The same bake under a limit it fits in goes through.
    assert cloudbake.bake(path, voxel_size=80, max_voxels=10000).active_voxel_count > 0
    with pytest.raises(cloudbake.InputError):
        cloudbake.bake(path, max_voxels=0)
    assert os.listdir(str(tmp_path)) == []


def test_attributes():
    bad = os.path.join(ROOT, "examples", "cumulus_humilis.json")
    with open(bad) as f:
        text = f.read().replace('"density_scale"', '"density_scael"', 1)
    assert "density_scael" in text
    import tempfile
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "typo.json")
        with open(path, "w") as f:
            f.write(text)
        with pytest.raises(cloudbake.InputError) as caught:
            cloudbake.load(path)
    e = caught.value
    line = text[:text.index('"density_scael"')].count("\n") + 1
    column = text.index('"density_scael"') - text.rfind("\n", 0, text.index('"density_scael"'))
    assert (e.file, e.line, e.column, e.pointer) == (path, line, column, "/density_scael")
    assert 'did you mean "density_scale"' in e.detail


def test_dict_errors_have_no_file():
    with pytest.raises(cloudbake.InputError) as caught:
        cloudbake.load({"cloudbake": 1, "name": "x", "voxel_size": "fine", "ellipsoids": []})
    e = caught.value
    assert e.file is None and e.line is None and e.column is None
    assert e.pointer == "/voxel_size"
    assert e.found == 'the string "fine"' and e.expected.startswith("a number")
    assert str(e).startswith("/voxel_size: found")


def test_dict_reads_like_its_file():
    path = os.path.join(ROOT, "examples", "cumulus_congestus.json")
    import json
    with open(path) as f:
        as_dict = json.load(f)
    assert cloudbake.load(as_dict) == cloudbake.load(path)
    a = cloudbake.bake(as_dict, voxel_size=60)
    b = cloudbake.bake(path, voxel_size=60)
    assert a.active_voxel_count == b.active_voxel_count > 0
    assert (a.to_numpy() == b.to_numpy()).all()


def test_missing_file_and_bad_options(tmp_path):
    with pytest.raises(cloudbake.InputError) as caught:
        cloudbake.load(str(tmp_path / "nope.json"))
    assert caught.value.exit_code == 3 and "nope.json" in str(caught.value)
    path = os.path.join(ROOT, "examples", "cumulus_humilis.json")
    for kwargs in ({"voxel_size": -1}, {"seed": -1}, {"frames": "5-2"}, {"threads": -1}):
        with pytest.raises(cloudbake.InputError):
            cloudbake.bake(path, **kwargs)
    with pytest.raises(cloudbake.OutputError):
        cloudbake.bake(path, voxel_size=80).write(str(tmp_path / "no" / "such" / "folder.vdb"))
    with pytest.raises(cloudbake.InputError):
        cloudbake.bake(path, voxel_size=80).write(str(tmp_path / "cloud.png"))
    assert os.listdir(str(tmp_path)) == []
