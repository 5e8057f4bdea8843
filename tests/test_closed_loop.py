"""The closed loop in the sim: a C2 switched path, props moved in MuJoCo, perception, re-planning rollouts."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mccb
from mccb.replanning import replanner
from sim.api import Simulator
from sim.control.online import SwitchedPath
from sim.control.rate import ControlRate
from sim.control.trajectory import TimedTrajectory
from sim.exceptions import SimInputError
from sim.jobs.demonstrations import load_demonstrations
from sim.jobs.planning import plan_scene
from sim.scene.live import move_props
from sim.scene.physics import PhysicsScales
from sim.scene.scene import Scene
from sim.skills import PickingLayout, PressingLayout, PushingLayout
from sim.skills.perception import Perception, Perceiver
from sim.skills.variations import MidMove
from sim.skills.world import ClosedLoop, World


def _derivatives(f, t, h=1e-4):
    """Position, velocity and acceleration of f at t by central differences."""
    return f(t), (f(t + h) - f(t - h)) / (2 * h), (f(t + h) - 2 * f(t) + f(t - h)) / h ** 2


def test_a_switched_path_stays_c2_at_both_ends_of_the_join():
    rng = np.random.default_rng(0)
    X = np.cumsum(rng.normal(0, 0.01, (40, 3)), axis=0)
    old, new = TimedTrajectory(X, 4.0), TimedTrajectory(X + np.linspace(0, 0.05, 40)[:, None], 4.0)
    path = SwitchedPath(old, blend_s=0.3)
    path.switch(1.7, new)
    path.switch(1.8, TimedTrajectory(X - 0.02, 4.0))  # a second switch inside the first join
    for t in (1.7, 1.8, 2.1):
        eps = 1e-3  # just before and after each junction: no jump in position, velocity or acceleration
        before, after = _derivatives(path.position, t - eps), _derivatives(path.position, t + eps)
        for a, b, scale in zip(before, after, (1e-3, 1e-2, 1.0)):
            assert np.max(np.abs(a - b)) < scale, t
    assert np.allclose(path.position(3.0), TimedTrajectory(X - 0.02, 4.0).position(3.0))  # the last plan, once joined
    with pytest.raises(SimInputError, match="blend must be a positive"):
        SwitchedPath(old, blend_s=0.0)


def test_a_prop_moved_in_mujoco_stands_where_a_scene_built_moved_has_it():
    for layout, offset in ((PickingLayout(), (0.0, 0.04, 0.0)), (PressingLayout(), (0.03, -0.02, 0.0)),
                           (PushingLayout(), (-0.02, 0.03, 0.0))):
        moved = layout.moved(np.asarray(offset))
        scene, built = Scene(layout), Scene(moved)
        assert move_props(scene, moved) >= 2
        assert np.array_equal(scene.data.geom_xpos, built.data.geom_xpos), layout.skill
        assert np.array_equal(scene.data.xpos, built.data.xpos), layout.skill
    with pytest.raises(SimInputError, match="not a position"):
        move_props(Scene(PushingLayout()), PushingLayout(lid_travel=0.05))


def test_physics_scales_change_the_model_for_the_rollout_only():
    scene = Scene(PushingLayout())
    m = scene.model
    friction, mass = m.geom_friction.copy(), m.body_mass.copy()
    lid = m.body("box/lid").id
    with PhysicsScales(friction=0.5, mass=3.0, servo_gain=0.25).applied(scene):
        assert np.allclose(m.geom_friction[:, 0], friction[:, 0] * 0.5)
        assert m.body_mass[lid] == pytest.approx(mass[lid] * 3.0)
        assert m.body_mass[1] == mass[1]  # the robot's bodies are not props
    assert np.array_equal(m.geom_friction, friction) and np.array_equal(m.body_mass, mass)
    for bad in ({"friction": 0.0}, {"mass": -1.0}, {"servo_gain": math.inf}):
        with pytest.raises(SimInputError, match="scale must be a finite number > 0"):
            PhysicsScales(**bad)


def test_the_control_rate_must_divide_the_physics_rate():
    assert ControlRate(100).tracker_config().control_dt == 0.01
    assert ControlRate(25).tracker_config().control_dt == 0.04
    with pytest.raises(SimInputError, match="above the physics rate"):
        ControlRate(1000)
    with pytest.raises(SimInputError, match="not a whole number of physics steps"):
        ControlRate(30)


def test_perception_sees_late_and_holds_its_error_until_the_prop_moves():
    a = PushingLayout()
    b = a.moved(np.array([0.05, 0.0, 0.0]))
    history = [(-math.inf, a), (1.0, b)]
    late = Perceiver(Perception(latency_s=0.3), lambda: history, seed=(0, 1))
    assert np.array_equal(late.targets(1.2)[0], a.goal) and np.array_equal(late.targets(1.3)[0], b.goal)
    noisy = Perceiver(Perception(noise_m=0.01), lambda: history, seed=(0, 1))
    g0, g1, g2 = noisy.targets(0.0)[0], noisy.targets(0.9)[0], noisy.targets(1.0)[0]
    assert np.array_equal(g0, g1)  # held while the box stands still
    assert not np.allclose(g2 - b.goal, g0 - a.goal)  # drawn anew once it moved
    again = Perceiver(Perception(noise_m=0.01), lambda: history, seed=(0, 1))
    assert np.array_equal(again.targets(1.0)[0], g2)  # the same draws in any process
    with pytest.raises(SimInputError, match="latency"):
        Perception(latency_s=-0.1)


def test_a_mid_motion_move_is_drawn_before_the_plan_needs_the_prop():
    rng = np.random.default_rng(5)
    moves = [MidMove(0.05).draw(PressingLayout(), 7.7, rng) for _ in range(50)]
    phases = [m.time_s / 7.7 for m in moves]
    assert min(phases) >= 0.1 and max(phases) <= 45 / 99 - 0.2  # pressing: before its first press, with time to answer
    assert all(np.isclose(np.hypot(*m.offset[:2]), 0.05) and m.offset[2] == 0.0 for m in moves)
    assert MidMove(0.0).draw(PressingLayout(), 7.7, rng) is None
    with pytest.raises(SimInputError, match="mid-motion move must be a finite distance >= 0"):
        MidMove(-0.01)


@pytest.fixture(scope="module")
def pushing():
    demos = load_demonstrations("pushing")
    model = mccb.MCCB(n_components=5, weights="paper").fit(demos.D, via_nodes=demos.via_nodes)
    return demos, model


def test_the_closed_loop_answers_a_moved_box_that_open_loop_misses(pushing):
    demos, model = pushing
    scene = plan_scene(demos, seed=0, k=1)
    planner = replanner(model)
    X = planner.plan(scene.start, scene.goal, scene.via_points, lower=scene.lower)
    move = MidMove(0.05).draw(scene.layout, demos.duration, np.random.default_rng(3))
    simulator = Simulator()
    track = dict(layout=scene.layout, via_nodes=list(scene.via_nodes), duration=demos.duration)
    open_loop = simulator.track(X, **track, world=World(moves=(move,)))
    closed = simulator.track(X, **track, world=World(moves=(move,), loop=ClosedLoop(planner, lower=tuple(scene.lower))))
    assert not open_loop.success and "via_points" in [c["name"] for c in open_loop.report["checks"] if not c["passed"]]
    assert closed.success, [c for c in closed.report["checks"] if not c["passed"]]
    assert len(closed.replans) == 1 and closed.replans[0].time_s >= move.time_s
    # the verdict is the moved box's: its goal is where the box went
    assert closed.report["layout"]["push_end"] == pytest.approx(list(move.layout.push_end))
    # without a move the closed loop never re-plans, and its rollout is the open loop's, bit for bit
    still = simulator.track(X, **track, world=World(loop=ClosedLoop(planner)))
    plain = simulator.track(X, **track)
    assert still.replans == [] and np.array_equal(still.rollout.achieved, plain.rollout.achieved)


def test_heavier_props_keep_the_physics_stable():
    # scaling masses without MuJoCo's derived constants (mj_setConst) made a carried magnet's weld diverge
    layout = PickingLayout()
    X, via = layout.scripted_path(100)
    result = Simulator().track(X, layout=layout, via_nodes=via, duration=6.0,
                               world=World(physics=PhysicsScales(mass=2.0)))
    assert result.success, [c for c in result.report["checks"] if not c["passed"]]
