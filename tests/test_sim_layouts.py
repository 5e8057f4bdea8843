"""Skill layouts: explicit prop positions, their targets, task frames, inference from data."""

from __future__ import annotations

import numpy as np
import pytest

from sim.exceptions import InvalidLayoutError, UnknownSkillError
from sim.scene.frames import TaskFrame
from sim.scene.scene import Scene
from sim.skills import SKILLS, PickingLayout, PressingLayout, PushingLayout, layout_class


def test_task_frames_round_trip_and_keep_up_up():
    frame = TaskFrame(0.7, (0.3, -0.2, 0.1))
    P = np.random.default_rng(1).normal(size=(20, 3))
    np.testing.assert_allclose(frame.from_base(frame.to_base(P)), P, atol=1e-12)
    np.testing.assert_allclose(frame.to_base(P)[:, 2] - P[:, 2], 0.1)


@pytest.mark.parametrize("cls", [PickingLayout, PressingLayout, PushingLayout])
def test_explicit_layouts_tell_start_goal_and_via_points(cls):
    layout = cls()
    t = layout.targets()
    assert t["start"].shape == (3,) and t["goal"].shape == (3,)
    assert t["via"].shape == (cls.n_via, 3)
    # plumbing: the registry hands out the class itself
    assert layout_class(cls.skill) is cls
    assert SKILLS[cls.skill] is cls
    X, via = layout.scripted_path(30)
    assert X.shape == (30, 3) and len(via) == cls.n_via
    np.testing.assert_allclose(X[0], t["start"])
    np.testing.assert_allclose(X[-1], t["goal"])
    np.testing.assert_allclose(X[via], t["via"])


@pytest.mark.parametrize("cls, skill_point, base_point", [
    # the documented frames: picking is the base frame; pressing: yaw +90 deg, origin
    # (0.35, 0.10, 0.10); pushing: yaw -90 deg, origin (0.60, 0.35, 0.12)
    (PickingLayout, (0.1, 0.2, 0.3), (0.1, 0.2, 0.3)),
    (PressingLayout, (0.1, 0.0, 0.0), (0.35, 0.20, 0.10)),
    (PressingLayout, (0.0, -0.1, -0.1), (0.45, 0.10, 0.0)),
    (PushingLayout, (0.0, 0.1, 0.0), (0.70, 0.35, 0.12)),
    (PushingLayout, (0.1, 0.0, -0.12), (0.60, 0.25, 0.0)),
])
def test_targets_map_to_the_documented_places_in_the_base_frame(cls, skill_point, base_point):
    np.testing.assert_allclose(cls.frame.to_base(np.array(skill_point)), base_point, atol=1e-12)
    layout = cls()
    assert layout.table_z() == pytest.approx(-cls.frame.origin[2])
    base = layout.targets_in_base()
    assert base["goal"][2] > 0.0 and np.all(base["via"][:, 2] > 0.0)  # above the table top z = 0


def test_reach_checks_tell_reachable_from_unreachable_layouts():
    from sim.control.tracker import Tracker

    near = PickingLayout()
    far = PickingLayout(magnets=((0.97, -0.05, 0.10), (0.60, 0.08, 0.08)))
    assert near.within_reach_envelope() and not far.within_reach_envelope()
    errors = Tracker(Scene(near)).reach_errors(far.targets_in_base()["via"])
    assert errors[0] > 0.05 and errors[1] < 1e-3


