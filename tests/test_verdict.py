"""The verdict: each check is failed by a plan a real arm would fail, and by nothing else.

Each scenario is a real rollout on the embedded Panda of a path built from a scene's own
keypoints with one thing changed; the test asserts that exactly the named check fails.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import sim
from mccb.cli import main
from sim.exceptions import InvalidLimitsError
from sim.verdict.limits import DEFAULT_LIMITS, Limits
from sim.verdict.rollout_report import REQUIRED_KEYS, SCHEMA
from sim.skills import PickingLayout, PressingLayout, PushingLayout
from sim.verdict.checks import CHECK_NAMES, evaluate, format_failed, most_failed


def _path(keys, via_keys, n=100):
    """Straight segments through ``keys`` with ``n`` nodes; via keys land exactly on nodes."""
    from sim.skills.base import polyline_path

    return polyline_path(keys, via_keys, n)


def _failed(report):
    return sorted(c["name"] for c in report["checks"] if not c["passed"])


def _pick_keys(layout=None):
    layout = layout or PickingLayout()
    keys, via = layout.keypoints()
    return layout, np.asarray(keys, float), via


def _scenario(name):
    """(layout, keys, via keys, limits) of a plan that fails check ``name`` alone."""
    if name == "task_success":  # the second magnet is slid to the place, never lifted
        layout, keys, via = _pick_keys(PickingLayout(place=(0.6, 0.16, 0.085)))
        return layout, np.delete(keys, -2, axis=0), via, None
    if name == "via_points":  # the push starts 15 mm beside the point behind the lid; the lid still shuts
        layout = PushingLayout()
        keys, via = layout.keypoints()
        keys = np.asarray(keys, float)
        keys[1:3, 0] += 0.015
        return layout, keys, via, None
    if name == "goal_reached":  # both magnets picked, the tool stops 2 cm above the place
        layout, keys, via = _pick_keys()
        keys[-1, 2] += 0.02
        return layout, keys, via, None
    if name == "reachable":  # a detour to 1.4 cm beyond the arm's tool-down reach
        layout, keys, via = _pick_keys()
        # Stretched to its boundary the arm also runs its joints ~5-9 % over Franka's speed
        # limits, and where the IK saturates its plan jumps (acceleration 20x the limit), lags
        # (35 mm) and is still moving when it ends: those checks rightly flag it too; loosened here.
        limits = Limits(max_velocity_ratio=1.2, max_acceleration_ratio=30.0, max_tracking_error_m=0.05,
                        max_rest_ratio=0.5)
        return layout, np.insert(keys, len(keys) - 1, [0.81, 0.15, 0.17], axis=0), via, limits
    if name == "contact_force":  # back down onto the first (emptied) block, 15 mm into it
        layout, keys, via = _pick_keys()
        m1 = np.asarray(layout.magnets[0])
        detour = [m1 + [0, 0, 0.05], m1 - [0, 0, 0.008 + 0.015], m1 + [0, 0, 0.05]]
        # the IK stopped by the table clearance also jerks the plan (1.3x the acceleration limit)
        return layout, np.insert(keys, len(keys) - 1, detour, axis=0), via, Limits(max_acceleration_ratio=2.0)
    if name == "end_stops":  # the first peg is rammed 15 mm past its pressed-in height
        layout = PressingLayout()
        keys, via = layout.keypoints()
        keys = np.asarray(keys, float)
        keys[2, 2] -= 0.015
        return layout, keys, via, None
    # No physical plan moves only these figures; tighten the limit below a clean rollout's.
    layout, keys, via = _pick_keys()
    limits = {"tracking_error": Limits(max_tracking_error_m=0.0005),
              "joint_velocity": Limits(max_velocity_ratio=0.1)}[name]
    return layout, keys, via, limits


SCENARIOS = ["task_success", "via_points", "goal_reached", "reachable", "contact_force", "end_stops",
             "tracking_error", "joint_velocity"]


@pytest.mark.slow
@pytest.mark.parametrize("check", SCENARIOS)
def test_each_check_fails_alone(check):
    layout, keys, via_keys, limits = _scenario(check)
    X, nodes = _path(keys, via_keys)
    result = sim.track(X, layout=layout, via_nodes=nodes, duration=6.0, settings=sim.RolloutSettings(limits=limits))
    report = result.report
    assert _failed(report) == [check], format_failed(report)
    assert result.success is False and report["success"] is False
    line = format_failed(report)
    # one formatter for the terminal, report.html and the video: value and limit in their units, the
    # task predicate in its own figures' words
    assert line.strip().startswith(check)
    assert (" not " in line) if check == "task_success" else ("limit" in line)


def test_clean_scripted_paths_pass_every_check():
    for layout in (PickingLayout(), PressingLayout(), PushingLayout()):
        X, nodes = layout.scripted_path(100)
        report = sim.track(X, layout=layout, via_nodes=nodes, duration=6.0).report
        assert report["success"] and [c["name"] for c in report["checks"]] == list(CHECK_NAMES)
        assert all(c["passed"] for c in report["checks"]), format_failed(report)


def test_report_v2_keeps_the_old_keys_and_records_limits():
    layout = PushingLayout()
    X, nodes = layout.scripted_path(60)
    limits = Limits(max_contact_force_n=15.0)
    report = sim.track(X, layout=layout, via_nodes=nodes, duration=4.0, settings=sim.RolloutSettings(limits=limits)).report
    assert report["schema"] == SCHEMA == "mccb.sim.report/2"
    assert set(REQUIRED_KEYS) - {"video_frames"} <= set(report)
    assert report["limits"]["max_contact_force_n"] == 15.0
    for c in report["checks"]:
        assert set(c) == {"name", "value", "limit", "passed"}
    force = next(c for c in report["checks"] if c["name"] == "contact_force")
    assert force["limit"] == 15.0
    json.dumps(report)  # JSON-ready


def test_joint_limit_and_physics_checks_flag_their_figures():
    """These figures need a broken arm or solver to move; the checks read them from a real report."""
    layout = PushingLayout()
    X, nodes = layout.scripted_path(60)
    report = sim.track(X, layout=layout, via_nodes=nodes, duration=4.0).report
    assert report["success"]
    hit = dict(report, max_joint_limit_violation=0.05)
    assert [c["name"] for c in evaluate(hit) if not c["passed"]] == ["joint_limits"]
    warned = dict(report, physics_warnings={"mjWARN_BADQACC": 3})
    assert [c["name"] for c in evaluate(warned) if not c["passed"]] == ["physics_stable"]
    diverged = dict(report, unstable=True)
    assert [c["name"] for c in evaluate(diverged) if not c["passed"]] == ["physics_stable"]
    assert most_failed([dict(hit, checks=evaluate(hit)), dict(report)]) == ("joint_limits", 1)


def test_limits_validate_and_load_from_json(tmp_path):
    assert DEFAULT_LIMITS.replace(max_contact_force_n=40).max_contact_force_n == 40
    with pytest.raises(InvalidLimitsError, match="unknown limit"):
        DEFAULT_LIMITS.replace(max_force=3)
    with pytest.raises(InvalidLimitsError, match="max_tracking_error_m"):
        Limits(max_tracking_error_m=-1)
    with pytest.raises(ValueError, match="whole number"):
        Limits(max_unreachable_nodes=1.5)
    f = tmp_path / "limits.json"
    f.write_text('{"max_contact_force_n": 35, "goal_tolerance_m": 0.02}')
    loaded = Limits.from_json(f)
    assert loaded.max_contact_force_n == 35 and loaded.goal_tolerance_m == 0.02
    assert loaded.via_tolerance_m == DEFAULT_LIMITS.via_tolerance_m
    f.write_text("[1, 2]")
    with pytest.raises(InvalidLimitsError, match="JSON object"):
        Limits.from_json(f)
    with pytest.raises(InvalidLimitsError, match="does not exist"):
        Limits.from_json(tmp_path / "missing.json")


def _issue_plan(kind: str, tmp_path: Path) -> tuple[Path, list[int]]:
    """The issue's unfollowable picking plans: nodes 45-54 under the table, 2 m away, in the base."""
    X, nodes = PickingLayout().scripted_path(100)
    assert not set(nodes) & set(range(45, 55))
    if kind == "under":
        X[45:55, 2] -= 0.30
    elif kind == "away":
        X[45:55, 0] += 2.0
    else:
        X[45:55] = [0.0, 0.0, 0.15]
    path = tmp_path / f"{kind}.npy"
    np.save(path, X)
    return path, nodes


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["under", "away", "base"])
def test_unfollowable_plans_exit_1_naming_the_failed_checks(kind, tmp_path, capsys):
    path, nodes = _issue_plan(kind, tmp_path)
    report = tmp_path / "r.json"
    code = main(["sim", "track", str(path), "--skill", "picking", "--via-nodes", ",".join(map(str, nodes)),
                 "--report", str(report)])
    out = capsys.readouterr().out
    assert code == 1
    assert "FAILED" in out
    rep = json.loads(report.read_text())
    failed = _failed(rep)
    assert {"reachable", "tracking_error"} <= set(failed)
    for name in failed:
        line = next(line for line in out.splitlines() if line.strip().startswith(f"failed {name}:"))
        assert "limit" in line
    if kind == "under":
        assert "contact_force" in failed


