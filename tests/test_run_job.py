"""The main job end to end: learn from demonstrations, reproduce in new scenes, succeed in the sim."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.api import track
from sim.jobs.config import RunConfig
from sim.jobs.run import learn_skill, reproduce_in_scene, run_skill
from sim.skills.variations import random_layouts
from sim.jobs.demonstrations import load_demonstrations


@pytest.mark.parametrize("skill", ["picking", "pressing", "pushing"])
def test_learned_skill_succeeds_in_new_scenes(skill, tmp_path):
    result = run_skill(RunConfig(skill, n_scenes=3, seed=11, out=tmp_path / skill, video="none"))
    report = json.loads((tmp_path / skill / "report.json").read_text())
    assert report["success_rate"] == 1.0, [s["report"]["task"] for s in report["scenes"]]
    assert result.success_rate == 1.0
    assert (tmp_path / skill / "skill.npz").is_file()
    for scene in report["scenes"]:
        assert all(v["hit"] for v in scene["report"]["via_points"])
        X = np.array(scene["reproduction"])
        layout = scene["report"]["layout"]
        np.testing.assert_allclose(X[0], layout["start"], atol=1e-9)
    assert sum(report["weights"]["alpha"]) == pytest.approx(1.0)


@pytest.fixture(scope="module")
def picking_case():
    data = load_demonstrations("picking")
    model = learn_skill(data)
    layout = random_layouts(data.layout, 1, seed=5)[0]
    return data, model, layout


def test_a_via_point_shifted_by_5_cm_fails_the_task(picking_case):
    data, model, layout = picking_case
    X, _ = reproduce_in_scene(model, layout, data.via_nodes)
    good = track(X, layout=layout, via_nodes=data.via_nodes, duration=data.duration)
    assert good.success
    t = layout.targets()
    wrong = {data.via_nodes[0]: t["via"][0], data.via_nodes[1]: t["via"][1] + [0.0, 0.05, 0.0]}
    broken = model.reproduce(t["start"], t["goal"], wrong)  # the second pick planned 5 cm off its magnet
    bad = track(broken, layout=layout, via_nodes=data.via_nodes, duration=data.duration)
    assert not bad.success
    assert bad.report["via_points"][0]["hit"] and not bad.report["via_points"][1]["hit"]
    assert bad.report["task"]["magnets"][1]["captured"] is False


def test_the_table_bound_is_imposed_only_where_needed(picking_case):
    data, model, layout = picking_case
    X, bounded = reproduce_in_scene(model, layout, data.via_nodes)
    assert not bounded and np.min(X[:, 2]) >= layout.table_z() + 0.02
    t = layout.targets()
    lowest_point = min(t["start"][2], t["goal"][2], *t["via"][:, 2])
    floor = lowest_point - 1e-4
    assert np.min(X[:, 2]) < floor - 2e-4  # the free reproduction dips below the lowest magnet
    Xb, bounded = reproduce_in_scene(model, layout, data.via_nodes, clearance=floor - layout.table_z())
    assert bounded
    assert np.min(Xb[:, 2]) >= floor - 1e-6
    np.testing.assert_allclose(Xb[data.via_nodes], t["via"], atol=1e-6)


def test_bad_inputs_are_rejected_with_clear_messages(tmp_path):
    with pytest.raises(ValueError, match="choose from picking, pressing, pushing"):
        run_skill(RunConfig("juggling", out=tmp_path / "x"))
    with pytest.raises(ValueError, match="at least 1"):
        run_skill(RunConfig("pushing", n_scenes=0, out=tmp_path / "x"))
    junk = tmp_path / "junk.mat"
    junk.write_text("not a MATLAB file")
    with pytest.raises(ValueError, match="junk.mat"):
        run_skill(RunConfig("pushing", demos=junk, out=tmp_path / "x"))
    flat = tmp_path / "flat.npz"
    np.savez(flat, positions=np.zeros((3, 50, 2)), times=np.tile(np.linspace(0, 1, 50), (3, 1)))
    with pytest.raises(ValueError, match="3-D"):
        run_skill(RunConfig("pushing", demos=flat, out=tmp_path / "x"))


def test_demonstrations_outside_the_workspace_name_the_point(tmp_path):
    data = load_demonstrations("picking")
    far = np.stack(data.raw) + [2.0, 0.0, 0.0]  # two metres in front of the arm
    path = tmp_path / "far.npz"
    np.savez(path, positions=far, times=np.tile(np.linspace(0, 8.5, far.shape[1]), (len(far), 1)))
    with pytest.raises(ValueError, match=r"workspace.*magnet 0"):
        run_skill(RunConfig("picking", demos=path, out=tmp_path / "x"))


def test_an_earlier_run_is_not_overwritten_without_force(tmp_path):
    out = tmp_path / "run"
    run_skill(RunConfig("pushing", n_scenes=1, out=out, video="none"))
    before = (out / "report.json").read_text()
    with pytest.raises(ValueError, match="--force"):
        run_skill(RunConfig("pushing", n_scenes=1, out=out, video="none"))
    assert (out / "report.json").read_text() == before
    run_skill(RunConfig("pushing", n_scenes=1, seed=1, out=out, video="none", force=True))
    assert json.loads((out / "report.json").read_text())["seed"] == 1


def test_new_scenes_are_seeded_within_their_ranges_and_leave_room_for_the_hand():
    from sim.skills.variations import HAND_CLEAR_X, HAND_CLEAR_Y, hand_fits
    from sim.skills import PickingLayout, PressingLayout

    nominal = PickingLayout()
    ten = random_layouts(nominal, 10, seed=3)
    assert random_layouts(nominal, 3, seed=3) == ten[:3]  # scene k does not depend on K
    assert random_layouts(nominal, 3, seed=4) != ten[:3]
    for layout in ten:
        offsets = np.asarray(layout.magnets) - np.asarray(nominal.magnets)
        assert np.all(np.abs(offsets[:, :2]) <= 0.05) and np.all(offsets[:, 2] == 0)
        assert np.all(np.abs(np.asarray(layout.start) - nominal.start) <= [0.05, 0.05, 0.025])
        assert hand_fits(layout)
    crowded = PickingLayout(magnets=((0.65, 0.0, 0.16), (0.65 + HAND_CLEAR_X / 2, HAND_CLEAR_Y / 2, 0.08)))
    assert not hand_fits(crowded)
    pegs = [np.asarray(p.pegs) for p in random_layouts(PressingLayout(), 5, seed=0)]
    base = np.asarray(PressingLayout().pegs)
    for p in pegs:  # the pegged base moves as one piece
        np.testing.assert_allclose(p[1] - p[0], base[1] - base[0], atol=1e-12)
    with pytest.raises(ValueError, match="at least 1"):
        random_layouts(nominal, 0)


def test_pushing_must_come_down_behind_the_lid():
    from sim.skills import PushingLayout

    layout = PushingLayout()
    X, via = layout.scripted_path(60)
    # the path slows into its corners (minimum jerk), so the node before the corner is already within the
    # descent's tolerance: the recorded-descent rule finds it, one node early and within 5 mm of the via point
    behind = PushingLayout.behind_node(X)
    assert behind in (via[0] - 1, via[0]) and np.linalg.norm(X[behind] - X[via[0]]) < 0.005
    np.testing.assert_allclose(X[via[0]], layout.behind(), atol=1e-9)
    good = track(X, layout=layout, via_nodes=via)
    assert good.success and good.report["via_points"][0]["hit"]
    early = X.copy()
    early[: via[0] + 1, 1] += 0.05  # come down 5 cm early: onto the open lid
    bad = track(early, layout=layout, via_nodes=via)
    assert not bad.report["via_points"][0]["hit"] and not bad.report["all_via_points_hit"]


def test_rail_pushing_gets_its_via_node_from_the_recorded_descent(rail_dir):
    data = load_demonstrations("pushing", rail_dir / "subject_5_pushing.mat")
    (node,) = data.via_nodes
    assert 0 < node < 99
    layout = data.layout
    assert layout.lid_travel >= 0.015
    assert np.linalg.norm(layout.behind() - layout.via_points()[0]) == 0.0
