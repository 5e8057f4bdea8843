"""`mccb stress` as a user calls it: bad input refused before anything runs, a tiny sweep's outputs,
the closed loop coping where the open loop fails, the same results for any worker count."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest

from mccb.cli import main
from sim.jobs.stress import margin_of, wilson_interval

#: A tiny sweep: pushing (the shortest skill), one level of one axis, one scene, the paper's balance (a
#: fast fit) open and closed loop.
TINY = ["stress", "pushing", "--axes", "mid_move", "--levels", "mid_move=0.05", "--scenes", "1",
        "--methods", "mccb-paper-online,mccb-paper", "--video", "none"]


@pytest.mark.parametrize("args, message", [
    (["--axes", "gravity"], "unknown axis(s) gravity; choose from placement, start, perception_noise, latency, mid_move"),
    (["--levels", "friction=0"], "friction level 0 is outside its range: friction must be > 0"),
    (["--levels", "perception_noise=0,-0.01"], "perception_noise level -0.01 is outside its range: "
                                               "perception_noise must be >= 0 m"),
    (["--levels", "control_rate=100,1000"], "control_rate level 1000 is outside its range: control_rate must be "
                                            "> 0 Hz and at most the physics rate (500 Hz)"),
    (["--levels", "control_rate=30"], "control_rate level 30 is outside its range"),
    (["--levels", "gravity=1"], "unknown axis 'gravity'"),
    (["--levels", "mass=abc"], "the levels of mass must be numbers"),
    (["--axes", "mass", "--levels", "friction=0.5"], "levels are given for friction, which is not among the axes"),
    (["--methods", "mccb-online,telepathy"], "unknown method(s) telepathy"),
    (["--levels", "mid_move=0.05", "--scenes", "100000000"], "more than the limit"),
])
def test_bad_sweeps_are_refused_with_exit_2_before_anything_runs(tmp_path, capsys, args, message):
    out = tmp_path / "s"
    assert main(["stress", "pushing", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("mccb stress: error:") and "Traceback" not in err
    assert not out.exists()


def test_wilson_intervals_and_margins():
    lo, hi = wilson_interval(19, 20)
    assert lo == pytest.approx(0.7639, abs=1e-4) and hi == pytest.approx(0.9911, abs=1e-4)  # Brown et al. 2001
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    assert margin_of([1.0, 0.5, 0.2, 0.1], [1.0, 0.95, 0.9, 1.0]) == 0.5  # the first level below 95 % ends it


def _deterministic(folder):
    summary = json.loads((folder / "stress.json").read_text())
    return {k: v for k, v in summary.items() if k not in ("run", "replan_ms")}


def test_a_tiny_sweep_writes_its_folder_and_the_closed_loop_copes_where_the_open_loop_fails(tmp_path, capsys):
    runs = {}
    for workers in ("2", "1"):
        out = tmp_path / f"w{workers}"
        junit = ["--junit", str(tmp_path / "stress.xml")] if workers == "1" else []
        assert main([*TINY, "--workers", workers, "--out", str(out), *junit]) == 0  # the first method passed
        runs[workers] = out
    printed = capsys.readouterr().out
    assert "mid_move" in printed and "re-planning (mccb-paper-online)" in printed and "load average" in printed
    summary = json.loads((runs["2"] / "stress.json").read_text())
    assert summary["schema"] == "mccb.sim.stress/1" and summary["skill"] == "pushing"
    axis = summary["axes"]["mid_move"]
    assert axis["levels"] == [0.05]
    online, open_loop = axis["methods"]["mccb-paper-online"], axis["methods"]["mccb-paper"]
    assert online["success"] == [1.0] and online["margin"] == 0.05
    assert open_loop["success"] == [0.0] and open_loop["margin"] is None
    assert open_loop["most_failed"] == ["via_points"]  # read from the verdict's checks
    assert online["ci95"][0] == pytest.approx(list(wilson_interval(1, 1)), abs=1e-4)
    assert summary["replan_ms"]["n"] == 1 and summary["replan_ms"]["median"] > 0
    assert axis["first_failure"] == {"method": "mccb-paper", "level": 0.05, "scene": 0, "check": "via_points",
                                     "video": None}
    assert set(summary["versions"]) >= {"mccb", "mujoco", "numpy"} and summary["run"]["workers"] == 2
    prov = summary["provenance"]  # as mccb run and mccb benchmark sim record it
    assert (prov["seed"], prov["n_scenes"], prov["robot"]["adapter"]) == (0, 1, "embedded")
    assert prov["environment"]["packages"]["mujoco"] and prov["data"]["demonstrations"]["pushing"]["sha256"]
    # --junit: one testcase per scene, axis and level, named as pytest names a parameter
    suite = ET.parse(tmp_path / "stress.xml").getroot().find("testsuite")
    cases = {(c.get("classname"), c.get("name")): c for c in suite.iter("testcase")}
    assert set(cases) == {("pushing.mccb-paper-online[embedded]", "scene_00[mid_move=0.05]"),
                          ("pushing.mccb-paper[embedded]", "scene_00[mid_move=0.05]")}
    assert cases[("pushing.mccb-paper-online[embedded]", "scene_00[mid_move=0.05]")].find("failure") is None
    failure = cases[("pushing.mccb-paper[embedded]", "scene_00[mid_move=0.05]")].find("failure")
    assert failure.get("message").startswith("via_points:") and suite.get("failures") == "1"
    scene = json.loads((runs["2"] / "axes" / "mid_move" / "0.05" / "mccb-paper-online" / "scene_00.json").read_text())
    assert len(scene["replans"]) == 1 and scene["move"]["prop"] == "box" and scene["report"]["success"]
    # the same results for any worker count: stress.json apart from the machine's part, every scene file
    assert _deterministic(runs["2"]) == _deterministic(runs["1"])
    for f in sorted(runs["2"].rglob("scene_*.json")):
        assert f.read_bytes() == (runs["1"] / f.relative_to(runs["2"])).read_bytes(), f
    assert (runs["2"] / "stress.html").is_file() and (runs["2"] / "fig_mid_move.png").is_file()
    # the folder is a run folder: a second sweep into it is refused without --force
    assert main([*TINY, "--workers", "1", "--out", str(runs["1"])]) == 2
    assert "--force" in capsys.readouterr().err