def test_limits_file_on_the_command_line_changes_the_verdict(tmp_path, capsys):
    X, nodes = PushingLayout().scripted_path(60)
    np.save(tmp_path / "x.npy", X)
    args = ["sim", "track", str(tmp_path / "x.npy"), "--skill", "pushing", "--via-nodes", str(nodes[0]),
            "--duration", "4"]
    assert main(args) == 0
    tight = tmp_path / "tight.json"
    tight.write_text('{"max_tracking_error_m": 0.0001}')
    capsys.readouterr()
    assert main([*args, "--limits", str(tight)]) == 1
    out = capsys.readouterr().out
    assert "failed tracking_error:" in out and "(limit 0.1 mm)" in out
    tight.write_text('{"max_force": 1}')
    assert main([*args, "--limits", str(tight)]) == 2
    assert "unknown field" in capsys.readouterr().err


@pytest.mark.slow
def test_run_and_benchmark_name_the_failed_checks(tmp_path, capsys):
    tight = tmp_path / "tight.json"
    tight.write_text('{"max_tracking_error_m": 0.0001}')
    code = main(["run", "pushing", "--scenes", "1", "--video", "none", "--out", str(tmp_path / "run"),
                 "--limits", str(tight)])
    out = capsys.readouterr().out
    assert code == 1
    row = out.splitlines().index(next(line for line in out.splitlines() if line.strip().startswith("scene_00 ")))
    assert " NO " in out.splitlines()[row]
    assert out.splitlines()[row + 1].strip().startswith("failed tracking_error:")
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    assert report["success_rate"] == 0.0 and report["most_failed_check"] == "tracking_error"
    assert main(["benchmark", "sim", "--skills", "pushing", "--methods", "mccb", "--scenes", "1", "--workers", "1",
                 "--out", str(tmp_path / "bench"), "--limits", str(tight)]) == 0
    md = (tmp_path / "bench" / "benchmark.md").read_text()
    assert "Check that fails most" in md and "| mccb | tracking_error (1) |" in md
