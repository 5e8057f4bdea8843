"""The batched banded solves (mccb.banded, mccb.solvers.SystemBatch) against LAPACK, and the
promise the default fit rests on: a system's numbers do not depend on what it is solved with."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg.lapack import dpbtrf, dpbtrs

import mccb
from mccb.balancing import AlphaProblem, search_alpha, search_alphas, simplex_grid
from mccb.banded import BLOCK, solve_weighted
from mccb.solvers import EqualitySolver, SystemBatch


def _spd_bands(rng, S, N, width, C):
    """S models of C random banded SPD matrices (N x N, ``width - 1`` sub-diagonals), in
    solve_weighted's storage (S, N width, C): row j * width + i holds A[j + i, j]."""
    band = rng.uniform(-0.5, 0.5, size=(S, N, width, C))
    band[:, :, 0, :] = 2.0 * width + rng.uniform(0.0, 1.0, size=(S, N, C))  # diagonally dominant
    for i in range(1, width):
        band[:, N - i:, i, :] = 0.0  # past the matrix
    return band.reshape(S, N * width, C)


def _lapack(ab_rows, rhs, width, N):
    """LAPACK's dpbtrf + dpbtrs on one system in solve_weighted's storage."""
    ab = ab_rows.reshape(N, width).T.copy()
    factor, info = dpbtrf(ab, lower=1)
    assert info == 0
    x, info = dpbtrs(factor, rhs, lower=1)
    return x


@pytest.mark.parametrize("G", [1, 5, BLOCK + 3])
def test_batched_solves_equal_lapack(G):
    """The kernel runs LAPACK's dpbtf2/dpbtrs arithmetic; it agrees with scipy's to rounding (bit for
    bit where the BLAS does not fuse multiply-adds in its short vectors; 1e-12 allows for one that does,
    on these well-conditioned systems)."""
    rng = np.random.default_rng(G)
    N, width, C, B, S = 40, 5, 3, 4, 2
    bands = _spd_bands(rng, S, N, width, C)
    parts = rng.normal(size=(S, N * B, C))
    owner = rng.integers(0, S, size=G)
    weights = rng.uniform(0.1, 1.0, size=(G, C))
    fixed = np.array([0, 17, N - 1])
    values = rng.normal(size=(S, len(fixed), B))
    zero_rows = np.array([], dtype=np.intp)
    x, ok = solve_weighted(bands, parts, owner, weights, zero_rows, fixed, values, width)
    assert ok.all() and x.shape == (N * B, G)
    for g in range(G):
        s = owner[g]
        ab = bands[s] @ weights[g]
        d = ab[::width].mean()
        ab[fixed * width] = d  # the fixed entries' diagonal (their couplings are not zeroed here)
        rhs = (parts[s] @ weights[g]).reshape(N, B)
        rhs[fixed] = d * values[s]
        np.testing.assert_allclose(x[:, g].reshape(N, B), _lapack(ab, rhs, width, N), rtol=1e-12, atol=1e-14)


def test_a_systems_numbers_do_not_depend_on_its_batch(picking_demos):
    """Alone, with other models' systems, or in a block of its own model's: the same bits. (The
    executor path fits each leave-one-out model in its own process, the default fit all of them
    together; they must agree exactly.)"""
    nodes = np.array([0, 31, 64, 99])
    models = [mccb.MCCB(n_components=K, weights=[0.3, 0.3, 0.4]).fit(np.delete(picking_demos, j, axis=0), [31, 64])
              for K, j in ((4, 0), (6, 2), (8, 5))]
    subsets = [np.delete(picking_demos, j, axis=0) for j in (0, 2, 5)]
    batch = SystemBatch([m._equality for m in models], nodes, [D[:, nodes] for D in subsets], subsets)
    grid = simplex_grid(3, 6)[1:]  # 27 points
    W = grid / models[1].beta_
    owner = np.array([1] * len(W) + [0, 2, 1] * 15)  # a block of one model's, then mixed blocks
    weights = np.vstack([W, np.tile(W[:3], (15, 1))])
    together, ok = batch.solve(owner, weights)
    errors, _ = batch.squared_errors(owner, weights)
    assert ok.all()
    for g in (0, 5, len(W), len(W) + 1, len(owner) - 1):
        alone = SystemBatch([models[owner[g]]._equality], nodes, [subsets[owner[g]][:, nodes]], [subsets[owner[g]]])
        x, _ = alone.solve(np.zeros(1, dtype=np.intp), weights[g:g + 1])
        e, _ = alone.squared_errors(np.zeros(1, dtype=np.intp), weights[g:g + 1])
        np.testing.assert_array_equal(together[:, g], x[:, 0])
        assert errors[g] == e[0]
    # and the squared errors are the solutions' distance to the demonstrations
    X = together[:, :len(W)].reshape(100, 3, 5, len(W)).transpose(3, 2, 0, 1)
    np.testing.assert_allclose(errors[:len(W)], np.sum((X - subsets[1]) ** 2, axis=(1, 2, 3)), rtol=1e-12)


