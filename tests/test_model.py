"""MCCB end to end: constraints, solvers against an independent implementation, balancing."""

from __future__ import annotations

import numpy as np
import pytest

import mccb
from mccb.balancing import simplex_grid


def _own_constraints(D, j, via_nodes):
    return D[j, 0], D[j, -1], {v: D[j, v] for v in via_nodes}


def _dense_reference_solution(model, weights, start, goal, via):
    """Eqs. (12)-(16) written out densely from the printed matrices, solved by the full KKT system."""
    T, n = model.n_nodes_, model.n_dims_
    L = np.eye(T)
    for t in range(1, T - 1):
        L[t, t - 1] = L[t, t + 1] = -0.5
    L[0, 1] = -1.0
    L[-1, -2] = -1.0
    G = (np.eye(T, k=1) - np.eye(T))[:-1]  # eq. 3 without the last (position) row
    ops = [np.eye(T), G, L]
    H = np.zeros((T * n, T * n))
    g = np.zeros(T * n)
    for w, A, cost in zip(weights, ops, model.encoding_.costs):
        big = np.kron(A, np.eye(n))
        W = np.zeros((A.shape[0] * n,) * 2)
        for r in range(A.shape[0]):
            W[r * n : (r + 1) * n, r * n : (r + 1) * n] = np.linalg.inv(cost.covariance[r])
        H += w * big.T @ W @ big
        g += w * big.T @ W @ cost.mean.reshape(-1)
    nodes = [0, T - 1, *via]
    values = [start, goal, *via.values()]
    P = np.zeros((len(nodes) * n, T * n))
    for i, node in enumerate(nodes):
        P[i * n : (i + 1) * n, node * n : (node + 1) * n] = np.eye(n)
    K = np.block([[2 * H, P.T], [P, np.zeros((P.shape[0],) * 2)]])
    rhs = np.concatenate([2 * g, np.concatenate(values)])
    return np.linalg.solve(K, rhs)[: T * n].reshape(T, n)


def test_start_goal_and_via_points_are_met_exactly(picking_model):
    rng = np.random.default_rng(0)
    start = picking_model.mean_[0] + rng.normal(0, 0.05, 3)
    goal = picking_model.mean_[-1] + rng.normal(0, 0.05, 3)
    via = {31: picking_model.mean_[31] + [0.05, -0.03, 0.0], 64: picking_model.mean_[64] + [0.0, 0.04, 0.02]}
    X = picking_model.reproduce(start, goal, via=via)
    assert X.shape == (100, 3)
    np.testing.assert_allclose(X[0], start, atol=1e-12, rtol=0)
    np.testing.assert_allclose(X[-1], goal, atol=1e-12, rtol=0)
    for node, p in via.items():
        np.testing.assert_allclose(X[node], p, atol=1e-12, rtol=0)


@pytest.mark.parametrize("preset", ["cartesian", "tangent", "laplacian", "uniform", "paper"])
def test_banded_solver_agrees_with_a_dense_kkt_solve(picking_model, picking_demos, preset):
    model = picking_model.with_weights(preset)
    start, goal, via = _own_constraints(picking_demos, 2, [31, 64])
    X = model.reproduce(start, goal, via=via)
    expected = _dense_reference_solution(model, model.weights_, start, goal, via)
    np.testing.assert_allclose(X, expected, atol=1e-9, rtol=0)


def test_cvxpy_path_agrees_with_kkt_on_equality_only_problems(picking_model, picking_demos):
    start, goal, via = _own_constraints(picking_demos, 4, [31, 64])
    exact = picking_model.reproduce(start, goal, via=via)
    unbounded = np.full(3, -np.inf)
    convex = picking_model.reproduce(start, goal, via=via, lower=unbounded)
    assert np.max(np.abs(convex - exact)) < 1e-6


def test_inequality_constraints_hold_and_the_problem_is_compiled_once(picking_model, picking_demos):
    model = picking_model.with_weights("paper")
    start, goal, via = _own_constraints(picking_demos, 0, [31, 64])
    free = model.reproduce(start, goal, via=via)
    lower = np.full((100, 3), -np.inf)
    lower[40:56, 2] = free[40:56, 2] + 0.01  # lift the path between the two picks by 1 cm
    step = float(np.max(np.linalg.norm(np.diff(free, axis=0), axis=1))) * 0.8
    for shift in (0.0, 0.01, -0.01):
        s = start + [shift, 0, 0]
        X = model.reproduce(s, goal, via=via, lower=lower, max_step=step)
        assert np.all(X[40:56, 2] >= lower[40:56, 2] - 1e-7)
        assert np.max(np.linalg.norm(np.diff(X, axis=0), axis=1)) <= step + 1e-7
        np.testing.assert_allclose(X[0], s, atol=1e-7)
        np.testing.assert_allclose(X[31], via[31], atol=1e-7)
    solver = next(iter(model._convex.values()))
    assert solver.n_compiled == 1


