"""The alpha search on long demonstrations: the reduced model and the screened search (issue 12)."""

from __future__ import annotations

import numpy as np
import pytest

import mccb
import mccb.balancing as balancing
from mccb.surrogate import ReducedSSE

from conftest import EMBEDDED_PICKING

T = 2200  # 6,600 unknowns in 3-D: above EXACT_SEARCH_UNKNOWNS
VIA = [round(31 * (T - 1) / 99), round(64 * (T - 1) / 99)]


@pytest.fixture(scope="module")
def demos():
    raw = mccb.datasets.load_rail(EMBEDDED_PICKING)  # the package's picking demonstrations: realistic 3-D input
    return mccb.preprocess(raw, n_nodes=T)


@pytest.fixture(scope="module")
def uniform(demos):
    return mccb.MCCB(weights="uniform").fit(demos, via_nodes=VIA)


def _nodes():
    return np.array([0, *VIA, T - 1])


def test_reduced_model_is_exact_at_its_snapshots_and_close_between(demos, uniform):
    solver, beta, nodes = uniform._equality, uniform.beta_, _nodes()
    values = demos[:, nodes, :]
    model = ReducedSSE(solver.costs, demos, nodes)
    snapshots = [np.array([0.2, 0.3, 0.5]), np.array([0.6, 0.2, 0.2]), np.array([0.05, 0.05, 0.9])]
    for a in snapshots:
        model.add(solver.solve(a / beta, nodes, values))
    assert model.n_basis == 3 * len(demos)
    for a in snapshots:
        exact = np.sum((solver.solve(a / beta, nodes, values) - demos) ** 2, axis=(1, 2))
        np.testing.assert_allclose(model.errors(a / beta), exact, rtol=1e-7)
    between = np.array([0.3, 0.25, 0.45])
    exact = float(np.sum((solver.solve(between / beta, nodes, values) - demos) ** 2))
    # between snapshots an approximation (the energy-norm best one in the span): close, not exact
    assert 0.5 * exact <= model.error(between / beta) <= 1.5 * exact
    assert model.error(between / beta) != pytest.approx(exact, rel=1e-9)


def test_screened_search_is_an_exact_local_minimum_as_good_as_the_exhaustive_one(demos, uniform, monkeypatch):
    solver, beta, nodes = uniform._equality, uniform.beta_, _nodes()
    screened = balancing.search_alpha(solver, beta, demos, nodes)
    assert screened.method == "surrogate"
    monkeypatch.setattr(balancing, "EXACT_SEARCH_UNKNOWNS", 10**9)
    exhaustive = balancing.search_alpha(solver, beta, demos, nodes)
    assert exhaustive.method == "exact"
    assert screened.n_evaluations < exhaustive.n_evaluations / 3
    assert screened.error <= exhaustive.error * (1 + 1e-3)
    assert screened.error <= screened.grid_error
    # an exact local minimum at the search's resolution: no edge step of the tolerance improves it
    values = demos[:, nodes, :]

    def sse(a):
        return float(np.sum((solver.solve(a / beta, nodes, values) - demos) ** 2))

    assert sse(screened.alpha) == pytest.approx(screened.error, rel=1e-12)
    for i in range(3):
        for k in range(3):
            if i != k:
                step = screened.alpha + 1e-4 * (np.eye(3)[i] - np.eye(3)[k])
                if np.all(step >= 0):
                    assert sse(step) >= screened.error * (1 - 1e-12)


def test_screened_fit_is_deterministic(demos):
    a = mccb.MCCB(weights="paper", random_state=0).fit(demos, via_nodes=VIA)
    b = mccb.MCCB(weights="paper", random_state=0).fit(demos, via_nodes=VIA)
    assert a.alpha_search_.method == "surrogate"
    np.testing.assert_array_equal(a.alpha_, b.alpha_)
    np.testing.assert_array_equal(a.reproduce(demos[1, 0], demos[1, -1]), b.reproduce(demos[1, 0], demos[1, -1]))


