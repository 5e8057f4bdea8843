"""``mccb reproduce`` (a saved skill to a trajectory file) and ``mccb sim scene`` (a new scene's targets)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import mccb
from mccb.cli import main


@pytest.fixture(scope="module")
def skill_file(tmp_path_factory, synthetic_demos) -> Path:
    """A skill saved as a user would: fitted on six 3-D demonstrations (60 nodes), via node 20."""
    path = tmp_path_factory.mktemp("skill") / "skill.npz"
    mccb.MCCB(n_components=3, weights="mccb", random_state=0).fit(synthetic_demos, via_nodes=[20]).save(path)
    return path


def _csv(p) -> str:
    return ",".join(repr(float(v)) for v in p)


def _run(argv, capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_written_trajectory_meets_start_goal_and_via_exactly(skill_file, tmp_path, capsys):
    start, goal = np.array([-0.05, 0.02, 0.08]), np.array([1.03, -0.04, 0.11])
    via = {20: np.array([0.31, 0.95, -0.21]), 45: np.array([0.8, 0.6, 0.3])}
    out = tmp_path / "traj.npy"
    argv = ["reproduce", skill_file, "--start", _csv(start), "--goal", _csv(goal), "--out", out]
    for node, p in via.items():  # negative coordinates after the colon and at the front of --start
        argv += ["--via", f"{node}:{_csv(p)}"]
    code, stdout, err = _run(argv, capsys)
    assert code == 0, err
    X = np.load(out, allow_pickle=False)
    assert X.shape == (60, 3) and X.dtype == float
    assert np.max(np.abs(X[0] - start)) <= 1e-9 and np.max(np.abs(X[-1] - goal)) <= 1e-9
    for node, p in via.items():
        assert np.max(np.abs(X[node] - p)) <= 1e-9
    assert f"wrote {out}" in stdout and "via nodes 20,45" in stdout
    assert "note: the skill was learned with via nodes 20; these targets constrain 20,45" in err
    # the file is what the library gives for the same constraints, bit for bit
    model = mccb.MCCB.load(skill_file)
    assert np.array_equal(X, model.reproduce(start, goal, via))


def test_bounds_and_max_step_hold_and_the_points_still_meet_exactly(skill_file, tmp_path, capsys):
    out = tmp_path / "bounded.npy"
    start, goal, via = [0.0, 0.0, 0.05], [1.0, 0.0, 0.05], [0.5, 0.9, 0.05]
    code, _, err = _run(["reproduce", skill_file, "--start", _csv(start), "--goal", _csv(goal),
                         "--via", f"20:{_csv(via)}", "--lower", "-inf,-inf,0.0", "--upper", "inf,inf,0.2",
                         "--max-step", "0.06", "--out", out], capsys)
    assert code == 0 and err == "", err  # the learned via node constrained: no note
    X = np.load(out)
    assert X[:, 2].min() >= -1e-7 and X[:, 2].max() <= 0.2 + 1e-7
    assert np.linalg.norm(np.diff(X, axis=0), axis=1).max() <= 0.06 + 1e-7
    for node, p in ((0, start), (59, goal), (20, via)):
        assert np.max(np.abs(X[node] - p)) <= 1e-9


def test_a_targets_file_is_read_and_the_command_line_replaces_its_values(skill_file, tmp_path, capsys):
    from mccb.commands.reproduce import targets_to_json

    targets = tmp_path / "scene.json"
    data = targets_to_json([0, 0, 0], [1, 0, 0], {20: [0.4, 1.0, 0.1]}, lower=[-np.inf, -np.inf, -0.5],
                           scene={"anything": "else"})
    assert data["lower"] == [None, None, -0.5]  # JSON has no inf
    targets.write_text(json.dumps(data))
    out = tmp_path / "t.npy"
    code, _, err = _run(["reproduce", skill_file, "--targets", targets, "--goal", "1.2,0.1,0.0", "--out", out],
                        capsys)
    assert code == 0, err
    X = np.load(out)
    assert np.allclose(X[0], 0, atol=1e-9, rtol=0) and np.allclose(X[-1], [1.2, 0.1, 0.0], atol=1e-9, rtol=0)
    assert np.allclose(X[20], [0.4, 1.0, 0.1], atol=1e-9, rtol=0) and X[:, 2].min() >= -0.5 - 1e-7


def _tampered(tmp_path: Path, skill_file: Path) -> Path:
    arrays = mccb.MCCB.load(skill_file).to_arrays()
    arrays["tangent/covariance"] = arrays["tangent/covariance"] * -1.0  # no longer positive definite
    path = tmp_path / "tampered.npz"
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def _truncated(tmp_path: Path, skill_file: Path) -> Path:
    path = tmp_path / "truncated.npz"
    path.write_bytes(skill_file.read_bytes()[:2000])
    return path


def _targets(tmp_path: Path, content: str) -> Path:
    path = tmp_path / "bad.json"
    path.write_text(content)
    return path


GOOD = ["--start", "0,0,0", "--goal", "1,0,0"]
BAD_INPUTS = [
    # (name, argv after the skill file, with {tmp} for the temp folder; or a callable making the skill file; needle)
    ("malformed point", ["--start", "0,zero,0", "--goal", "1,0,0"], None, "a point must be comma-separated numbers"),
    ("empty coordinate", ["--start", "0,,0", "--goal", "1,0,0"], None, "comma-separated numbers"),
    ("NaN in a point", ["--start", "0,nan,0", "--goal", "1,0,0"], None, "finite"),
    ("wrong dimension", ["--start", "0,0", "--goal", "1,0,0"], None,
     "--start has 2 coordinate(s), but the skill is 3-D"),
    ("via without node", [*GOOD, "--via", "0.5,0.5,0"], None, "NODE:X,Y,Z"),
    ("via node not a number", [*GOOD, "--via", "ten:0.5,0.5,0"], None, "node must be an integer"),
    ("via node out of range", [*GOOD, "--via", "60:0.5,0.5,0"], None,
     "via node 60 is outside this skill's nodes 0..59"),
    ("via node given twice", [*GOOD, "--via", "20:0,1,0", "--via", "20:0,2,0"], None, "given twice: 20"),
    ("via at the start node", [*GOOD, "--via", "0:5,5,5"], None, "node 0 is given two different points"),
    ("no goal", ["--start", "0,0,0"], None, "give --goal"),
    ("lower above upper", [*GOOD, "--lower", "0,0,1", "--upper", "1,1,0.5"], None, "exceeds upper bound"),
    ("start outside the bounds", [*GOOD, "--lower", "-inf,-inf,0.5"], None, "outside its bounds"),
    ("missing skill file", GOOD, "missing", "does not exist"),
    ("tampered model", GOOD, _tampered, "not positive definite"),
    ("truncated model", GOOD, _truncated, "not a readable mccb model file"),
    ("targets not JSON", [*GOOD, "--targets", "{bad}"], "not json", "is not valid JSON"),
    ("targets of another schema", [*GOOD, "--targets", "{bad}"], '{"start": [0, 0, 0]}', "has schema None"),
    ("targets with a bad via", ["--targets", "{bad}"],
     '{"schema": "mccb.targets/1", "start": [0,0,0], "goal": [1,0,0], "via": [{"node": 2.5, "point": [0,0,0]}]}',
     "'via[0].node' must be a node index"),
    ("targets of the wrong dimension", ["--targets", "{bad}"],
     '{"schema": "mccb.targets/1", "start": [0, 0], "goal": [1, 0, 0]}', "'start' of "),
    ("via of the wrong dimension", [*GOOD, "--via", "20:1,2"], None,
     "the via point at node 20 (--via) has 2 coordinate(s)"),
    ("out not .npy", [*GOOD, "--out", "{tmp}/traj.csv"], None, "must end in .npy"),
    ("out in a missing folder", [*GOOD, "--out", "{tmp}/no/traj.npy"], None, "does not exist; create it"),
]


@pytest.mark.parametrize("name, extra, make, needle", BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_exits_2_with_one_line_naming_the_problem(name, extra, make, needle, skill_file, tmp_path, capsys):
    skill = skill_file
    if callable(make):
        skill = make(tmp_path, skill_file)
    elif make == "missing":
        skill = tmp_path / "no-such-skill.npz"
    argv = []
    for a in extra:
        a = a.replace("{tmp}", str(tmp_path))
        if a == "{bad}":
            a = str(_targets(tmp_path, make))
        argv.append(a)
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "traj.npy")]
    code, stdout, err = _run(["reproduce", skill, *argv], capsys)
    assert code == 2, (stdout, err)
    assert err.startswith("mccb reproduce: error: ") and err.count("\n") == 1, err
    assert needle in err, err
    assert "Traceback" not in err
    assert not list(tmp_path.glob("*.npy")) and not list(tmp_path.glob(".*tmp*"))  # nothing written


def test_nothing_the_user_has_is_overwritten(skill_file, tmp_path, capsys):
    out = tmp_path / "traj.npy"
    out.write_bytes(b"mine")
    code, _, err = _run(["reproduce", skill_file, *GOOD, "--out", out], capsys)
    assert code == 2 and "exists; pass --force" in err and out.read_bytes() == b"mine"
    code, _, err = _run(["reproduce", skill_file, *GOOD, "--out", skill_file, "--force"], capsys)
    assert code == 2 and "must end in .npy" in err  # the skill itself is never the output
    assert mccb.MCCB.load(skill_file).n_nodes_ == 60
    code, _, err = _run(["reproduce", skill_file, *GOOD, "--out", out, "--force"], capsys)
    assert code == 0, err
    assert np.load(out).shape == (60, 3)


def test_the_output_may_not_be_the_targets_file(skill_file, tmp_path, capsys):
    from mccb.commands.reproduce import targets_to_json

    targets = tmp_path / "t.npy"  # an odd name, but it is the user's input
    targets.write_text(json.dumps(targets_to_json([0, 0, 0], [1, 0, 0])))
    code, _, err = _run(["reproduce", skill_file, "--targets", targets, "--out", targets, "--force"], capsys)
    assert code == 2 and "also an input" in err
    assert json.loads(targets.read_text())["schema"] == "mccb.targets/1"


# ------------------------------------------------------------------------------ mccb sim scene
def test_sim_scene_draws_the_scene_mccb_run_validates(tmp_path, capsys):
    """Scene K of seed S is mccb run's scene K (drawn here through sim.skills.variations.random_layouts)."""
    from sim.skills.variations import random_layouts
    from sim.jobs.demonstrations import load_demonstrations

    out = tmp_path / "scene.json"
    code, stdout, err = _run(["sim", "scene", "pressing", "--seed", "4", "--scene", "2", "--out", out], capsys)
    assert code == 0, err
    data = json.loads(out.read_text())
    demos = load_demonstrations("pressing")
    layout = random_layouts(demos.layout, 3, seed=4)[2]
    t = layout.targets()
    assert data["schema"] == "mccb.targets/1" and (data["skill"], data["seed"], data["scene"]) == ("pressing", 4, 2)
    assert np.allclose(data["start"], t["start"], rtol=0, atol=1e-12)
    assert np.allclose(data["goal"], t["goal"], rtol=0, atol=1e-12)
    assert [v["node"] for v in data["via"]] == demos.via_nodes
    assert np.allclose([v["point"] for v in data["via"]], t["via"], rtol=0, atol=1e-12)
    assert data["lower"][:2] == [None, None] and data["lower"][2] == pytest.approx(layout.table_z() + 0.02)
    assert data["layout"] == json.loads(json.dumps(layout.to_dict()))
    # another scene of the same seed differs; without --out the same JSON is printed
    code, printed, _ = _run(["sim", "scene", "pressing", "--seed", "4", "--scene", "2"], capsys)
    assert code == 0 and json.loads(printed) == data
    code, printed, _ = _run(["sim", "scene", "pressing", "--seed", "4", "--scene", "1"], capsys)
    assert json.loads(printed)["start"] != data["start"]


