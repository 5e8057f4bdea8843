"""The balancing objectives (issue 11): the paper's kept by name, the default held out and honest."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import mccb
from mccb.balancing import BALANCES, DEFAULT_BALANCE, BalanceProblem
from mccb.exceptions import InvalidInputError
from mccb.model import _balancing_nodes

PROJECT_ROOT = Path(__file__).resolve().parents[1]

# Recorded from the unchanged code (commit 665c3ca, weights="auto" then meant the
# paper's balance) on RAIL picking, preprocessed to 100 nodes, via nodes 31 and 64.
PAPER_ALPHA_PICKING = [0.15273437499999998, 0.10156250000000001, 0.7457031249999999]


def _study():
    spec = importlib.util.spec_from_file_location("balance_study", PROJECT_ROOT / "scripts" / "balance_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_paper_balance_by_name_reproduces_the_recorded_alpha_exactly(rail_picking_demos):
    model = mccb.MCCB(weights="paper", random_state=0).fit(rail_picking_demos, via_nodes=[31, 64])
    assert model.alpha_.tolist() == PAPER_ALPHA_PICKING
    assert model.balance_ == "paper"


def test_default_balance_is_the_named_one(picking_demos):
    a = mccb.MCCB(random_state=0).fit(picking_demos, via_nodes=[31, 64])
    assert a.balance_ == DEFAULT_BALANCE  # "mccb" (alias "auto") runs the default balance
    named = mccb.MCCB(weights=DEFAULT_BALANCE, random_state=0).fit(picking_demos, via_nodes=[31, 64])
    assert a.n_components_ == named.n_components_  # both choose K by cross-validation (mccb.components)
    np.testing.assert_array_equal(a.alpha_, named.alpha_)  # "mccb" is DEFAULT_BALANCE
    np.testing.assert_array_equal(a.weights_, named.weights_)
    np.testing.assert_array_equal(a.reproduce(picking_demos[0, 0], picking_demos[0, -1]),
                                  named.reproduce(picking_demos[0, 0], picking_demos[0, -1]))


def test_held_out_error_is_that_of_a_model_fitted_without_the_demonstration(synthetic_demos):
    """BalanceProblem's fold j against a model fitted on the others through the public API."""
    D = synthetic_demos
    model = mccb.MCCB(weights="cartesian", random_state=0).fit(D)
    nodes = _balancing_nodes(None, D.shape[1])
    problem = BalanceProblem(D, nodes, model._equality, model.beta_, model._encoder(model._coordinates()))
    alpha = np.array([0.2, 0.5, 0.3])
    errors = problem.held_out_errors(alpha)
    for j in (0, 3):
        other = mccb.MCCB(weights="cartesian", random_state=0).fit(np.delete(D, j, axis=0))
        X = other.with_weights(alpha / other.beta_).reproduce(D[j, 0], D[j, -1])
        assert errors[j] == pytest.approx(np.sum((X - D[j]) ** 2), rel=1e-9)
    # seen demonstrations are easier on average (not fold by fold: with five Gaussians here, folds
    # 0 and 3 are reproduced better by the model that did not see them; the mean is 1.16x to 2.3x
    # higher held out for 4 to 8 Gaussians and three alphas)
    assert np.mean(errors) > np.mean(problem.training_errors(alpha))


def test_cv_log_w_minimises_its_held_out_objective_over_the_grid(synthetic_demos):
    D = synthetic_demos
    model = mccb.MCCB(weights="cv-log-w", random_state=0, alpha_resolution=5).fit(D)
    nodes = _balancing_nodes(None, D.shape[1])
    problem = BalanceProblem(D, nodes, model._equality, model.beta_, model._encoder(model._coordinates()), 5)

    def objective(a):
        return np.sum(np.log(problem.held_out_errors(a, same_weights=True)))

    best = objective(model.alpha_)
    for a in mccb.balancing.simplex_grid(3, 5):
        assert best <= objective(a) + 1e-12
    assert best <= objective(problem.uniform_alpha) + 1e-12


def test_nested_loo_fold_never_sees_its_held_out_demonstration(synthetic_demos):
    """Fold k's alpha is unchanged when demonstration k is replaced by garbage; other folds' are not."""
    study = _study()
    D = synthetic_demos[:5, ::2]  # 5 demos x 30 nodes: quick
    k = 2
    garbage = D.copy()
    garbage[k] = np.random.default_rng(0).normal(0.0, 5.0, D[k].shape)
    variants = tuple(dict.fromkeys(("paper", "cv-log-w", DEFAULT_BALANCE)))
    _, clean = study.nested_loo(D, (), variants)
    _, dirty = study.nested_loo(garbage, (), variants)
    for v in variants:
        np.testing.assert_array_equal(clean[k][v], dirty[k][v])
        assert any(not np.array_equal(clean[j][v], dirty[j][v]) for j in range(len(D)) if j != k)


def test_every_balance_is_accepted_by_name_and_lands_on_the_simplex(synthetic_demos):
    D = synthetic_demos[:4, ::3]
    for name in BALANCES:
        m = mccb.MCCB(weights=name, alpha_resolution=4).fit(D)
        assert m.balance_ == name
        assert np.all(m.alpha_ >= 0) and m.alpha_.sum() == pytest.approx(1.0)
        np.testing.assert_allclose(m.weights_, m.alpha_ / m.beta_)


def test_held_out_balance_needs_three_demonstrations(synthetic_demos):
    held_out = [b for b in BALANCES if b != "paper"]
    for name in held_out:
        with pytest.raises(InvalidInputError, match="at least 3 demonstrations"):
            mccb.MCCB(weights=name).fit(synthetic_demos[:2])
    mccb.MCCB(weights="paper").fit(synthetic_demos[:2])  # the paper's balance does not


def test_with_weights_does_not_pass_one_balance_off_as_another(picking_model):
    assert picking_model.balance_ == "paper"
    with pytest.raises(InvalidInputError, match="needs the demonstrations"):
        picking_model.with_weights("cv")  # another balance than the one fitted
    with pytest.raises(InvalidInputError, match="unknown weight preset"):
        mccb.MCCB(weights="bogus").fit(np.zeros((3, 10, 2)) + np.arange(10)[None, :, None])
