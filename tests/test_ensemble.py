"""The default MCCB, the leave-one-out ensemble (mccb.ensemble): constraints met exactly by the mean
reproduction, leave-one-out members, the paper's balance kept beside it, saved and loaded, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import mccb


@pytest.fixture(scope="module")
def bagged(picking_demos):
    # the default balance, weights="mccb", at the paper protocol's K (n_components="auto" picks K: test_components.py)
    model = mccb.MCCB(n_components=5).fit(picking_demos, via_nodes=[31, 64])
    assert model.balance_ == "ensemble" and len(model.members_) == len(picking_demos)
    return model


def _new_points(model):
    mean = np.mean([m.mean_ for m in model.members_], axis=0)
    start, goal = mean[0] + [0.03, -0.02, 0.01], mean[-1] + [-0.02, 0.04, 0.0]
    return start, goal, {31: mean[31] + [0.04, 0.0, -0.02], 64: mean[64] + [0.0, -0.03, 0.02]}


def test_start_goal_and_via_points_are_met_exactly(bagged):
    start, goal, via = _new_points(bagged)
    X = bagged.reproduce(start, goal, via)
    assert X.shape == (100, 3)
    for node, p in {0: start, 99: goal, **via}.items():
        np.testing.assert_array_equal(X[node], p)  # to the last bit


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
    other = mccb.MCCB(n_components=5).fit(changed, via_nodes=[31, 64])
    start, goal, via = _new_points(bagged)
    np.testing.assert_array_equal(other.members_[2].reproduce(start, goal, via),
                                  bagged.members_[2].reproduce(start, goal, via))
    assert not np.allclose(other.members_[0].reproduce(start, goal, via),
                           bagged.members_[0].reproduce(start, goal, via), atol=1e-6)


def test_same_seed_same_reproduction_and_batch_agrees(picking_demos, bagged):
    start, goal, via = _new_points(bagged)
    again = mccb.MCCB(n_components=5, random_state=0).fit(picking_demos, via_nodes=[31, 64])
    np.testing.assert_array_equal(again.reproduce(start, goal, via), bagged.reproduce(start, goal, via))
    starts = np.stack([start, picking_demos[1, 0]])
    goals = np.stack([goal, picking_demos[1, -1]])
    batch = bagged.reproduce_batch(starts, goals, [via, {k: picking_demos[1, k] for k in via}])
    np.testing.assert_allclose(batch[0], bagged.reproduce(start, goal, via), atol=1e-10, rtol=0)


def test_the_mean_of_the_members_and_the_papers_balance_beside_it(picking_demos, bagged):
    start, goal, via = _new_points(bagged)
    members = np.mean([m.reproduce(start, goal, via) for m in bagged.members_], axis=0)
    np.testing.assert_allclose(bagged.reproduce(start, goal, via), members, atol=1e-15, rtol=0)
    paper = mccb.MCCB(weights="paper").fit(picking_demos, via_nodes=[31, 64])
    np.testing.assert_array_equal(bagged.alpha_, paper.alpha_)  # its own alpha is the paper's
    np.testing.assert_array_equal(bagged.with_weights("paper").reproduce(start, goal, via),
                                  paper.reproduce(start, goal, via))
    assert not np.allclose(paper.reproduce(start, goal, via), members, atol=1e-4)  # a different estimator


def test_saved_and_loaded_with_its_members(tmp_path, bagged):
    start, goal, via = _new_points(bagged)
    bagged.save(tmp_path / "skill.npz")
    loaded = mccb.MCCB.load(tmp_path / "skill.npz")
    assert len(loaded.members_) == len(bagged.members_)
    np.testing.assert_array_equal(loaded.reproduce(start, goal, via), bagged.reproduce(start, goal, via))
    arrays = bagged.to_arrays()
    del arrays["members/2/cartesian/mean"]
    with pytest.raises(mccb.ModelFileError, match="ensemble member 2.*cartesian/mean"):
        mccb.MCCB.from_arrays(arrays, "tampered")
    arrays = bagged.to_arrays()
    arrays["n_members"] = np.array(2)
    with pytest.raises(mccb.ModelFileError, match="n_members"):
        mccb.MCCB.from_arrays(arrays, "tampered")


def test_few_demonstrations_give_the_papers_model_and_bad_input_is_rejected(picking_demos, bagged):
    two = mccb.MCCB().fit(picking_demos[:4])  # members of three would be too weak: the paper's MCCB alone
    paper = mccb.MCCB(weights="paper").fit(picking_demos[:4])
    assert two.members_ == []
    np.testing.assert_array_equal(two.reproduce(picking_demos[0, 0], picking_demos[0, -1]),
                                  paper.reproduce(picking_demos[0, 0], picking_demos[0, -1]))
    assert len(mccb.MCCB(n_components=5).fit(picking_demos[:5]).members_) == 5
    with pytest.raises(mccb.NotFittedError, match="fit"):
        mccb.MCCB().reproduce(np.zeros(3), np.ones(3))
    with pytest.raises(mccb.InvalidInputError):
        bagged.reproduce(np.zeros(2), np.ones(3))
