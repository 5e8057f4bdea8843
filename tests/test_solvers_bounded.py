"""The bounded reproduction solver against independent solvers, and the batched API.

BoundedSolver (a banded interior-point method) is compared with cvxpy's SCS and
Clarabel, and its optimality is checked independently from the KKT conditions
with multipliers found by scipy's bounded least squares.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import lsq_linear

import mccb
from mccb.constraints import Bounds
from mccb.exceptions import InfeasibleProblemError
from mccb.solvers import BoundedSolver, ConvexSolver

from conftest import EMBEDDED_PICKING


def _model(T):
    raw = mccb.datasets.load_rail(EMBEDDED_PICKING)  # the package's picking demonstrations: realistic 3-D input
    D = mccb.preprocess(raw, n_nodes=T)
    via_nodes = [round(31 * (T - 1) / 99), round(64 * (T - 1) / 99)]
    model = mccb.MCCB(weights="uniform").fit(D, via_nodes=via_nodes)
    start, goal, via = D[0, 0], D[0, -1], {k: D[0, k] for k in via_nodes}
    free = model.reproduce(start, goal, via)
    lower = np.full((T, 3), -np.inf)
    a, b = int(0.4 * T), int(0.56 * T)
    lower[a:b, 2] = free[a:b, 2] + 0.01  # lift the path between the picks by 1 cm
    step = float(np.max(np.linalg.norm(np.diff(free, axis=0), axis=1))) * 0.8
    return model, model.constraints(start, goal, via), lower, step


@pytest.fixture(scope="module")
def long_problem():
    return _model(3000)


def _reduced_cvxpy(solver: BoundedSolver, points, bounds):
    """The same problem for cvxpy, written independently: fixed entries eliminated, quad_form."""
    T, n = solver.n_nodes, solver.n_dims
    N = T * n
    fixed = np.zeros(N, dtype=bool)
    fixed[(points.nodes[:, None] * n + np.arange(n)).ravel()] = True
    xf = np.zeros(N)
    xf[fixed] = points.values.ravel()
    P = sp.identity(N, format="csc")[:, np.flatnonzero(~fixed)]
    H = sum(w * c.H for w, c in zip(model_weights(solver), solver.costs))
    g = sum(w * c.g for w, c in zip(model_weights(solver), solver.costs))
    scale = 1.0 / np.mean(H.diagonal())
    z = cp.Variable(P.shape[1])
    x = P @ z + xf
    Hs = (scale * H).tocsc()
    objective = cp.quad_form(z, (P.T @ Hs @ P).tocsc(), assume_PSD=True) + 2 * (P.T @ (Hs @ xf - scale * g)) @ z
    lo = bounds.lower.ravel()
    idx = np.flatnonzero(np.isfinite(lo))
    cons = [x[idx] >= lo[idx]]
    if bounds.max_step is not None:
        X = cp.reshape(x, (T, n), order="C")
        cons.append(cp.norm(X[1:] - X[:-1], 2, axis=1) <= bounds.max_step)
    return cp.Problem(cp.Minimize(objective), cons), lambda: (P @ z.value + xf).reshape(T, n)


def model_weights(solver):
    return solver.weights


def _objective(solver, X):
    return sum(w * c.value(X) for w, c in zip(solver.weights, solver.costs))


def test_box_bounds_at_3000_nodes_agree_with_scs(long_problem):
    model, points, lower, _ = long_problem
    bounds = Bounds.from_user(lower, None, None, 3000, 3)
    ours = BoundedSolver(model.encoding_.costs, model.weights_)
    X = ours.solve(points, bounds)
    report = ours.last_report
    problem, value = _reduced_cvxpy(ours, points, bounds)
    problem.solve(solver="SCS", eps_abs=1e-10, eps_rel=1e-10, max_iters=200000)
    assert problem.status == "optimal"
    Y = value()
    J_ours, J_scs = _objective(ours, X), _objective(ours, Y)
    assert J_ours == pytest.approx(report.objective, rel=1e-10)
    assert J_ours == pytest.approx(J_scs, rel=1e-6)
    # SCS's point is (nearly) feasible, so it cannot beat the certified lower bound
    assert J_scs >= report.lower_bound * (1 - 1e-9)
    assert np.max(np.abs(X - Y)) < 1e-4
    assert np.all(X[:, 2] >= lower[:, 2] - 1e-9)
    np.testing.assert_allclose(X[points.nodes], points.values, atol=1e-12)


def test_step_bound_at_3000_nodes_meets_the_kkt_conditions(long_problem):
    # The multipliers come from scipy (bounded least squares on the active
    # constraints), not from the interior-point method's own duals.
    model, points, lower, step = long_problem
    bounds = Bounds.from_user(lower, None, step, 3000, 3)
    solver = BoundedSolver(model.encoding_.costs, model.weights_)
    X = solver.solve(points, bounds)
    T, n = X.shape
    d = np.diff(X, axis=0)
    lengths = np.linalg.norm(d, axis=1)
    assert np.all(lengths <= step + 1e-9) and np.all(X[:, 2] >= lower[:, 2] - 1e-9)
    x = X.ravel()
    H = sum(w * c.H for w, c in zip(solver.weights, solver.costs))
    g = sum(w * c.g for w, c in zip(solver.weights, solver.costs))
    grad = 2 * (H @ x - g)
    free = np.ones(T * n, dtype=bool)
    free[(points.nodes[:, None] * n + np.arange(n)).ravel()] = False
    cols = []
    box = np.flatnonzero(np.isfinite(lower.ravel()) & (x - lower.ravel() < 1e-7))
    for k in box:  # gradient of l_k - x_k <= 0
        cols.append(sp.csc_matrix(([-1.0], ([k], [0])), shape=(T * n, 1)))
    for t in np.flatnonzero(lengths > step - 1e-7):  # gradient of |x_t+1 - x_t| - s <= 0
        u = d[t] / lengths[t]
        rows = np.r_[t * n + np.arange(n), (t + 1) * n + np.arange(n)]
        cols.append(sp.csc_matrix((np.r_[-u, u], (rows, np.zeros(2 * n, int))), shape=(T * n, 1)))
    assert len(box) > 10 and len(cols) > len(box) + 10  # both kinds are active
    J = sp.hstack(cols).tocsr()[free]
    res = lsq_linear(J, -grad[free], bounds=(0, np.inf), lsmr_tol="auto", tol=1e-14, max_iter=5000)
    residual = np.max(np.abs(J @ res.x + grad[free]))
    assert residual < 1e-6 * np.max(np.abs(grad[free]))  # stationarity with lambda >= 0


@pytest.mark.parametrize("side", ["lower", "upper", "both"])
def test_small_problem_agrees_with_clarabel(side):
    model, points, lower, step = _model(100)
    free = model.reproduce(points.values[0], points.values[-1], dict(zip(points.nodes[1:-1], points.values[1:-1])))
    upper = np.full((100, 3), np.inf)
    upper[10:30, 1] = free[10:30, 1] - 0.005  # push a stretch of the y-axis down by 5 mm
    lo, hi = {"lower": (lower, None), "upper": (None, upper), "both": (lower, upper)}[side]
    bounds = Bounds.from_user(lo, hi, step, 100, 3)
    ours = BoundedSolver(model.encoding_.costs, model.weights_)
    X = ours.solve(points, bounds)
    # At ConvexSolver's 1e-12 gap tolerances Clarabel is at its rounding floor here: it answers
    # 'optimal_inaccurate' for some encodings that differ by 1e-13. A larger static regularisation of
    # its KKT systems (1e-7 for 1e-8) lets it finish: its objective is then within 3e-12 of ours.
    reference = ConvexSolver(model.encoding_.costs, model.weights_,
                             solver_options={"static_regularization_constant": 1e-7})
    Y = reference.solve(points, bounds)
    assert _objective(ours, X) <= _objective(ours, Y) * (1 + 1e-9)
    assert _objective(ours, X) == pytest.approx(_objective(ours, Y), rel=1e-7)
    assert np.max(np.abs(X - Y)) < 1e-5
    if hi is not None:
        assert np.all(X[10:30, 1] <= upper[10:30, 1] + 1e-9)
        assert np.max(X[10:30, 1] - upper[10:30, 1]) > -1e-6  # the bound is active
    # same inputs, fresh solver: identical output
    np.testing.assert_array_equal(X, BoundedSolver(model.encoding_.costs, model.weights_).solve(points, bounds))


def test_bounded_reproductions_at_10000_nodes_are_certified_to_their_reported_floor(rail_dir):
    # RAIL pushing at 10,000 nodes: the Hessian's condition number leaves the certified gap at 1e-9
    # to 4e-8; before the gradient's rounding floor was counted, demonstration 2's problem ended in
    # SolverError after 100 iterations (and the cvxpy fallback answered optimal_inaccurate)
    T = 10_000
    D = mccb.preprocess(mccb.datasets.load_rail(rail_dir / "subject_5_pushing.mat"), n_nodes=T)
    model = mccb.MCCB(weights="paper").fit(D)
    j = 2
    free = model.reproduce(D[j, 0], D[j, -1])
    lower = np.full((T, 3), -np.inf)
    a, b = int(0.4 * T), int(0.56 * T)
    lower[a:b, 2] = free[a:b, 2] + 0.01
    step = float(np.max(np.linalg.norm(np.diff(free, axis=0), axis=1))) * 0.8
    X = model.reproduce(D[j, 0], D[j, -1], lower=lower, max_step=step)
    report = model.last_solve_report
    assert report is not None  # BoundedSolver's answer, not the fallback's
    assert report.relative_gap <= 1e-9 + report.rounding_floor and report.rounding_floor < 1e-6
    assert np.all(X[a:b, 2] >= lower[a:b, 2] - 1e-9)
    assert np.max(np.linalg.norm(np.diff(X, axis=0), axis=1)) <= step + 1e-9


def test_the_gaps_rounding_floor_is_negligible_at_the_papers_100_nodes(picking_model, picking_demos):
    D = picking_demos
    free = picking_model.reproduce(D[0, 0], D[0, -1], {31: D[0, 31], 64: D[0, 64]})
    lower = np.full(free.shape, -np.inf)
    lower[40:56, 2] = free[40:56, 2] + 0.01
    picking_model.reproduce(D[0, 0], D[0, -1], {31: D[0, 31], 64: D[0, 64]}, lower=lower)
    assert picking_model.last_solve_report.rounding_floor < 1e-15


def test_unreachable_bound_raises_and_names_it(picking_model, picking_demos):
    start, goal = picking_demos[0, 0], picking_demos[0, -1]
    free = picking_model.reproduce(start, goal)
    length = float(np.sum(np.linalg.norm(np.diff(free, axis=0), axis=1)))
    lower = np.full((100, 3), -np.inf)
    lower[50, 2] = max(start[2], goal[2]) + length  # higher than the step budget can climb and return
    step = 1.2 * length / 99
    with pytest.raises(InfeasibleProblemError, match="node 50, axis 2|max_step"):
        picking_model.reproduce(start, goal, lower=lower, max_step=step)


def test_equal_bounds_pin_an_entry(picking_model, picking_demos):
    start, goal = picking_demos[0, 0], picking_demos[0, -1]
    lower = np.full((100, 3), -np.inf)
    upper = np.full((100, 3), np.inf)
    lower[40, 0] = upper[40, 0] = 0.05 + picking_model.reproduce(start, goal)[40, 0]
    X = picking_model.reproduce(start, goal, lower=lower, upper=upper)
    assert X[40, 0] == lower[40, 0]
    assert picking_model.last_solve_report.relative_gap <= 1e-9


def test_batch_equals_a_loop_of_single_reproductions(picking_model, picking_demos):
    rng = np.random.default_rng(0)
    B = 200
    pick = lambda k: picking_demos[rng.integers(0, 6, B), k] + 0.01 * rng.normal(size=(B, 3))
    starts, goals, via = pick(0), pick(99), {31: pick(31), 64: pick(64)}
    X = picking_model.reproduce_batch(starts, goals, via)
    assert X.shape == (B, 100, 3)
    loop = np.stack([picking_model.reproduce(starts[b], goals[b], {k: v[b] for k, v in via.items()}) for b in range(B)])
    np.testing.assert_allclose(X, loop, rtol=0, atol=1e-12)
    # the list-of-mappings form and a small batch give the same trajectories
    rows = [{k: v[b] for k, v in via.items()} for b in range(5)]
    np.testing.assert_allclose(picking_model.reproduce_batch(starts[:5], goals[:5], rows), loop[:5], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(X, picking_model.reproduce_batch(starts, goals, via))


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(starts=np.zeros((3, 2)), goals=np.zeros((3, 3))), "starts"),
        (dict(starts=np.zeros((3, 3)), goals=np.zeros((2, 3))), "goals"),
        (dict(starts=np.zeros((2, 3)), goals=np.zeros((2, 3)), via=[{5: [0, 0, 0]}, {6: [0, 0, 0]}]), "same nodes"),
        (dict(starts=np.zeros((2, 3)), goals=np.zeros((2, 3)), via={120: np.zeros((2, 3))}), "outside"),
        (dict(starts=np.full((2, 3), np.nan), goals=np.zeros((2, 3))), "finite"),
        (dict(starts=np.zeros((2, 3)), goals=np.zeros((2, 3)), via={0: np.ones((2, 3))}), "two different points"),
    ],
)
def test_batch_rejects_bad_input(picking_model, kwargs, match):
    with pytest.raises(ValueError, match=match):
        picking_model.reproduce_batch(**kwargs)