def test_axis_bounds_keep_the_whole_path_above_a_plane(synthetic_demos):
    model = mccb.MCCB(weights="paper", alpha_resolution=5).fit(synthetic_demos)
    start, goal = synthetic_demos[0, 0], synthetic_demos[0, -1]
    free = model.reproduce(start, goal)
    z_table = min(start[2], goal[2])
    assert np.min(free[:, 2]) < z_table - 0.1  # the demonstrations dip below it: the bound is active
    X = model.reproduce(start, goal, lower=[-np.inf, -np.inf, z_table])
    assert np.min(X[:, 2]) >= z_table - 1e-7
    np.testing.assert_allclose(X[[0, -1]], [start, goal], atol=1e-7)


def test_infeasible_bounds_name_the_point(picking_model, picking_demos):
    start, goal, via = _own_constraints(picking_demos, 0, [31, 64])
    with pytest.raises(mccb.InfeasibleProblemError, match="node 0"):
        picking_model.reproduce(start, goal, via=via, lower=[-np.inf, -np.inf, start[2] + 0.1])
    with pytest.raises(mccb.InfeasibleProblemError, match="max_step"):
        picking_model.reproduce(start, goal, via=via, max_step=1e-4)


def test_beta_is_eq18_from_the_demonstrations_own_costs(picking_model, picking_demos):
    J = np.array([[picking_model.cost(X)[i] for X in picking_demos] for i in range(3)])
    expected = J.sum(axis=1) / J.sum()
    np.testing.assert_allclose(picking_model.beta_, expected, rtol=1e-12)
    assert picking_model.beta_.sum() == pytest.approx(1.0)


def test_mahalanobis_cost_matches_its_definition(picking_model, picking_demos):
    X = picking_demos[1]
    cost = picking_model.encoding_.costs[2]  # Laplacian, eq. 16
    delta = mccb.LAPLACIAN.transform(X) - cost.mean
    expected = sum(d @ np.linalg.solve(S, d) for d, S in zip(delta, cost.covariance))
    assert picking_model.cost(X)[2] == pytest.approx(expected, rel=1e-10)


def _training_sse(model, D, via_nodes):
    return sum(np.sum((model.reproduce(*_own_constraints(D, j, via_nodes)) - D[j]) ** 2) for j in range(len(D)))


def test_auto_alpha_is_on_the_simplex_and_beats_the_grid_and_every_preset(picking_model, picking_demos):
    # "beats the grid and every preset" holds by construction of the search (it minimises this
    # SSE over a grid containing them); kept as plumbing: it checks that with_weights and
    # reproduce -- the path evaluate uses -- give the SSE the search recorded.
    a = picking_model.alpha_
    assert np.all(a >= 0) and a.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(picking_model.weights_, a / picking_model.beta_)
    best = _training_sse(picking_model, picking_demos, [31, 64])
    assert best == pytest.approx(picking_model.alpha_search_.error, rel=1e-9)
    assert best <= picking_model.alpha_search_.grid_error
    for grid_alpha in simplex_grid(3, 10)[::7]:
        other = picking_model.with_weights(grid_alpha / picking_model.beta_)
        assert best <= _training_sse(other, picking_demos, [31, 64]) + 1e-12
    for preset in ("cartesian", "tangent", "laplacian", "uniform"):
        assert best <= _training_sse(picking_model.with_weights(preset), picking_demos, [31, 64]) + 1e-12


def test_presets_give_the_papers_weights(picking_model):
    expected = {"cartesian": [1, 0, 0], "tangent": [0, 1, 0], "laplacian": [0, 0, 1], "uniform": [1 / 3] * 3}
    for preset, w in expected.items():
        np.testing.assert_allclose(picking_model.with_weights(preset).weights_, w)
    np.testing.assert_allclose(picking_model.with_weights([2.0, 0.0, 1.0]).weights_, [2.0, 0.0, 1.0])


def test_fit_is_deterministic(picking_demos):
    a = mccb.MCCB(random_state=0).fit(picking_demos, via_nodes=[31, 64])
    b = mccb.MCCB(random_state=0).fit(picking_demos, via_nodes=[31, 64])
    np.testing.assert_array_equal(a.alpha_, b.alpha_)
    np.testing.assert_array_equal(a.weights_, b.weights_)
    args = _own_constraints(picking_demos, 3, [31, 64])
    np.testing.assert_array_equal(a.reproduce(*args), b.reproduce(*args))


