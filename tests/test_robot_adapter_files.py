"""The robot adapter file (``--robot x.json``) read field by field (issue 27, "nothing lost"): whatever it
holds, the loader returns an adapter or raises the project's RobotModelError naming the file and the
field -- never a TypeError, an IndexError or a traceback after the rollout."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mccb.cli import main
from mccb.exceptions import MCCBError
from sim.exceptions import RobotModelError
from sim.robot.adapters import JSON_FIELDS, RobotAdapter
from sim.robot.assets import asset_path

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
FOLDER = Path(tempfile.mkdtemp(prefix="mccb-adapters-"))
XML = str(asset_path("panda.xml"))

VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10, 10) | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=8) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
    max_leaves=12)


def _write(data, name="a.json") -> Path:
    path = FOLDER / name
    path.write_text(json.dumps(data))
    return path


@SETTINGS
@given(fields=st.dictionaries(st.sampled_from(JSON_FIELDS), VALUES, max_size=6))
def test_any_adapter_object_is_read_or_refused_with_the_projects_error(fields):
    data = {"xml": XML, **fields} if "xml" not in fields else fields
    try:
        adapter = RobotAdapter.from_json(_write(data))
    except MCCBError as exc:
        assert isinstance(exc, RobotModelError) and "--robot" in str(exc) and "\n" not in str(exc)
        return
    assert len(adapter.arm_joints) == 7


@SETTINGS
@given(text=st.text(max_size=200))
def test_any_text_is_read_or_refused(text):
    path = FOLDER / "t.json"
    path.write_text(text)
    try:
        RobotAdapter.from_json(path)
    except RobotModelError:
        pass


@pytest.mark.parametrize("field, value, says", [
    ("tcp_offset", "abc", "field 'tcp_offset' must be a finite number, got 'abc'"),
    ("tcp_offset", [0, 0.1], "field 'tcp_offset' must be a list of 3 numbers"),
    ("servo_kp", [1, 2], "field 'servo_kp' must be a list of 7 numbers, got 2"),
    ("servo_kv", [1, 2, 3, 4, 5, 6, 0], "field 'servo_kv[6]' must be greater than 0.0, got 0"),
    ("home", [0.0] * 6, "field 'home' must be a list of 7 numbers, got 6"),
    ("arm_joints", "joint1", "field 'arm_joints' must be a list of 7 names, got 'joint1' (a string, not a list)"),
    ("velocity_limits", [0.0] * 7, "field 'velocity_limits[0]' must be greater than 0.0, got 0.0"),
    ("jerk_limits", [-1.0] * 7, "field 'jerk_limits[0]' must be greater than 0.0"),
    ("acceleration_limits", [1e400 and 1.0] * 6, "field 'acceleration_limits' must be a list of 7 numbers"),
    ("arm", "ur5", "field 'arm' must be one of panda, fr3, got 'ur5'"),
    ("hand_mount_quat", [0, 0, 0, 0], "field 'hand_mount_quat' must be a rotation"),
    ("armature", -1, "field 'armature' must be at least 0.0"),
])
def test_a_bad_field_is_named_with_what_is_allowed(field, value, says):
    path = _write({"xml": XML, field: value}, "bad.json")
    with pytest.raises(RobotModelError) as info:
        RobotAdapter.from_json(path)
    assert str(info.value).startswith(f"--robot {path}: ") and says in str(info.value)


def test_nan_in_an_adapter_file_is_refused_at_reading(tmp_path):
    path = tmp_path / "nan.json"
    path.write_text('{"xml": "%s", "tcp_offset": NaN}' % XML)
    with pytest.raises(RobotModelError, match="not valid JSON: NaN is not a JSON number"):
        RobotAdapter.from_json(path)


def test_the_model_path_is_checked_as_an_input_file(tmp_path):
    (tmp_path / "folder").mkdir()
    os.symlink(tmp_path / "gone.xml", tmp_path / "dangling.xml")
    for xml, says in (("folder", "is a folder"), ("/dev/zero", "is a device"), ("dangling.xml", "dangling"),
                      ("missing.xml", "does not exist")):
        path = tmp_path / "a.json"
        path.write_text(json.dumps({"xml": xml}))
        with pytest.raises(RobotModelError, match=f"field 'xml'.*{says}"):
            RobotAdapter.from_json(path)


def test_a_bad_adapter_file_is_exit_2_and_one_line(tmp_path, capsys):
    np.save(tmp_path / "x.npy", np.stack([np.linspace(0.4, 0.5, 20), np.zeros(20), np.full(20, 0.3)], 1))
    path = tmp_path / "arm.json"
    path.write_text(json.dumps({"xml": XML, "servo_kp": [1, 2]}))
    assert main(["sim", "track", str(tmp_path / "x.npy"), "--skill", "pushing", "--via-nodes", "10",
                 "--robot", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"mccb sim track: error: --robot {path}: field 'servo_kp' must be a list of 7 numbers, got 2: "
                   "[1, 2]"]
