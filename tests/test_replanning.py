"""Re-planning from an executed prefix (mccb.replanning): the fast re-solve is the full re-solve."""

from __future__ import annotations

import numpy as np
import pytest

import mccb
from mccb.baselines import DMPBaseline, ProMPBaseline
from mccb.exceptions import InvalidInputError
from mccb.replanning import MCCBReplanner, can_replan, full_replan, replanner

VIA = [20, 40]


@pytest.fixture(scope="module")
def demos():
    """Six 3-D demonstrations of 60 nodes that vary on every axis (a moved point stays in their spread)."""
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.0, 60)
    out = []
    for _ in range(6):
        a, b, c, d = rng.normal(0.0, 0.1, 4)
        out.append(np.c_[t * (1 + a) + 0.1 * np.sin(np.pi * t) * b, np.sin(np.pi * t) * (1 + c),
                         0.3 * np.sin(2 * np.pi * t) * (1 + d) + 0.1 * t * a])
    return np.stack(out)


@pytest.fixture(scope="module")
def ensemble(demos):
    return mccb.MCCB(n_components=3, random_state=0).fit(demos, via_nodes=VIA)


def _targets(D):
    return D[0, 0], D[0, -1], {v: D[0, v] for v in VIA}


def test_the_ensembles_replan_is_the_full_resolve_for_every_executed_node(ensemble, demos):
    start, goal, via = _targets(demos)
    planner = replanner(ensemble)
    assert isinstance(planner, MCCBReplanner) and planner.n_members == len(ensemble.members_) == 6
    X = planner.plan(start, goal, via)
    moved_goal = goal + [0.0, 0.05, -0.03]
    moved = {20: via[20] + [0.03, -0.02, 0.0], 40: via[40] + [0.05, 0.0, 0.02]}
    for k in (0, 1, 7, 19, 20, 33, 40, 41, 58):
        Y = planner.replan(X, k, moved_goal, moved)
        # an independent path: each member's reduced system factorised anew, the mean taken by the ensemble
        Z = full_replan(ensemble, X, k, moved_goal, moved)
        assert np.max(np.abs(Y - Z)) < 1e-9, k
        assert np.array_equal(Y[: k + 1], X[: k + 1])  # the executed nodes, bit for bit
        assert np.array_equal(Y[-1], moved_goal)
        for v, p in moved.items():
            assert np.array_equal(Y[v], p if v > k else X[v])  # a via point already passed stays as executed


def test_a_single_model_replans_as_the_full_resolve(demos):
    model = mccb.MCCB(n_components=3, weights="tangent").fit(demos, via_nodes=VIA)
    start, goal, via = _targets(demos)
    planner = replanner(model)
    X = planner.plan(start, goal, via)
    Y = planner.replan(X, 25, goal + 0.05, via)
    assert planner.n_members == 1
    assert np.max(np.abs(Y - full_replan(model, X, 25, goal + 0.05, via))) < 1e-9


def test_a_replan_that_would_cross_the_lower_bound_is_solved_with_it(ensemble, demos):
    start, goal, via = _targets(demos)
    planner = replanner(ensemble)
    X = planner.plan(start, goal, via)
    k = 25
    goal_low = goal.copy()
    goal_low[2] = X[k:, 2].min()  # a goal on the bound pulls the unbounded re-plan below it
    floor = np.array([-np.inf, -np.inf, goal_low[2]])
    assert np.min(planner.replan(X, k, goal_low, via)[k + 1:, 2]) < floor[2] - 1e-6
    assert not planner.last_bounded  # no bound given: the fast path
    Y = planner.replan(X, k, goal_low, via, lower=floor)
    assert planner.last_bounded
    assert np.min(Y[k + 1:, 2]) >= floor[2] - 1e-9
    assert np.array_equal(Y[: k + 1], X[: k + 1]) and np.allclose(Y[-1], goal_low, atol=1e-12)


def test_the_dmps_goal_is_switched_online_from_its_state_at_the_executed_node(demos):
    dmp = DMPBaseline().fit(demos)
    start, goal, via = _targets(demos)
    planner = replanner(dmp)
    X = planner.plan(start, goal)
    assert np.max(np.abs(X - dmp.reproduce(start, goal))) < 1e-12  # step by step is the open-loop run
    assert np.array_equal(planner.replan(X, 30, goal), X)  # the same goal: the same run, continued exactly
    new_goal = goal + [0.0, 0.2, 0.0]
    Y = planner.replan(X, 30, new_goal)
    assert np.array_equal(Y[:31], X[:31])
    assert np.linalg.norm(Y[-1] - new_goal) < 0.25 * np.linalg.norm(X[-1] - new_goal)
    with pytest.raises(InvalidInputError, match="did not make the plan"):
        planner.replan(X + 1e-3, 30, goal)


def test_the_promp_is_conditioned_again_on_the_new_points(demos):
    promp = ProMPBaseline().fit(demos)
    start, goal, via = _targets(demos)
    planner = replanner(promp)
    X = planner.plan(start, goal, via)
    moved = {20: via[20], 40: via[40] + [0.1, 0.0, 0.0]}
    Y = planner.replan(X, 30, goal + 0.1, moved)
    assert np.array_equal(Y[:31], X[:31])
    assert np.linalg.norm(Y[40] - moved[40]) < 1e-5 and np.linalg.norm(Y[-1] - (goal + 0.1)) < 1e-5


def test_bad_replans_are_refused_with_what_is_wrong(ensemble, demos):
    start, goal, via = _targets(demos)
    planner = replanner(ensemble)
    X = planner.plan(start, goal, via)
    with pytest.raises(InvalidInputError, match=r"executed node must be an integer in \[0, 58\]"):
        planner.replan(X, 59, goal, via)
    with pytest.raises(InvalidInputError, match=r"plan must be a finite \(60, 3\) array"):
        planner.replan(X[:-1], 3, goal, via)
    with pytest.raises(InvalidInputError, match="via node 60"):
        planner.replan(X, 3, goal, {60: goal})
    with pytest.raises(InvalidInputError, match="finite points of dimension 3"):
        planner.replan(X, 3, [0.0, np.nan, 0.0], via)
    with pytest.raises(InvalidInputError, match="cannot re-plan"):
        replanner(object())
    assert can_replan(mccb.MCCB()) and can_replan(DMPBaseline()) and not can_replan(object())