def test_props_are_built_where_the_layout_says():
    picking = PickingLayout(start=(0.4, -0.2, 0.3), magnets=((0.62, -0.12, 0.10), (0.50, 0.15, 0.14)),
                            place=(0.45, 0.3, 0.2))
    scene = Scene(picking)
    magnets = [p for p in scene.props if p.name.startswith("magnet")]
    assert [p.name for p in scene.props] == ["block_0", "magnet_0", "block_1", "magnet_1"]
    for magnet, top in zip(magnets, picking.magnets):
        centre = scene.physics.bind(magnet.frame).xpos
        np.testing.assert_allclose(centre + [0, 0, 0.004], top, atol=1e-9)
    assert scene.model.body("magnet_0/").id == scene.physics.bind(magnets[0].frame).element_id  # names prefixed

    pressing = PressingLayout(start=(0.0, -0.2, 0.25), pegs=((-0.05, -0.05, 0.02), (0.04, -0.02, 0.0)))
    scene = Scene(pressing)
    m, d = scene.model, scene.data
    for i, pressed in enumerate(pressing.pegs):
        g = m.geom(f"pegboard/peg_{i}").id
        top = d.geom_xpos[g] + [0, 0, m.geom_size[g][1]]
        np.testing.assert_allclose(top, pressing.frame.to_base(pressed) + [0, 0, pressing.travel], atol=1e-9)

    pushing = PushingLayout(start=(0.0, -0.3, 0.15), push_end=(0.05, -0.1, -0.03), lid_travel=0.05)
    scene = Scene(pushing)
    m, d = scene.model, scene.data
    lid = m.geom("box/lid").id
    # Lid back face (skill -y side) when shut = push_end + 0.012 m along skill +y.
    back_open = pushing.frame.from_base(d.geom_xpos[lid])[1] - m.geom_size[lid][1]
    assert back_open == pytest.approx(pushing.push_end[1] + 0.012 - 0.05, abs=1e-9)


def test_rail_data_lands_in_the_workspace(sim_rail_demos):
    for skill, (demos, _) in sim_rail_demos.items():
        P = layout_class(skill).frame.to_base(demos.reshape(-1, 3))
        r = np.hypot(P[:, 0], P[:, 1])
        assert r.min() > 0.25 and r.max() < 0.8, skill
        assert P[:, 2].min() > 0.05, skill  # above the table (z = 0)


def test_layouts_inferred_from_rail_trajectories(sim_rail_demos):
    X = sim_rail_demos["picking"][0][0]
    picking = PickingLayout.from_trajectory(X, [31, 64])
    # plumbing: the magnets are read off the via nodes, the place off the last node
    np.testing.assert_allclose(picking.via_points(), X[[31, 64]])
    np.testing.assert_allclose(picking.goal, X[-1])
    # independent: where the RAIL picking recordings put the magnets (sim.skills.picking's doc)
    np.testing.assert_allclose(picking.via_points(), [[0.74, -0.04, 0.16], [0.62, 0.08, 0.08]], atol=0.015)

    X = sim_rail_demos["pressing"][0][0]
    pressing = PressingLayout.from_trajectory(X)
    np.testing.assert_allclose(pressing.goal, X[-1])
    # independent: the RAIL pegs (sim.skills.pressing's doc), found without a via node
    np.testing.assert_allclose(pressing.pegs, [[-0.03, -0.06, 0.0], [0.02, -0.03, -0.01]], atol=0.015)
    first = pressing.via_points()[0]
    assert 40 <= int(np.argmin(np.linalg.norm(X - first, axis=1))) <= 65  # the first press, mid-path
    assert abs(first[2] - X[:70, 2].min()) < 1e-9

    X = sim_rail_demos["pushing"][0][0]
    pushing = PushingLayout.from_trajectory(X)
    np.testing.assert_allclose(pushing.goal, X[-1])
    assert 0.015 <= pushing.lid_travel <= 0.06


@pytest.mark.parametrize("make, message", [
    (lambda: PickingLayout(magnets=((0.6, 0.0, 0.1), (0.62, 0.02, 0.1))), "overlap"),
    (lambda: PickingLayout(magnets=((0.6, 0.0, 0.005), (0.5, 0.2, 0.1))), "above the table"),
    (lambda: PickingLayout(magnets=((0.1, 0.0, 0.1), (0.5, 0.2, 0.1))), "base footprint"),
    (lambda: PickingLayout(magnets=((0.6, 0.0, 0.1),)), "exactly 2"),
    (lambda: PickingLayout(start=(0.4, np.nan, 0.3)), "3 finite numbers"),
    (lambda: PressingLayout(pegs=((0.0, -0.05, 0.0), (0.01, -0.05, 0.0))), "apart"),
    (lambda: PressingLayout(travel=0.2), "travel"),
    (lambda: PushingLayout(push_end=(0.0, 0.6, 0.0)), "axis"),
    (lambda: PushingLayout(push_end=(0.0, -0.1, -0.115)), "above the table"),
])
def test_invalid_layouts_are_refused(make, message):
    with pytest.raises(InvalidLayoutError, match=message):
        make()


def test_unknown_skill_is_refused():
    with pytest.raises(UnknownSkillError, match="picking, pressing, pushing"):
        layout_class("juggling")
    with pytest.raises(ValueError):
        layout_class("juggling")
