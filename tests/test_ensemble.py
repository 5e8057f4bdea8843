"""BaggedMCCB: constraints met exactly by the mean reproduction, leave-one-out members, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import mccb
from mccb.ensemble import BaggedMCCB


@pytest.fixture(scope="module")
def bagged(picking_demos):
    return BaggedMCCB().fit(picking_demos, via_nodes=[31, 64])


def _new_points(model):
    mean = np.mean([m.mean_ for m in model.members_], axis=0)
    start, goal = mean[0] + [0.03, -0.02, 0.01], mean[-1] + [-0.02, 0.04, 0.0]
    return start, goal, {31: mean[31] + [0.04, 0.0, -0.02], 64: mean[64] + [0.0, -0.03, 0.02]}


def test_start_goal_and_via_points_are_met_exactly(bagged):
    start, goal, via = _new_points(bagged)
    X = bagged.reproduce(start, goal, via)
    assert X.shape == (100, 3)
    for node, p in {0: start, 99: goal, **via}.items():
        np.testing.assert_allclose(X[node], p, atol=1e-12, rtol=0)


def test_bounds_and_largest_step_hold_for_the_mean(bagged):
    start, goal, via = _new_points(bagged)
    free = bagged.reproduce(start, goal, via)
    floor = float(np.quantile(free[:, 2], 0.3))  # cuts the unbounded reproduction
    step = 0.9 * float(np.max(np.linalg.norm(np.diff(free, axis=0), axis=1)))
    start, goal = np.maximum(start, [-np.inf, -np.inf, floor]), np.maximum(goal, [-np.inf, -np.inf, floor])
    via = {k: np.maximum(v, [-np.inf, -np.inf, floor]) for k, v in via.items()}
    X = bagged.reproduce(start, goal, via, lower=[-np.inf, -np.inf, floor], max_step=step)
    assert np.min(free[:, 2]) < floor - 1e-3
    assert np.min(X[:, 2]) >= floor - 1e-9
    assert np.max(np.linalg.norm(np.diff(X, axis=0), axis=1)) <= step + 1e-9
    np.testing.assert_allclose(X[31], via[31], atol=1e-9, rtol=0)


def test_member_j_never_sees_demonstration_j(picking_demos, bagged):
    changed = picking_demos.copy()
    changed[2] += np.linspace(0, 0.05, 100)[:, None]  # a very different demonstration 2
    other = BaggedMCCB().fit(changed, via_nodes=[31, 64])
    start, goal, via = _new_points(bagged)
    np.testing.assert_array_equal(other.members_[2].reproduce(start, goal, via),
                                  bagged.members_[2].reproduce(start, goal, via))
    assert not np.allclose(other.members_[0].reproduce(start, goal, via),
                           bagged.members_[0].reproduce(start, goal, via), atol=1e-6)


def test_same_seed_same_reproduction_and_batch_agrees(picking_demos, bagged):
    start, goal, via = _new_points(bagged)
    again = BaggedMCCB(random_state=0).fit(picking_demos, via_nodes=[31, 64])
    np.testing.assert_array_equal(again.reproduce(start, goal, via), bagged.reproduce(start, goal, via))
    starts = np.stack([start, picking_demos[1, 0]])
    goals = np.stack([goal, picking_demos[1, -1]])
    batch = bagged.reproduce_batch(starts, goals, [via, {k: picking_demos[1, k] for k in via}])
    np.testing.assert_allclose(batch[0], bagged.reproduce(start, goal, via), atol=1e-10, rtol=0)


def test_bad_input_is_rejected(picking_demos, bagged):
    with pytest.raises(mccb.InvalidInputError, match="at least 3 demonstrations"):
        BaggedMCCB().fit(picking_demos[:2])
    with pytest.raises(mccb.NotFittedError, match="fit"):
        BaggedMCCB().reproduce(np.zeros(3), np.ones(3))
    with pytest.raises(mccb.InvalidInputError):
        bagged.reproduce(np.zeros(2), np.ones(3))