def test_lasa_shape_in_two_dimensions():
    D = mccb.preprocess(mccb.datasets.load_lasa("GShape"), n_nodes=100)
    model = mccb.MCCB().fit(D)
    X = model.reproduce(D[0, 0], D[0, -1])
    assert X.shape == (100, 2)
    assert np.sum((X - D[0]) ** 2) < np.sum((np.linspace(D[0, 0], D[0, -1], 100) - D[0]) ** 2) / 10


def test_a_further_coordinate_plugs_in_without_touching_the_solver(synthetic_demos):
    import scipy.sparse as sp

    def third_difference(T):
        return sp.diags([-1.0, 3.0, -3.0, 1.0], [0, 1, 2, 3], shape=(T - 3, T), format="csr")

    jerk = mccb.LinearCoordinate("jerk", third_difference, min_nodes=4)
    coords = [mccb.CARTESIAN, mccb.TANGENT, mccb.LAPLACIAN, jerk]
    model = mccb.MCCB(coordinates=coords, alpha_resolution=6).fit(synthetic_demos)
    assert model.alpha_.shape == (4,)
    X = model.reproduce(synthetic_demos[0, 0], synthetic_demos[0, -1])
    np.testing.assert_allclose(X[[0, -1]], synthetic_demos[0, [0, -1]], atol=1e-12)


def test_save_and_load_round_trip(picking_model, picking_demos, tmp_path):
    path = tmp_path / "skill.npz"
    picking_model.save(path)
    loaded = mccb.MCCB.load(path)
    for attr in ("alpha_", "beta_", "weights_", "via_nodes_"):
        np.testing.assert_array_equal(getattr(loaded, attr), getattr(picking_model, attr))
    args = _own_constraints(picking_demos, 5, [31, 64])
    np.testing.assert_array_equal(loaded.reproduce(*args), picking_model.reproduce(*args))
    assert loaded.n_components == loaded.n_components_ == picking_model.n_components_  # the size it was fitted at


def test_corrupt_truncated_and_foreign_files_are_rejected(picking_model, tmp_path):
    good = tmp_path / "good.npz"
    picking_model.save(good)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.arange(3))
    for path in (truncated, garbage, foreign, tmp_path / "missing.npz"):
        with pytest.raises(mccb.ModelFileError):
            mccb.MCCB.load(path)


# ------------------------------------------------------------------ bad input
def test_bad_demonstrations_are_rejected(synthetic_demos):
    D = synthetic_demos
    nan = D.copy()
    nan[1, 5, 2] = np.nan
    inf = D.copy()
    inf[0, 0, 0] = np.inf
    cases = [
        (nan, "NaN or inf"),
        (inf, "NaN or inf"),
        (D[:1], "at least two"),
        ([D[0], D[1][:50]], "preprocess"),
        ([D[0], D[1][:, :2]], "preprocess"),
        (D[:, :4], "too few"),
    ]
    for demos, match in cases:
        with pytest.raises(ValueError, match=match):
            mccb.MCCB().fit(demos)


def test_bad_parameters_are_rejected(synthetic_demos):
    D = synthetic_demos
    for weights, match in [("magic", "unknown weight preset"), ([1, -1, 0], "non-negative"),
                           ([0, 0, 0], "all zero"), ([1, 1], "one entry per coordinate")]:
        with pytest.raises(ValueError, match=match):
            mccb.MCCB(weights=weights).fit(D)
    with pytest.raises(ValueError, match="via node 60"):
        mccb.MCCB().fit(D, via_nodes=[60])


def test_bad_reproduction_inputs_are_rejected(picking_model):
    m = picking_model
    s, g = m.mean_[0], m.mean_[-1]
    cases = [
        (dict(start=[0, 0], goal=g), "start must be a point of dimension 3"),
        (dict(start=s, goal=[np.nan, 0, 0]), "goal must be finite"),
        (dict(start=s, goal=g, via={100: s}), r"outside \[0, 99\]"),
        (dict(start=s, goal=g, via={-1: s}), r"outside \[0, 99\]"),
        (dict(start=s, goal=g, via=[(10, s), (10, g)]), "two different points"),
        (dict(start=s, goal=g, via={0: g}), "two different points"),
        (dict(start=s, goal=g, via={5: [1, 2]}), "dimension 3"),
        (dict(start=s, goal=g, lower=[0, 0]), "shape"),
        (dict(start=s, goal=g, max_step=-1), "max_step"),
    ]
    for kwargs, match in cases:
        with pytest.raises(ValueError, match=match):
            m.reproduce(**kwargs)
    np.testing.assert_allclose(m.reproduce(s, g, via=[(10, s), (10, s)])[10], s)


def test_reproduce_before_fit_is_rejected():
    with pytest.raises(mccb.NotFittedError, match="fit"):
        mccb.MCCB().reproduce([0, 0], [1, 1])
    with pytest.raises(ValueError):
        mccb.MCCB().save("never-written.npz")