@pytest.mark.parametrize("argv, needle", [
    (["sim", "scene", "juggling"], "unknown skill 'juggling'"),
    (["sim", "scene", "picking", "--scene", "-1"], "at least 0"),
    (["sim", "scene", "picking", "--demos", "{tmp}/none.mat"], "does not exist"),
    (["sim", "scene", "picking", "--out", "{tmp}/scene.txt"], "must end in .json"),
])
def test_sim_scene_bad_input_exits_2(argv, needle, tmp_path, capsys):
    code, _, err = _run([a.replace("{tmp}", str(tmp_path)) for a in argv], capsys)
    assert code == 2 and err.startswith("mccb sim scene: error: ") and needle in err, err


@pytest.mark.slow
def test_skill_to_scene_to_trajectory_to_the_simulator(tmp_path, capsys):
    """The README's path: mccb run's skill, a new scene by seed, its trajectory, tracked by the Panda;
    the trajectory is the one mccb run itself reproduced in that scene."""
    run = tmp_path / "run"
    code, _, err = _run(["run", "picking", "--scenes", "2", "--seed", "7", "--video", "none", "--out", run], capsys)
    assert code == 0, err
    scene, traj, report = tmp_path / "scene.json", tmp_path / "traj.npy", tmp_path / "report.json"
    assert _run(["sim", "scene", "picking", "--seed", "7", "--scene", "1", "--out", scene], capsys)[0] == 0
    code, _, err = _run(["reproduce", run / "skill.npz", "--targets", scene, "--out", traj], capsys)
    assert code == 0 and err == "", err
    targets, X = json.loads(scene.read_text()), np.load(traj)
    for node, p in [(0, targets["start"]), (99, targets["goal"])] + [(v["node"], v["point"]) for v in targets["via"]]:
        assert np.max(np.abs(X[node] - p)) <= 1e-9
    # mccb run's scene 1: the same reproduction (the table bound is inactive there: solver tolerance only)
    ran = json.loads((run / "report.json").read_text())["scenes"][1]
    assert np.max(np.abs(np.array(ran["reproduction"]) - X)) <= 1e-6
    code, stdout, err = _run(["sim", "track", traj, "--skill", "picking", "--via-nodes", "31,64", "--report", report],
                             capsys)
    rep = json.loads(report.read_text())
    assert code == 0 and rep["success"], stdout
    assert all(v["hit"] for v in rep["via_points"])
    # the magnets the tracker laid out from the trajectory are the scene's
    placed = [m["rest_position_m"][:2] for m in rep["task"]["magnets"]]
    assert np.allclose(placed, np.array(targets["layout"]["magnets"])[:, :2], atol=1e-4)
