"""sim.control.ik.IKStep is mink.solve_ik's step, bit for bit, on the tracker's own IK problem."""

from __future__ import annotations

import mink
import numpy as np
import pytest

from sim.control.ik import IKStep
from sim.scene.scene import Scene
from sim.control.tracker import Tracker


@pytest.fixture(scope="module")
def tracker():
    return Tracker(Scene())


def _mink_step(tr: Tracker, dt: float, solver: str = "daqp") -> np.ndarray:
    return mink.solve_ik(tr.configuration, tr.tasks, dt, solver, damping=tr.config.damping, limits=tr.limits)


def test_the_step_equals_mink_solve_ik_bit_for_bit_with_and_without_the_table_rows(tracker):
    rng = np.random.default_rng(3)
    cfg, collision = tracker.configuration, tracker.limits[2]
    table_rows = free = 0
    for trial in range(60):
        # start poses over the whole workspace, some of them just above the table (clearance rows active)
        p = np.array([rng.uniform(0.3, 0.7), rng.uniform(-0.3, 0.3), rng.choice([0.02, 0.05, 0.3, 0.5])])
        tracker.solve_start(p)
        q = cfg.q.copy()
        q[tracker._ik_qadr] += rng.normal(0.0, 0.05, 7)
        cfg.update(q)
        tracker._set_target(p + rng.normal(0.0, 0.03, 3))
        for dt in (0.01, 0.02):
            active = bool(np.isfinite(collision.compute_qp_inequalities(cfg, dt).h).any())  # hand near the table
            table_rows, free = table_rows + active, free + (not active)
            problem = mink.build_ik(cfg, tracker.tasks, dt, tracker.config.damping, tracker.limits)
            (H, c), (G, h) = tracker._step._objective(), tracker._step._inequalities(dt)
            for mine, theirs in ((H, problem.P), (c, problem.q), (G, problem.G), (h, problem.h)):
                assert np.array_equal(mine, theirs)  # the same QP, not only the same solution
            expected = _mink_step(tracker, dt)
            got = tracker._step(dt)
            assert np.array_equal(got, expected), (trial, dt, np.abs(got - expected).max())
            np.testing.assert_array_equal(cfg.q, q)  # the step does not move the configuration
    assert table_rows > 10 and free > 10  # both kinds of problem were compared


def test_a_whole_plan_equals_one_made_with_mink_solve_ik(tracker):
    from sim.control.trajectory import TimedTrajectory

    X = np.stack([np.linspace(0.35, 0.6, 40), np.linspace(-0.2, 0.2, 40), 0.04 + 0.2 * np.sin(np.linspace(0, 3, 40))], 1)
    trajectory = TimedTrajectory(X, duration=2.0)
    lean = tracker.plan(trajectory)
    reference = Tracker(Scene())
    reference._step = lambda dt: _mink_step(reference, dt)
    plain = reference.plan(trajectory)
    for name in ("q", "qd", "tcp"):
        np.testing.assert_array_equal(getattr(lean, name), getattr(plain, name))


@pytest.mark.filterwarnings("ignore:Converted matrix")
def test_other_solvers_go_through_mink(tracker):
    step = IKStep(tracker.configuration, tracker.tasks, tracker.limits, tracker.config.damping, solver="clarabel")
    assert not step.lean
    tracker.solve_start(np.array([0.5, 0.0, 0.3]))
    np.testing.assert_array_equal(step(0.01), _mink_step(tracker, 0.01, "clarabel"))


def test_an_infeasible_step_raises_as_mink_does():
    tr = Tracker(Scene())
    tr.solve_start(np.array([0.5, 0.0, 0.3]))  # sets the posture target
    q = tr.configuration.q.copy()
    j = tr._ik_qadr[3]
    q[j] = tr.configuration.model.jnt_range[3, 1] + 0.5  # far past a limit: the limit rows ask for
    tr.configuration.update(q)  # more than the velocity rows allow in one step
    tr._set_target(np.array([0.5, 0.0, 0.3]))
    with pytest.raises(mink.NoSolutionFound):
        _mink_step(tr, 0.01)
    with pytest.raises(mink.NoSolutionFound):
        tr._step(0.01)