def test_max_em_samples_is_validated_and_leaves_short_demonstrations_alone(demos):
    short = demos[:, :: T // 100][:, :100]  # 6 x 100 = 600 samples, under the cap
    capped = mccb.MCCB(weights="uniform").fit(short)
    full = mccb.MCCB(weights="uniform", max_em_samples=None).fit(short)
    np.testing.assert_array_equal(capped.mean_, full.mean_)
    with pytest.raises(ValueError, match="max_em_samples"):
        mccb.MCCB(max_em_samples=0).fit(short)


def test_long_path_pattern_search_strides_along_a_walk_and_still_ends_at_a_local_minimum():
    # a flat valley far from the start, as on RAIL pressing at 10,000 nodes (a walk of 0.2 in alpha)
    target = np.array([0.002, 0.215, 0.783])
    valley = np.array([0.0, 1.0, -1.0]) / np.sqrt(2)  # trading the tangent for the Laplacian
    counts = {"fixed": 0, "strided": 0}

    def f_of(name):
        def f(a):
            counts[name] += 1
            r = a - target
            return float(1e4 * (r @ r - (r @ valley) ** 2) + (r @ valley) ** 2)
        return f

    start = np.array([0.003, 0.45, 0.547])
    fixed = balancing._pattern_search(f_of("fixed"), start, f_of("fixed")(start), 8e-4, 1e-4)
    strided = balancing._pattern_search(f_of("strided"), start, f_of("strided")(start), 8e-4, 1e-4,
                                        balancing.MAX_STEP)
    assert counts["strided"] < counts["fixed"] / 5
    assert strided[1] <= fixed[1] * (1 + 1e-6) + 1e-12
    np.testing.assert_allclose(strided[0], target, atol=2e-4)
    assert strided[0].sum() == pytest.approx(1.0) and np.all(strided[0] >= 0)
    f = f_of("strided")
    for i in range(3):  # no edge step of the tolerance improves the end point
        for k in range(3):
            if i != k:
                y = strided[0] + 1e-4 * (np.eye(3)[i] - np.eye(3)[k])
                if np.all(y >= 0):
                    assert f(y) >= strided[1] - 1e-15


def test_sensitivities_of_the_reproductions_match_finite_differences(picking_model, picking_demos):
    solver, beta = picking_model._equality, picking_model.beta_
    nodes = np.array([0, 31, 64, 99])
    values = picking_demos[:, nodes, :]
    alpha = np.array([0.2, 0.3, 0.5])
    X = solver.solve(alpha / beta, nodes, values)
    S = balancing.sensitivities(solver, alpha, beta, nodes, X)
    h = 1e-4  # central differences: truncation O(h^2), the solves' rounding over h
    for i in range(3):
        e = np.eye(3)[i] * h
        fd = (solver.solve((alpha + e) / beta, nodes, values) - solver.solve((alpha - e) / beta, nodes, values)) / (2 * h)
        np.testing.assert_allclose(S[:, i, :].T.reshape(fd.shape), fd, rtol=1e-4, atol=1e-6 * np.max(np.abs(fd)))
    fixed = (nodes[:, None] * 3 + np.arange(3)).ravel()
    assert np.all(S[fixed] == 0.0)  # the constrained points do not move


@pytest.mark.parametrize("seed", range(6))
def test_the_simplex_step_is_the_qps_minimiser(seed):
    import cvxpy as cp

    rng = np.random.default_rng(seed)
    alpha = rng.dirichlet(np.ones(3)) if seed % 2 else np.array([0.0, 0.02, 0.98])
    A = rng.normal(size=(3, 3))
    G = A @ A.T + 1e-3 * np.eye(3)
    b = rng.normal(size=3) * (10.0 if seed > 2 else 0.1)  # large gradients push the step onto faces
    D = balancing._simplex_qp(alpha, b, G)
    d = cp.Variable(3)
    problem = cp.Problem(cp.Minimize(2 * b @ d + cp.quad_form(d, G)), [cp.sum(d) == 0, alpha + d >= 0])
    problem.solve(solver=cp.CLARABEL)
    ours = 2 * b @ D + D @ G @ D
    assert ours <= problem.value + 1e-9 * max(1.0, abs(problem.value))
    assert abs(D.sum()) < 1e-12 and np.all(alpha + D >= -1e-12)


@pytest.mark.parametrize("start", [[1 / 3, 1 / 3, 1 / 3], [0.6, 0.2, 0.2], [0.05, 0.9, 0.05]])
def test_gauss_newton_reaches_the_exact_searchs_minimum_in_a_few_solves(picking_model, picking_demos, start):
    # on the paper's 100 nodes, where the exhaustive exact search is the reference (287 solves); a
    # fixed-step compass search from these starts needs 1,385 to 2,574
    solver, beta, nodes = picking_model._equality, picking_model.beta_, np.array([0, 31, 64, 99])
    reference = balancing.search_alpha(solver, beta, picking_demos, nodes)
    assert reference.method == "exact"
    error = balancing._ExactError(solver, beta, picking_demos, nodes)
    start = np.array(start)
    alpha, value = balancing._gauss_newton(error, start, error(start), 1e-4)
    assert value <= reference.error * (1 + 1e-9)
    np.testing.assert_allclose(alpha, reference.alpha, atol=1e-3)
    assert alpha.sum() == pytest.approx(1.0) and np.all(alpha >= 0)
    assert error.n_solved <= 60