def test_solutions_equal_the_equality_solvers_lapack_path(picking_model, picking_demos):
    solver = EqualitySolver(picking_model.encoding_.costs)
    nodes = np.array([0, 31, 64, 99])
    W = simplex_grid(3, 4)[3:] / picking_model.beta_
    X, ok = solver.solve_many(W, nodes, picking_demos[:, nodes])
    assert ok.all()
    for w, Xw in zip(W, X):  # solve() factorises with scipy's LAPACK
        np.testing.assert_allclose(Xw, solver.solve(w, nodes, picking_demos[:, nodes]), rtol=0, atol=1e-10)


def test_searches_side_by_side_equal_each_alone(synthetic_demos):
    """search_alphas runs the pattern searches in lockstep: each lands exactly where it lands alone."""
    nodes = np.array([0, 20, 59])
    problems = []
    for K, j in ((3, 0), (4, 1), (5, 4), (4, 5)):
        D = np.delete(synthetic_demos, j, axis=0)
        model = mccb.MCCB(n_components=K, weights="uniform").fit(D, via_nodes=[20])
        problems.append(AlphaProblem(model._equality, model.beta_, D, nodes))
    together = search_alphas(problems, resolution=8)
    for p, result in zip(problems, together):
        alone = search_alpha(p.solver, p.beta, p.demos, p.nodes, resolution=8)
        np.testing.assert_array_equal(result.alpha, alone.alpha)
        assert result.error == alone.error and result.grid_error == alone.grid_error


def test_models_fitted_together_equal_each_fitted_alone(synthetic_demos):
    """MCCB.fit_together (the default fit's leave-one-out models): the same fitted models as one
    fit each, to the last bit, whatever else is fitted with them."""
    jobs = [(K, np.delete(synthetic_demos, j, axis=0)) for K, j in ((3, 0), (5, 2), (3, 4), (6, 1))]
    together = mccb.MCCB.fit_together([mccb.MCCB(n_components=K, weights="paper") for K, _ in jobs],
                                      [D for _, D in jobs], via_nodes=[20])
    for (K, D), model in zip(jobs, together):
        alone = mccb.MCCB(n_components=K, weights="paper").fit(D, via_nodes=[20])
        np.testing.assert_array_equal(model.alpha_, alone.alpha_)
        np.testing.assert_array_equal(model.beta_, alone.beta_)
        for a, b in zip(model.encoding_.costs, alone.encoding_.costs):
            np.testing.assert_array_equal(a.mean, b.mean)
            np.testing.assert_array_equal(a.covariance, b.covariance)
        start, goal = D[0, 0] + 0.01, D[0, -1] - 0.01
        np.testing.assert_array_equal(model.reproduce(start, goal), alone.reproduce(start, goal))


def test_fit_together_rejects_mismatched_inputs(synthetic_demos):
    with pytest.raises(mccb.InvalidInputError, match="2 models for 1"):
        mccb.MCCB.fit_together([mccb.MCCB(n_components=3), mccb.MCCB(n_components=3)], [synthetic_demos])
