"""``mccb sim track``: exit codes 0 / 1 / 2, the report file, clear errors without tracebacks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mccb.cli import main
from sim.skills import PickingLayout

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sim_picking_npy(tmp_path_factory):
    X, via = PickingLayout().scripted_path(40)
    path = tmp_path_factory.mktemp("cli") / "picking.npy"
    np.save(path, X)
    return path, X, via


def _run(args, capsys):
    code = main(["sim", "track", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_success_exits_0_and_writes_the_report(sim_picking_npy, tmp_path, capsys):
    path, X, via = sim_picking_npy
    report = tmp_path / "r.json"
    code, out, err = _run([path, "--skill", "picking", "--via-nodes", f"{via[0]},{via[1]}",
                           "--duration", "5", "--report", report], capsys)
    assert code == 0, err
    assert "SUCCESS" in out
    # stderr carries only the rollout's progress bar (as `mccb run`'s)
    assert "error" not in err.lower() and "Traceback" not in err
    assert "picking: rollout" in err
    rep = json.loads(report.read_text())
    assert rep["success"] is True and [v["node"] for v in rep["via_points"]] == via


def test_a_failed_task_exits_1_and_names_unreachable_nodes(tmp_path, capsys):
    X, via = PickingLayout().scripted_path(40)
    X = X.copy()
    X[via[0]] = [0.98, -0.05, 0.10]  # the first magnet laid out beyond the arm's reach
    path = tmp_path / "far.npy"
    np.save(path, X)
    report = tmp_path / "r.json"
    code, out, _ = _run([path, "--skill", "picking", "--via-nodes", f"{via[0]},{via[1]}",
                         "--duration", "5", "--report", report], capsys)
    assert code == 1
    assert "FAILED" in out and "unreachable nodes" in out
    rep = json.loads(report.read_text())
    assert rep["success"] is False and via[0] in rep["unreachable_nodes"]
    assert rep["task"]["magnets"][0]["captured"] is False


@pytest.mark.parametrize("make, extra, message", [
    (lambda X: np.where(np.arange(len(X))[:, None] == 5, np.nan, X), [], "NaN"),
    (lambda X: X[:, :2], [], "shape (T, 3)"),
    (lambda X: X[None], [], "shape (T, 3)"),
    (lambda X: X[:1], [], "at least 2 nodes"),
    (lambda X: X, ["--via-nodes", "5,40"], "out of range"),
    (lambda X: X, ["--via-nodes", "0,20"], "out of range"),
    (lambda X: X, ["--via-nodes", "12"], "exactly 2 via node"),
    (lambda X: X, ["--via-nodes", "x,y"], "comma-separated integers"),
    (lambda X: X, ["--camera", "ceiling", "--video", "v.mp4"], "unknown camera"),
    (lambda X: X, ["--duration", "-2"], "positive number"),
])
def test_bad_input_exits_2_with_a_clear_message(make, extra, message, tmp_path, capsys):
    X, via = PickingLayout().scripted_path(40)
    path = tmp_path / "x.npy"
    np.save(path, make(X))
    if "--via-nodes" not in extra:
        extra = ["--via-nodes", f"{via[0]},{via[1]}", *extra]
    code, out, err = _run([path, "--skill", "picking", *extra], capsys)
    assert code == 2
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "v.mp4").exists()


def test_unknown_skill_and_missing_file_exit_2(sim_picking_npy, tmp_path, capsys):
    path, _, via = sim_picking_npy
    code, _, err = _run([path, "--skill", "juggling"], capsys)
    assert code == 2 and "unknown skill 'juggling'" in err and "picking, pressing, pushing" in err
    code, _, err = _run([tmp_path / "none.npy", "--skill", "picking"], capsys)
    assert code == 2 and "does not exist" in err
    np.savez(tmp_path / "two.npz", a=np.zeros(3))
    code, _, err = _run([tmp_path / "two.npz", "--skill", "picking"], capsys)
    assert code == 2 and ".npz" in err
    code, _, err = _run([path, "--skill", "picking", "--via-nodes", f"{via[0]},{via[1]}",
                         "--robot-xml", tmp_path / "none.xml"], capsys)
    assert code == 2 and "does not exist" in err


@pytest.mark.parametrize("backend", ["glfw", "osmesa"])
def test_no_opengl_for_the_video_is_a_clear_error(sim_picking_npy, tmp_path, backend):
    # MUJOCO_GL=glfw needs a display, which this headless run lacks; OSMesa may be absent too
    # (the README names it as the fallback, so a user sets MUJOCO_GL=osmesa where it is missing).
    path, _, via = sim_picking_npy
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")}
    env["MUJOCO_GL"] = backend
    probe = subprocess.run([sys.executable, "-c", "import ctypes.util; print(ctypes.util.find_library('OSMesa'))"],
                           capture_output=True, text=True, env=env)
    proc = subprocess.run([sys.executable, "-m", "mccb.cli", "sim", "track", str(path), "--skill", "picking",
                           "--via-nodes", f"{via[0]},{via[1]}", "--video", str(tmp_path / "v.mp4")],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    if probe.stdout.strip() == "None":  # neither backend can start: exit 2, one clear line
        assert proc.returncode == 2
        assert "cannot start offscreen OpenGL" in proc.stderr and "Traceback" not in proc.stderr
        # the error is the last line (glfw itself may print a GLFWError warning before it)
        assert proc.stderr.strip().splitlines()[-1].startswith("mccb sim track: error: ")
        assert backend != "osmesa" or proc.stderr.count("\n") == 1
        assert not (tmp_path / "v.mp4").exists() and list(tmp_path.iterdir()) == []
    else:  # OSMesa installed: the fallback renders the video
        assert proc.returncode == 0 and (tmp_path / "v.mp4").stat().st_size > 0


def test_the_mccb_command_delegates_and_never_prints_a_traceback(tmp_path):
    bad = tmp_path / "nan.npy"
    np.save(bad, np.full((10, 3), np.nan))
    proc = subprocess.run([sys.executable, "-m", "mccb.cli", "sim", "track", str(bad), "--skill", "picking"],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    assert "NaN" in proc.stderr and "Traceback" not in proc.stderr
    helped = subprocess.run([sys.executable, "-m", "mccb.cli", "sim", "track", "--help"],
                            capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert helped.returncode == 0 and "--via-nodes" in helped.stdout and "--robot-xml" in helped.stdout
