"""The equality solver's batch over weights (the alpha search's grid) against one solve per weight."""

from __future__ import annotations

import numpy as np
import pytest

from mccb.balancing import simplex_grid
from mccb.exceptions import InfeasibleProblemError
from mccb.solvers import EqualitySolver


def test_solve_many_equals_one_solve_per_weight_row(picking_model, picking_demos):
    solver = EqualitySolver(picking_model.encoding_.costs)
    nodes = np.array([0, 31, 64, 99])
    W = simplex_grid(3, 6) / picking_model.beta_
    X, ok = solver.solve_many(W, nodes, picking_demos[:, nodes])
    assert ok.all() and X.shape == (len(W), *picking_demos.shape)
    for w, Xw in zip(W, X):
        np.testing.assert_allclose(Xw, solver.solve(w, nodes, picking_demos[:, nodes]), rtol=0, atol=1e-10)
        np.testing.assert_allclose(Xw[:, nodes], picking_demos[:, nodes], rtol=0, atol=1e-12)


def test_solve_many_flags_weights_without_a_unique_minimiser(picking_model, picking_demos):
    solver = EqualitySolver(picking_model.encoding_.costs)
    nodes = np.array([0, 99])
    X, ok = solver.solve_many(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), nodes, picking_demos[:, nodes])
    assert ok.tolist() == [True, False]
    assert np.isfinite(X[0]).all() and np.isnan(X[1]).all()
    with pytest.raises(InfeasibleProblemError):  # as one solve does
        solver.solve(np.zeros(3), nodes, picking_demos[:, nodes])


def test_a_solver_that_caches_nothing_solves_the_same(picking_model, picking_demos):
    nodes = np.array([0, 31, 64, 99])
    w = picking_model.weights_
    cold = EqualitySolver(picking_model.encoding_.costs, cache_size=0)
    X = cold.solve(w, nodes, picking_demos[:, nodes])
    np.testing.assert_array_equal(X, EqualitySolver(picking_model.encoding_.costs).solve(w, nodes,
                                                                                          picking_demos[:, nodes]))
    Xs, ok = cold.solve_many(w[None], nodes, picking_demos[:, nodes])
    assert ok.all() and np.allclose(Xs[0], X, rtol=0, atol=1e-10)
