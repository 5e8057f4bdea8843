"""Solvers for the reproduction problem, eqs. (12)-(13).

.. math:: \\min_X \\sum_c w_c J_c(X) = x^\\top H x - 2 g^\\top x + \\text{const}
          \\quad \\text{s.t.}\\quad P_x X = X^*

**Equality constraints only** (:class:`EqualitySolver`). With :math:`P_x` a row
selection (fixed nodes C, free nodes F) the KKT system

.. math:: \\begin{bmatrix} H & P^\\top \\\\ P & 0 \\end{bmatrix}
          \\begin{bmatrix} x \\\\ \\lambda \\end{bmatrix} =
          \\begin{bmatrix} g \\\\ x^* \\end{bmatrix}

reduces exactly to :math:`H_{FF}\\, x_F = g_F - H_{FC}\\, x^*`. We solve it in
the full index space: rows and columns of the fixed entries are replaced by
:math:`d\\,I` (d the mean diagonal of H, for conditioning) and their right-hand
side by :math:`d\\,x^*`. The matrix keeps the band of H (half bandwidth
:math:`2n - 1` for the tangent, :math:`3n - 1` with the Laplacian) and stays
symmetric positive definite whenever the problem has a unique solution, so a
banded Cholesky (LAPACK ``pbsv``) solves it in :math:`O(T n^3)`: linear in T.
Many right-hand sides (one per demonstration) share one factorisation. The
alpha search solves thousands of such systems for different weights
(:class:`SystemBatch`): they are assembled and solved side by side by
:mod:`mccb.banded` (LAPACK's arithmetic, compiled, the systems the vectorised
axis), since one LAPACK call per system costs more in call overhead than in
arithmetic at these bandwidths.

**With inequalities** (:class:`BoundedSolver`): a primal-dual interior-point
method whose Newton systems keep the same band, so each iteration is one
banded Cholesky, and which returns only solutions certified optimal to a
stated tolerance (a Lagrange-dual lower bound) or raises.
:class:`ConvexSolver` (cvxpy with Clarabel) is the independent reference.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dpbtrf as _pbtrf
from scipy.linalg.lapack import dpbtrs as _pbtrs

from mccb.banded import solve_weighted, sse_weighted
from mccb.constraints import Bounds, PointConstraints
from mccb.exceptions import InfeasibleProblemError, InvalidInputError, SolverError
from mccb.objective import CoordinateCost

__all__ = ["EqualitySolver", "BoundedSolver", "SolveReport", "ConvexSolver", "lower_band", "SystemBatch"]


def lower_band(H: sp.spmatrix, bandwidth: int) -> np.ndarray:
    """LAPACK lower band storage of symmetric H: ``ab[i, j] = H[j + i, j]``.

    Linear in the number of non-zeros; entries outside the band are an error
    (they would be silently dropped).
    """
    C = H.tocoo()
    off = C.row - C.col
    keep = off >= 0
    if np.any(off[keep] > bandwidth):
        raise ValueError("matrix has entries outside the declared band")
    ab = np.zeros((bandwidth + 1, H.shape[0]))
    np.add.at(ab, (off[keep], C.col[keep]), C.data[keep])
    return ab


def _for_products(M: sp.spmatrix) -> sp.spmatrix:
    """M for matrix-vector products: in diagonal storage when it is banded, else CSR.

    A product then reads only the stored diagonals, with no column indices: 25-30 % faster than
    CSR for the RAIL skills' Hessians at 1,000 and 10,000 nodes, where diagonal storage holds
    1.1-2.3 times their non-zeros. It is used only if that factor is at most 3 (a user's
    coordinate may have a wide operator).
    """
    C = M.tocoo()
    n_diagonals = len(np.unique(C.col - C.row))
    if n_diagonals * M.shape[1] <= 3 * max(C.nnz, 1):
        return sp.dia_matrix(M)
    return M.tocsr()


class EqualitySolver:
    """Exact solver of the equality-constrained problem for any weights.

    The per-coordinate Hessians are stored in band form once, so a solve for
    new weights costs one banded Cholesky: :math:`O(T n^3)`.

    Args:
        costs: The coordinate costs (all on the same T and n).
        cache_size: Most factorisations kept (keyed by weights and fixed nodes),
            so repeated reproductions of one model cost two banded
            triangular solves.
    """

    def __init__(self, costs: Sequence[CoordinateCost], cache_size: int = 8) -> None:
        self.costs = tuple(costs)
        self.cache_size = cache_size
        self._factors: OrderedDict = OrderedDict()
        self.n_nodes = self.costs[0].n_nodes
        self.n_dims = self.costs[0].n_dims
        self.bandwidth = max(c.band.shape[0] for c in self.costs) - 1
        self._bands = np.zeros((len(self.costs), self.bandwidth + 1, self.n_nodes * self.n_dims))  # (C, bw+1, nT)
        for band, c in zip(self._bands, self.costs):
            band[:c.band.shape[0]] = c.band
        N = self.n_nodes * self.n_dims
        self._g = np.stack([c.g for c in self.costs])  # (C, nT)
        # the bands as (nT (bw+1), C), row j (bw+1) + i holding H_c[j + i, j] (mccb.banded's storage)
        self._bands_t = np.ascontiguousarray(self._bands.transpose(2, 1, 0)).reshape(-1, len(self.costs))
        self._patterns: dict = {}
        self._rhs_cache: dict = {}

    def _columns(self, ab: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Non-zeros of the columns ``H[:, idx]`` of the symmetric matrix in lower band storage ``ab``
        (or of each of G matrices, ``ab`` (G, bw + 1, N)).

        Returns (rows, columns, values): ``H[rows[i], idx[columns[i]]] = values[i]``.
        """
        N, bw = ab.shape[-1], self.bandwidth
        offsets = np.arange(-bw, bw + 1)[:, None]  # row - column
        rows = idx[None, :] + offsets  # (2 bw + 1, k)
        ok = (rows >= 0) & (rows < N)
        # H[c + o, c] = ab[o, c] below the diagonal and ab[-o, c + o] above it.
        band_col = np.where(offsets >= 0, idx[None, :], rows)
        cols = np.broadcast_to(np.arange(len(idx)), rows.shape)
        vals = ab[..., np.abs(offsets).repeat(len(idx), 1)[ok], band_col[ok]]  # (nnz,), or (G, nnz) for G bands
        return rows[ok], cols[ok], vals

    def _pattern(self, nodes: np.ndarray) -> tuple:
        """Fixed entries of these nodes and the band entries that couple to them (cached)."""
        key = nodes.tobytes()
        entry = self._patterns.get(key)
        if entry is None:
            n, N, bw = self.n_dims, self.n_nodes * self.n_dims, self.bandwidth
            fixed_idx = (nodes[:, None] * n + np.arange(n)[None, :]).reshape(-1)
            fixed = np.zeros(N, dtype=bool)
            fixed[fixed_idx] = True
            i = np.arange(bw + 1)[:, None]
            cols = np.concatenate([np.broadcast_to(fixed_idx, (bw + 1, len(fixed_idx))), fixed_idx[None, :] - i],
                                  axis=None)
            offs = np.concatenate([np.broadcast_to(i, (bw + 1, len(fixed_idx)))] * 2, axis=None)
            ok = (cols >= 0) & (cols + offs < N)  # ab[i, j] couples rows j + i and j
            entry = self._patterns[key] = (fixed_idx, fixed, np.unique(offs[ok] * N + cols[ok]))
            while len(self._patterns) > 4 * self.cache_size:  # (with cache_size=0, this one goes too)
                self._patterns.pop(next(iter(self._patterns)))
        return entry

    def _systems(self, weights: np.ndarray, nodes: np.ndarray) -> tuple:
        """The reduced systems of the module doc for weights (C,), or for each row of (G, C).

        Returns the bands (bw + 1, N) (or (G, bw + 1, N)) with the fixed entries' rows and
        columns replaced by ``d I``, ``d`` (the mean diagonal, 1 if it is zero), the constant
        part of the right-hand side (zero at the fixed entries) and the columns
        ``H_{:,C}`` read off the bands before they were modified (:meth:`_columns`).
        """
        C = self._bands.shape[0]
        ab = (weights @ self._bands.reshape(C, -1)).reshape(*weights.shape[:-1], *self._bands.shape[1:])
        fixed_idx, fixed, zero_flat = self._pattern(nodes)
        columns = self._columns(ab, fixed_idx)
        d = ab[..., 0, :].mean(axis=-1)
        d = np.where(d == 0, 1.0, d)
        ab.reshape(*weights.shape[:-1], -1)[..., zero_flat] = 0.0
        ab[..., 0, fixed_idx] = d[..., None]
        rhs0 = weights @ self._g
        rhs0[..., fixed] = 0.0
        return ab, d, rhs0, columns

    def _prepare(self, weights: np.ndarray, nodes: np.ndarray) -> tuple:
        """Factorise the reduced system for these weights and fixed nodes."""
        key = (weights.tobytes(), nodes.tobytes())
        if key in self._factors:
            self._factors.move_to_end(key)
            return self._factors[key]
        ab, d, rhs0, columns = self._systems(weights, nodes)
        factor, info = _pbtrf(ab, lower=1)  # LAPACK banded Cholesky
        if info != 0:
            raise InfeasibleProblemError(
                f"the reproduction problem has no unique solution with weights {weights.tolist()} and "
                f"fixed nodes {nodes.tolist()}: give a positive weight to a coordinate that "
                "the constraints determine (the Cartesian one always is)"
            )
        entry = (factor, columns, rhs0, self._pattern(nodes)[0], float(d))
        self._factors[key] = entry
        while len(self._factors) > self.cache_size:
            self._factors.popitem(last=False)
        return entry

    def solve(self, weights: np.ndarray, nodes: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Minimiser for fixed ``nodes`` with one or many sets of ``values``.

        Args:
            weights: (C,) non-negative weights.
            nodes: (m,) fixed node indices.
            values: (m, n) or (B, m, n) fixed positions.

        Returns:
            (T, n) or (B, T, n) trajectories.

        Raises:
            InfeasibleProblemError: the weights and constraints leave the
                problem without a unique minimiser (H_FF singular).
        """
        weights = np.asarray(weights, dtype=float)
        nodes = np.asarray(nodes, dtype=np.intp)
        values = np.asarray(values, dtype=float)
        single = values.ndim == 2
        V = (values[None] if single else values).reshape(-1 if values.ndim == 3 else 1, len(nodes) * self.n_dims).T
        entry = self._prepare(weights, nodes)
        factor, columns, rhs0, fixed_idx, d = entry[:5]
        if V.shape[1] > 2 * len(fixed_idx):
            # many right-hand sides: x = x0 + Z v is affine in the fixed values; Z costs
            # len(fixed_idx) solves once, then the batch is one matrix product
            if len(entry) == 5:
                rows, cols, vals = columns
                unit = np.zeros((len(rhs0), len(fixed_idx)))
                np.subtract.at(unit, (rows, cols), vals)
                unit[fixed_idx] = 0.0
                unit[fixed_idx, np.arange(len(fixed_idx))] = d
                base = rhs0.copy()
                Z, info = _pbtrs(factor, np.column_stack([base, unit]), lower=1)
                entry = entry + (Z[:, 0].copy(), np.ascontiguousarray(Z[:, 1:]))
                self._factors[(weights.tobytes(), nodes.tobytes())] = entry
            x0, Z = entry[5], entry[6]
            X = (Z @ V).T
            X += x0
            X = X.reshape(-1, self.n_nodes, self.n_dims)
            return X[0] if single else X
        rows, cols, vals = columns
        rhs = np.repeat(rhs0[:, None], V.shape[1], axis=1)
        np.subtract.at(rhs, rows, vals[:, None] * V[cols])  # - H_{:,C} v, only near the fixed entries
        rhs[fixed_idx] = d * V  # (the columns' rows at fixed entries are overwritten here)
        x, info = _pbtrs(factor, rhs, lower=1)
        if info != 0:  # pragma: no cover - only on an invalid argument
            raise RuntimeError(f"LAPACK pbtrs failed with info={info}")
        X = x.T.reshape(-1, self.n_nodes, self.n_dims)
        return X[0] if single else X

    def solve_free(self, weights: np.ndarray, nodes: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """:math:`H_{FF}^{-1} b_F` for the weights' system with these fixed nodes (zero at the fixed entries).

        Uses the factorisation :meth:`solve` keeps for ``(weights, nodes)`` (e.g. for the
        sensitivities of a solution to the weights, :func:`mccb.balancing.search_alpha`).

        Args:
            weights: (C,) weights.
            nodes: (m,) fixed node indices.
            rhs: (T n,) or (T n, k) right-hand sides; their fixed entries are ignored.

        Raises:
            InfeasibleProblemError: as :meth:`solve`.
        """
        weights = np.asarray(weights, dtype=float)
        nodes = np.asarray(nodes, dtype=np.intp)
        factor, _, _, fixed_idx, _ = self._prepare(weights, nodes)[:5]
        b = np.array(rhs, dtype=float, order="F")
        b[fixed_idx] = 0.0  # the fixed rows of the system are d I: their solution is then zero
        y, info = _pbtrs(factor, b, lower=1, overwrite_b=1)
        if info != 0:  # pragma: no cover - only on an invalid argument
            raise RuntimeError(f"LAPACK pbtrs failed with info={info}")
        return y

    def solve_many(self, weights: np.ndarray, nodes: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solve` for many weight vectors at once (the alpha search's grid).

        The G banded systems are assembled in a few array operations (the weighted bands and
        right-hand sides are linear in the weights) and factorised and solved side by side by
        :func:`mccb.banded.cholesky_solve`: the same numbers as G calls of :meth:`solve`, up to
        rounding (bit for bit on the development machine), at about a sixth of the cost.

        Args:
            weights: (G, C) non-negative weights, one row per problem.
            nodes: (m,) fixed node indices.
            values: (B, m, n) fixed positions.

        Returns:
            ``(X, ok)``: (G, B, T, n) trajectories and (G,) whether each problem has a
            unique minimiser (``solve`` raises :class:`InfeasibleProblemError` where it is
            False; X is meaningless there).
        """
        W = np.atleast_2d(np.asarray(weights, dtype=float))
        B = np.shape(values)[0]
        flat, ok = SystemBatch([self], nodes, [values]).solve(np.zeros(len(W), dtype=np.intp), W)
        return flat.reshape(self.n_nodes, self.n_dims, B, len(W)).transpose(3, 2, 0, 1), ok

    def _fixed_band(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The fixed entries of these nodes and the rows of the (T n width, G) band storage of
        :func:`mccb.banded.cholesky_solve` that couple to them (zeroed in the reduced system)."""
        fixed_idx, fixed, _ = self._pattern(nodes)
        width, N = self.bandwidth + 1, self.n_nodes * self.n_dims
        i = np.arange(width)
        # row j * width + i holds H[j + i, j]: it couples to a fixed entry if j or j + i is one
        j = np.concatenate([np.repeat(fixed_idx, width), (fixed_idx[:, None] - i[None, :]).ravel()])
        offs = np.concatenate([np.tile(i, len(fixed_idx)), np.tile(i, len(fixed_idx))])
        keep = (j >= 0) & (j + offs < N)
        return fixed_idx, np.unique(j[keep] * width + offs[keep])

    def _fixed_rhs(self, nodes: np.ndarray, values: np.ndarray) -> np.ndarray:
        """(T n B, C): per cost, :math:`g_c - H_{c,:C} v_b` for fixed values v_b of each of the B
        problems, row ``k * B + b`` (its fixed rows are overwritten by the reduced system)."""
        key = (nodes.tobytes(), values.tobytes())
        if key not in self._rhs_cache:
            fixed_idx = self._pattern(nodes)[0]
            V = values.reshape(values.shape[0], -1).T  # (k, B)
            parts = []
            for band, c in zip(self._bands, self.costs):
                rows, cols, vals = self._columns(band, fixed_idx)
                coupling = np.zeros((len(c.g), len(fixed_idx)))
                coupling[rows, cols] = vals  # H_c[:, fixed]
                parts.append(c.g[:, None] - coupling @ V)  # (T n, B)
            self._rhs_cache[key] = np.stack(parts, axis=-1).reshape(-1, len(self.costs))
            while len(self._rhs_cache) > 2:
                self._rhs_cache.pop(next(iter(self._rhs_cache)))
        return self._rhs_cache[key]


class SystemBatch:
    """The reduced systems of eq. (12) of several models, for any weights: model s is
    ``solvers[s]`` with the B sets of fixed positions ``values[s]`` (B, m, n) at ``nodes``
    (and, for :meth:`squared_errors`, the B trajectories ``targets[s]`` (B, T, n) to compare with).

    The solvers must share T, n and the band (the models of one default fit do). :meth:`solve`
    assembles and solves any number of them at once (:func:`mccb.banded.solve_weighted`); each
    system's numbers are its own, whatever else is solved with it.
    """

    def __init__(self, solvers: Sequence[EqualitySolver], nodes: np.ndarray, values: Sequence[np.ndarray],
                 targets: Sequence[np.ndarray] | None = None) -> None:
        first = solvers[0]
        if any((s.n_nodes, s.n_dims, s.bandwidth) != (first.n_nodes, first.n_dims, first.bandwidth)
               for s in solvers):
            raise InvalidInputError("SystemBatch: the solvers must share the number of nodes, dimensions and band")
        values = [np.asarray(v, dtype=float) for v in values]
        if len({v.shape for v in values}) != 1:
            raise InvalidInputError("SystemBatch: every model needs the same number of fixed positions")
        self.nodes = np.asarray(nodes, dtype=np.intp)
        self.n_nodes, self.n_dims, self.width = first.n_nodes, first.n_dims, first.bandwidth + 1
        self.n_sets = values[0].shape[0]
        self._bands = np.stack([s._bands_t for s in solvers])  # (S, T n width, C)
        self._parts = np.stack([s._fixed_rhs(self.nodes, v) for s, v in zip(solvers, values)])  # (S, T n B, C)
        self._fixed, self._zero_rows = first._fixed_band(self.nodes)
        self._values = np.stack([v.reshape(self.n_sets, -1).T for v in values])  # (S, k, B)
        # the targets in the solutions' layout: row k * B + b, entry k of trajectory b
        self._targets = None if targets is None else np.stack(
            [np.asarray(X, dtype=float).reshape(self.n_sets, -1).T.ravel() for X in targets])

    def solve(self, owner: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Solve system g: model ``owner[g]`` at ``weights[g]`` (C,), for each g.

        Returns:
            ``(x, ok)``: (T n B, G) solutions, row ``k * B + b`` the k-th entry of the b-th
            trajectory (meaningless where ``ok`` is False), and (G,) whether each system has a
            unique minimiser.
        """
        return solve_weighted(self._bands, self._parts, owner, weights, self._zero_rows, self._fixed,
                              self._values, self.width)

    def squared_errors(self, owner: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solve`'s systems, but only the squared distance of each solution (its B
        trajectories) to its model's ``targets``: (G,) sums and (G,) ``ok``."""
        if self._targets is None:
            raise InvalidInputError("SystemBatch.squared_errors needs the targets (SystemBatch(..., targets=...))")
        return sse_weighted(self._bands, self._parts, owner, weights, self._zero_rows, self._fixed,
                            self._values, self.width, self._targets)


class ConvexSolver:
    """cvxpy solver for reproductions with inequality constraints (the reference).

    :meth:`MCCB.reproduce` uses :class:`BoundedSolver`; this one is kept as an
    independent implementation for the tests and the benchmark. It accepts only
    Clarabel's status ``optimal``: at 3,000 nodes and more Clarabel returns
    ``optimal_inaccurate`` on the RAIL skills, with a wrong objective.

    Args:
        costs: The coordinate costs.
        weights: (C,) weights, fixed for this solver.
        cache_size: Most compiled problem structures kept.
        solver_options: Passed to ``problem.solve``.
    """

    def __init__(
        self,
        costs: Sequence[CoordinateCost],
        weights: np.ndarray,
        cache_size: int = 16,
        solver_options: dict | None = None,
    ) -> None:
        self.costs = tuple(costs)
        self.weights = np.asarray(weights, dtype=float)
        self.n_nodes = self.costs[0].n_nodes
        self.n_dims = self.costs[0].n_dims
        self.cache_size = cache_size
        self.solver_options = {
            "solver": "CLARABEL",
            "tol_gap_abs": 1e-12,
            "tol_gap_rel": 1e-12,
            "tol_feas": 1e-12,
            "tol_ktratio": 1e-10,
            "max_iter": 500,
        }
        self.solver_options.update(solver_options or {})
        # Scale the objective so its Hessian has a unit mean diagonal (conditioning only).
        H = sum(w * c.H for w, c in zip(self.weights, self.costs))
        self._scale = 1.0 / max(float(np.mean(H.diagonal())), 1e-300)
        self._problems: OrderedDict = OrderedDict()
        self.n_compiled = 0

    def _structure(self, points: PointConstraints, bounds: Bounds) -> tuple:
        return (
            points.nodes.tobytes(),
            np.isfinite(bounds.lower).tobytes(),
            np.isfinite(bounds.upper).tobytes(),
            bounds.max_step is not None,
        )

    def _build(self, points: PointConstraints, bounds: Bounds):
        import cvxpy as cp

        T, n = self.n_nodes, self.n_dims
        x = cp.Variable(T * n)
        terms = []
        for w, c in zip(self.weights, self.costs):
            if w > 0:
                s = np.sqrt(w * self._scale)
                terms.append(cp.sum_squares(s * c.M @ x - s * c.m))
        params: dict = {}
        constraints = []
        fixed_idx = (points.nodes[:, None] * n + np.arange(n)[None, :]).reshape(-1)
        params["fixed"] = cp.Parameter(len(fixed_idx))
        constraints.append(x[fixed_idx] == params["fixed"])
        lo_idx = np.flatnonzero(np.isfinite(bounds.lower).reshape(-1))
        if len(lo_idx):
            params["lower"] = cp.Parameter(len(lo_idx))
            constraints.append(x[lo_idx] >= params["lower"])
        hi_idx = np.flatnonzero(np.isfinite(bounds.upper).reshape(-1))
        if len(hi_idx):
            params["upper"] = cp.Parameter(len(hi_idx))
            constraints.append(x[hi_idx] <= params["upper"])
        if bounds.max_step is not None:
            params["max_step"] = cp.Parameter(nonneg=True)
            X = cp.reshape(x, (T, n), order="C")
            steps = X[1:, :] - X[:-1, :]
            constraints.append(cp.norm(steps, 2, axis=1) <= params["max_step"])
        problem = cp.Problem(cp.Minimize(cp.sum(terms)), constraints)
        self.n_compiled += 1
        return problem, x, params, (lo_idx, hi_idx)

    def solve(self, points: PointConstraints, bounds: Bounds) -> np.ndarray:
        """Minimiser under fixed points and bounds, shape (T, n).

        Raises:
            InfeasibleProblemError: the solver proves the constraints infeasible
                or fails to reach an optimum.
        """
        bounds.check_points(points)
        key = self._structure(points, bounds)
        if key in self._problems:
            self._problems.move_to_end(key)
        else:
            self._problems[key] = self._build(points, bounds)
            while len(self._problems) > self.cache_size:
                self._problems.popitem(last=False)
        problem, x, params, (lo_idx, hi_idx) = self._problems[key]
        params["fixed"].value = points.values.reshape(-1)
        if "lower" in params:
            params["lower"].value = bounds.lower.reshape(-1)[lo_idx]
        if "upper" in params:
            params["upper"].value = bounds.upper.reshape(-1)[hi_idx]
        if "max_step" in params:
            params["max_step"].value = bounds.max_step
        try:
            problem.solve(**self.solver_options)
        except Exception as exc:  # cvxpy raises SolverError and friends
            raise InfeasibleProblemError(f"the convex solver failed: {exc}") from exc
        if problem.status == "optimal_inaccurate":
            raise SolverError(
                "cvxpy/Clarabel returned 'optimal_inaccurate': the solution is not optimal to tolerance "
                "(use BoundedSolver, which MCCB.reproduce does)"
            )
        if problem.status != "optimal" or x.value is None:
            raise InfeasibleProblemError(
                f"no reproduction satisfies the constraints (solver status: {problem.status}); "
                "relax the bounds or max_step, or move the start, goal or via points"
            )
        return np.asarray(x.value).reshape(self.n_nodes, self.n_dims)


@dataclass(frozen=True)
class SolveReport:
    """How well a :class:`BoundedSolver` solution meets its optimality conditions.

    All in the problem's own units: metres for the bounds, the objective
    :math:`J = \\sum_c w_c J_c` of eq. (12) for the gap.

    Attributes:
        iterations: Interior-point iterations.
        objective: :math:`J(X)` of the returned trajectory.
        lower_bound: A certified lower bound on the optimum (Lagrange dual value).
        relative_gap: ``(objective - lower_bound) / objective``, which bounds how
            far the objective is above the optimum.
        max_violation: Largest violation of a bound (metres) or of ``max_step``
            (metres of step length).
        stationarity: Largest entry of the scaled Lagrangian gradient.
        rounding_floor: The double-precision floor of the gap relative to J (see
            :meth:`BoundedSolver._floor` and :meth:`BoundedSolver._gradient_floor`); the
            gap is accepted below ``gap_tol + rounding_floor``.
    """

    iterations: int
    objective: float
    lower_bound: float
    relative_gap: float
    max_violation: float
    stationarity: float
    rounding_floor: float = 0.0


@dataclass(frozen=True)
class _InteriorPointProblem:
    """What :meth:`BoundedSolver._certify` needs of one bounded problem, fixed while the iterates move:
    the solver's structure ``st``, the bounds' and steps' scales ``L`` and ``rho``, the Hessian,
    gradient and Jacobian-transpose functions, the bounded entries and steps, the bounds themselves."""

    st: Any
    L: float
    rho: float
    hessian: Callable
    grad_f0: Callable
    jt: Callable
    n_up: int
    n_lo: int
    up_idx: np.ndarray
    lo_idx: np.ndarray
    steps: np.ndarray
    bounds: Any


class BoundedSolver:
    """Exact-to-tolerance solver of eqs. (12)-(13) with bounds and a step bound.

    Minimises :math:`f_0(x) = x^\\top H x - 2 g^\\top x` (the objective of
    eq. 12 less a constant) subject to the fixed nodes, the box
    :math:`l \\le x \\le u` and the step constraints
    :math:`\\lVert x_{t+1} - x_t \\rVert^2 \\le s_{\\max}^2`, all convex, by a
    primal-dual interior-point method with Mehrotra's predictor-corrector
    (Nocedal & Wright, 2006, Sec. 19.3; Boyd & Vandenberghe, 2004, Sec. 11.7).
    With slacks :math:`s > 0` and multipliers :math:`\\lambda > 0` for the
    constraints :math:`f_i(x) \\le 0`, each iteration solves the Newton system
    reduced to

    .. math:: \\Big(\\nabla^2 f_0 + \\sum_i \\lambda_i \\nabla^2 f_i
              + J^\\top \\operatorname{diag}(\\lambda / s)\\, J\\Big)\\, \\Delta x = r,

    whose matrix keeps the band of H (a step constraint couples only nodes t
    and t+1), so it is factorised by banded Cholesky like
    :class:`EqualitySolver`: :math:`O(T n^3)` per iteration, linear in T. The
    fixed entries are eliminated as there.

    **Stated tolerance.** A solution is returned only if every bound holds to
    ``feas_tol`` metres (and every step to ``feas_tol`` metres of length) and
    the duality gap certifies ``J(x) - J* <= gap_tol * J(x)`` plus the
    double-precision floor of the gap (:meth:`_floor`, negligible unless a coordinate
    has a near-zero covariance, and :meth:`_gradient_floor`, which grows with the
    Hessian's condition number; on the RAIL skills about 1e-21 of J at 100 nodes, up to
    2e-14 at 1,000, 2e-10 at 3,000 and 2e-7 at 10,000; ``last_report.rounding_floor``):
    the lower bound is
    the Lagrange dual function :math:`\\min_x L(x, \\lambda)` at the final
    multipliers, computed exactly by one more banded solve. Otherwise the
    solver raises :class:`InfeasibleProblemError` (the constraints cannot be
    met; the message names the worst one) or :class:`SolverError`.

    Args:
        costs: The coordinate costs.
        weights: (C,) weights, fixed for this solver.
        feas_tol: Largest violation of a bound or step accepted, in metres.
        gap_tol: Largest certified relative sub-optimality accepted.
        max_iter: Most interior-point iterations.

    Attributes:
        last_report: :class:`SolveReport` of the latest solve.
        n_compiled: Constraint structures prepared (index sets built) so far.
    """

    def __init__(
        self,
        costs: Sequence[CoordinateCost],
        weights: np.ndarray,
        feas_tol: float = 1e-9,
        gap_tol: float = 1e-9,
        max_iter: int = 100,
        cache_size: int = 16,
    ) -> None:
        self.costs = tuple(costs)
        self.weights = np.asarray(weights, dtype=float)
        self.n_nodes = self.costs[0].n_nodes
        self.n_dims = self.costs[0].n_dims
        self.feas_tol, self.gap_tol, self.max_iter = float(feas_tol), float(gap_tol), int(max_iter)
        self.cache_size = cache_size
        n = self.n_dims
        H = sum(w * c.H for w, c in zip(self.weights, self.costs)).tocsr()
        bw_h = int(np.max(np.abs(H.tocoo().row - H.tocoo().col))) if H.nnz else 0
        self.bandwidth = max(bw_h, 2 * n - 1)
        # scale the objective so that its Hessian has a unit mean diagonal (conditioning only)
        self._sigma = 1.0 / max(float(np.mean(H.diagonal())), 1e-300)
        self._H_diag = H.diagonal()
        # Band arrays are Fortran-ordered (kd + 1, N) end to end, as LAPACK stores them: f2py
        # copies a C-ordered band to Fortran order on every call (about 20 us of a 200 us dpbtrf at
        # 1,000 nodes), and pbtrf then factorises the Newton band in place (overwrite_ab).
        self._band_f0 = np.asfortranarray(2.0 * self._sigma * lower_band(H, self.bandwidth))
        self._g = sum(w * c.g for w, c in zip(self.weights, self.costs))
        # the scaled gradient 2 sigma (H x - g) is H2 x - g2: one sparse product and one subtraction
        self._H2 = _for_products(2.0 * self._sigma * H)
        self._H2_abs = abs(self._H2)  # the size of H2 x's terms (the rounding floor), in H2's storage
        self._g2 = 2.0 * self._sigma * self._g
        self._const = float(sum(w * (c.m @ c.m) for w, c in zip(self.weights, self.costs)))
        # length scale of the box constraints (they are scaled to O(1)): the span of the first
        # coordinate's means, the same for every solve
        span = np.ptp(self.costs[0].mean, axis=0) if self.costs[0].mean.shape[1] == n else np.ones(n)
        self._L = max(float(np.max(span)), 1e-9)
        self._structures: OrderedDict = OrderedDict()
        self.n_compiled = 0
        self.last_report: SolveReport | None = None

    # ----------------------------------------------------------- structure
    def _structure(self, points: PointConstraints, bounds: Bounds) -> dict:
        """Index sets of one constraint structure (cached), and the start's factor once computed."""
        T, n = self.n_nodes, self.n_dims
        lo, hi = bounds.lower.reshape(-1), bounds.upper.reshape(-1)
        fixed = np.zeros(T * n, dtype=bool)
        fixed[(points.nodes[:, None] * n + np.arange(n)).reshape(-1)] = True
        fixed |= lo == hi  # a free entry with equal bounds is fixed too
        key = (fixed.tobytes(), np.isfinite(lo).tobytes(), np.isfinite(hi).tobytes(), bounds.max_step is not None)
        if key in self._structures:
            self._structures.move_to_end(key)
            return self._structures[key]
        N, bw = T * n, self.bandwidth
        fixed_idx = np.flatnonzero(fixed)
        # band entries ab[i, j] that couple a fixed entry (row j + i or column j)
        i = np.arange(bw + 1)[:, None]
        cols = np.concatenate([np.broadcast_to(fixed_idx, (bw + 1, len(fixed_idx))), fixed_idx[None, :] - i], axis=None)
        offs = np.concatenate([np.broadcast_to(i, (bw + 1, len(fixed_idx))), np.broadcast_to(i, (bw + 1, len(fixed_idx)))], axis=None)
        ok = (cols >= 0) & (cols + offs < N)
        # their positions in the Fortran-ordered band's memory (ab[i, j] is ab.T.reshape(-1)[j (bw + 1) + i])
        # and their values in the reduced system: 0, or 1 on the diagonal
        elim_idx = np.unique(cols[ok] * (bw + 1) + offs[ok])
        elim_val = np.isin(elim_idx, fixed_idx * (bw + 1)).astype(float)
        up_idx, lo_idx = np.flatnonzero(np.isfinite(hi) & ~fixed), np.flatnonzero(np.isfinite(lo) & ~fixed)
        node_fixed = fixed.reshape(T, n).all(axis=1)
        steps = np.flatnonzero(~(node_fixed[:-1] & node_fixed[1:])) if bounds.max_step is not None else np.zeros(0, int)
        s = dict(
            fixed=fixed,
            fixed_idx=fixed_idx,
            elim_idx=elim_idx,
            elim_val=elim_val,
            up_idx=up_idx,
            lo_idx=lo_idx,
            # the box constraints' entries (upper bounds, then lower ones) and their scales L and -L
            box_idx=np.concatenate([up_idx, lo_idx]),
            box_scale=np.concatenate([np.full(len(up_idx), self._L), np.full(len(lo_idx), -self._L)]),
            box_distinct=not np.any(np.isin(lo_idx, up_idx)),  # no entry with both bounds
            steps=steps,
            f0_factor=None,  # the factor of the start's system, which depends on the fixed entries only
        )
        self._structures[key] = s
        self.n_compiled += 1
        while len(self._structures) > self.cache_size:
            self._structures.popitem(last=False)
        return s

    # ------------------------------------------------------------- algebra
    def _factor(self, ab: np.ndarray, st: dict) -> np.ndarray:
        """Banded Cholesky factor of the Fortran-ordered band ``ab`` with the fixed entries
        eliminated (their rows and columns replaced by the identity); ``ab`` is overwritten."""
        if not ab.flags.f_contiguous:  # the flat view below would be a copy, and the zeros lost
            raise ValueError("the band must be Fortran-ordered")
        ab.T.reshape(-1)[st["elim_idx"]] = st["elim_val"]  # (ab.T is C-contiguous: the reshape is a view)
        factor, info = _pbtrf(ab, lower=1, overwrite_ab=1)
        if info != 0:  # a Newton system that is not numerically positive definite
            raise SolverError(
                f"the bounded problem's Newton system is numerically singular with weights "
                f"{self.weights.tolist()} (a badly conditioned problem, e.g. points far outside what the "
                "demonstrations show under near-zero covariances, or a coordinate weight of zero)"
            )
        return factor

    def _solve(self, factor: np.ndarray, rhs: np.ndarray, st: dict, overwrite: bool = False) -> np.ndarray:
        """Solution of the factorised system for ``rhs`` (its fixed entries read as zero);
        ``rhs`` is overwritten with it if ``overwrite``."""
        if not overwrite:
            rhs = rhs.copy()
        rhs[st["fixed_idx"]] = 0.0
        x, info = _pbtrs(factor, rhs, lower=1, overwrite_b=1)
        if info != 0:  # pragma: no cover - only on an invalid argument
            raise RuntimeError(f"LAPACK pbtrs failed with info={info}")
        return x

    def _add_steps(self, ab: np.ndarray, A: np.ndarray) -> None:
        """Add the blocks [[A_t, -A_t], [-A_t, A_t]] of nodes (t, t+1) for each step t to the band.

        Args:
            ab: (kd + 1, N) Fortran-ordered band, kd >= 2n - 1.
            A: (n, n, T + 1) symmetric blocks, component-major: ``A[:, :, t + 1]`` that of step t,
                zero where there is no step constraint, and ``A[:, :, 0] = A[:, :, T] = 0``.
        """
        n, T = self.n_dims, self.n_nodes
        # cols[t, q, k] = ab[k, t n + q]: band column (t, q) from its diagonal down, rows (t, q..n-1)
        # then (t + 1, 0..n-1); a view, as ab is Fortran-ordered. Each update runs along the T
        # nodes: numpy is slow on arrays whose last axis has n = 3 entries (forming the blocks
        # (T, n, n) took 100-120 us at 1,000 nodes, component-major 20-25 us; adding them with
        # one sheared view of the band, or assembling a component-major band and transposing it
        # into this one, was no faster than these 15 strided updates).
        cols = ab.T.reshape(T, n, ab.shape[0])
        diag = A[:, :, :-1] + A[:, :, 1:]  # node t's diagonal block: A_{t-1} + A_t
        for q in range(n):
            for p in range(q, n):
                cols[:, q, p - q] += diag[p, q]
            for p in range(n):
                cols[:, q, n - q + p] -= A[p, q, 1:]  # the block below the diagonal (A_T = 0 past the end)

    # --------------------------------------------------------------- solve
    def solve(self, points: PointConstraints, bounds: Bounds) -> np.ndarray:
        """Minimiser under fixed points and bounds, shape (T, n).

        Raises:
            InfeasibleProblemError: the constraints cannot all be met (the
                message names the one violated most at the last iterate).
            SolverError: the tolerance was not reached in ``max_iter`` iterations.
        """
        bounds.check_points(points)
        st = self._structure(points, bounds)
        T, n = self.n_nodes, self.n_dims
        N = T * n
        lo, hi = bounds.lower.reshape(-1), bounds.upper.reshape(-1)
        up_idx, lo_idx, steps, fixed = st["up_idx"], st["lo_idx"], st["steps"], st["fixed"]
        x = np.zeros(N)
        x[(points.nodes[:, None] * n + np.arange(n)).reshape(-1)] = points.values.reshape(-1)
        eq = fixed & (lo == hi)
        x[eq] = lo[eq]
        sig, H2, g2 = self._sigma, self._H2, self._g2

        def grad_f0(x):
            return H2 @ x - g2

        # start: the minimiser without inequalities (one Newton step, f0 is quadratic); its
        # factor depends on the fixed entries only
        if st["f0_factor"] is None:
            st["f0_factor"] = self._factor(self._band_f0.copy(order="F"), st)
        x = x - self._solve(st["f0_factor"], grad_f0(x), st, overwrite=True)
        n_up, n_lo, n_st = len(up_idx), len(lo_idx), len(steps)
        m = n_up + n_lo + n_st
        if m == 0:
            self.last_report = SolveReport(0, self._objective(x), self._objective(x), 0.0, 0.0, 0.0)
            return x.reshape(T, n)
        # constraint scaling: lengths by L (box), squared steps by rho^2
        L = self._L
        rho = bounds.max_step if bounds.max_step is not None else 1.0
        # the box constraints come first (upper, then lower bounds), then the steps. An upper bound
        # is (x_k - u_k) / L <= 0 and a lower one (x_k - l_k) / (-L) = (l_k - x_k) / L <= 0: one
        # gather and one division for both, exactly the same numbers
        nb = n_up + n_lo
        box_idx, box_scale, box_distinct = st["box_idx"], st["box_scale"], st["box_distinct"]
        box_bound = np.concatenate([hi[up_idx], lo[lo_idx]])

        all_steps = n_st == T - 1
        J0 = self._objective(x)  # the optimum without inequalities: a lower bound on J*
        # work arrays of this solve; the step quantities are component-major, (n, steps): numpy
        # is slow on arrays whose last axis has n = 3 entries
        band = np.empty((self.bandwidth + 1, N), order="F")  # the Newton band, factorised in place
        A = np.zeros((n, n, T + 1))  # A[:, :, t + 1]: step t's block of the Hessian (zero where no step)
        Gp = np.zeros((n, T + 1))  # Gp[:, t + 1]: step t's gradient times its multiplier (zero where no step)

        def diff(x):
            """The steps x_{t+1} - x_t, (n, steps)."""
            Xt = x.reshape(T, n).T
            return Xt[:, 1:] - Xt[:, :-1] if all_steps else Xt[:, steps + 1] - Xt[:, steps]

        def constraints(x):
            f = np.empty(m)
            np.divide(x[box_idx] - box_bound, box_scale, out=f[:nb])
            d = diff(x) if n_st else None
            if n_st:
                f[nb:] = np.einsum("it,it->t", d, d) / rho**2 - 1.0
            return f, d

        def jt(v, d):
            """J^T v (N,), J the constraint Jacobian."""
            out = np.empty(N)
            if n_st:
                # step t adds -G_t to node t and G_t to node t+1, so node u gets Gp[:, u] - Gp[:, u + 1]
                if all_steps:
                    np.multiply((2.0 / rho**2) * v[nb:], d, out=Gp[:, 1:T])
                else:
                    Gp[:, steps + 1] = (2.0 / rho**2) * v[nb:] * d
                np.subtract(Gp[:, :-1], Gp[:, 1:], out=out.reshape(T, n).T)
            else:
                out.fill(0.0)
            if box_distinct:
                out[box_idx] += v[:nb] / box_scale
            else:  # an entry with both bounds: two updates
                out[up_idx] += v[:n_up] / L
                out[lo_idx] -= v[n_up:nb] / L
            return out

        def jv(dx, d):
            """J dx (m,)."""
            out = np.empty(m)
            np.divide(dx[box_idx], box_scale, out=out[:nb])
            if n_st:
                np.multiply(2.0 / rho**2, np.einsum("it,it->t", d, diff(dx)), out=out[nb:])
            return out

        def hessian(lam, w, d, rank_one=True):
            """Band of grad^2 f0 + sum lam_i grad^2 f_i (+ J^T diag(w) J), in ``band``."""
            ab = band
            np.copyto(ab, self._band_f0)
            if rank_one:
                if box_distinct:
                    ab[0, box_idx] += w[:nb] / L**2
                else:
                    ab[0, up_idx] += w[:n_up] / L**2
                    ab[0, lo_idx] += w[n_up:nb] / L**2
            if n_st:
                # step t's block: (2 / rho^2) lam_t I (+ (4 / rho^4) w_t d_t d_t^T)
                blocks = A[:, :, 1:T] if all_steps else np.empty((n, n, n_st))
                if rank_one:
                    np.multiply(((4.0 / rho**4) * w[nb:] * d)[:, None, :], d[None, :, :], out=blocks)
                else:
                    blocks.fill(0.0)
                blocks.reshape(n * n, -1)[:: n + 1] += (2.0 / rho**2) * lam[nb:]  # the diagonals (a view)
                if not all_steps:
                    A[:, :, steps + 1] = blocks
                self._add_steps(ab, A)
            return ab

        def viol(f):
            """Largest violation at x (metres), from the scaled constraints."""
            return max(float(np.max(f[:nb], initial=-np.inf)) * L,
                       float(np.max(np.sqrt(np.maximum(f[nb:] + 1.0, 0.0)) - 1.0, initial=-np.inf)) * rho)

        f, d = constraints(x)
        # slacks and multipliers start small (the constraints are scaled to O(1)): fewest
        # iterations on the RAIL skills at 100 to 10,000 nodes among 1, 0.1, 1e-2, 1e-3, 1e-4
        z = np.empty(2 * m)  # (s, lam) in one array: one step-to-the-boundary test and one update for both
        s, lam = z[:m], z[m:]
        np.maximum(-f, 1e-2, out=s)
        lam.fill(1e-2)
        tau = 0.995  # fraction of the step to the boundary
        problem = _InteriorPointProblem(st, L, rho, hessian, grad_f0, jt, n_up, n_lo, up_idx, lo_idx, steps, bounds)
        for it in range(1, self.max_iter + 1):
            grad = grad_f0(x)
            r_p = f + s
            mu = float(s @ lam) / m
            # (the gap test first: the violation is needed only when it passes)
            if m * mu / sig <= 0.1 * self.gap_tol * J0 + self._floor(x) and viol(f) <= self.feas_tol:
                out = self._certify(problem, x, lam, f, d, it - 1, final=False)
                if out is not None:
                    return out
            w = lam / s
            factor = self._factor(hessian(lam, w, d), st)
            neg_w_rp, neg_rp, neg_lam = -w * r_p, -r_p, -lam

            def direction(delta):
                """(dx, (ds, dl)) for the complementarity target r_c = s lam + delta (delta None: 0).

                With r_d = grad f0 + J^T lam, the right-hand side -r_d + J^T (r_c - lam r_p) / s is
                -grad f0 + J^T (delta / s - w r_p): one product with J^T instead of two, and
                dl = (-r_c - lam ds) / s = -lam - w ds - delta / s.
                """
                e = None if delta is None else delta / s
                dx = self._solve(factor, jt(neg_w_rp if e is None else e + neg_w_rp, d) - grad, st, overwrite=True)
                dz = np.empty(2 * m)
                ds, dl = dz[:m], dz[m:]
                np.subtract(neg_rp, jv(dx, d), out=ds)
                np.subtract(neg_lam, w * ds, out=dl)
                if e is not None:
                    dl -= e
                return dx, dz

            def max_step(dz):
                """Largest a <= 1 with z + a dz >= 0 (z = (s, lam) > 0): 1 / max(1, max_i -dz_i / z_i).

                One division and one reduction for s and lam together; fmin skips NaN ratios, as
                the mask dz < 0 did.
                """
                return 1.0 / max(1.0, -float(np.fmin.reduce(dz / z)))

            dx, dz = direction(None)  # predictor (affine scaling)
            a = max_step(dz)
            z_aff = z + a * dz
            mu_aff = float(z_aff[:m] @ z_aff[m:]) / m
            sigma_c = (mu_aff / mu) ** 3 if mu > 0 else 0.0
            dx, dz = direction(dz[:m] * dz[m:] - sigma_c * mu)  # corrector
            a = min(1.0, tau * max_step(dz))
            x = x + a * dx
            z += a * dz
            f, d = constraints(x)
            np.maximum(s, 1e-300, out=s)
            if not np.isfinite(x).all() or np.max(lam) > 1e14:
                break
        return self._certify(problem, x, lam, f, d, it, final=True)

    def _floor(self, x: np.ndarray) -> float:
        """Double-precision floor of J near x: 4 sum_i H_ii (eps x_i)^2.

        Moving each x_i by one unit in the last place changes J by about
        sum_i H_ii (eps x_i)^2, so no gap below this can be certified, or even
        evaluated. It is negligible on the RAIL skills (below 1e-20 of J) unless
        a coordinate has a near-zero covariance, as for a perfectly repeated
        motion: there one-ulp changes of x were seen to move J by 10-35 %.
        """
        return 4.0 * float(self._H_diag @ (np.finfo(float).eps * x) ** 2)

    def _gradient_floor(self, x: np.ndarray, factor: np.ndarray, st: dict) -> float:
        """The gap that rounding the gradient alone gives at the optimum: :math:`\\tfrac12 e^\\top
        (\\nabla^2 L)^{-1} e / \\sigma`, with :math:`e` of the size of that rounding.

        The certificate's :math:`\\tfrac12 r^\\top (\\nabla^2 L)^{-1} r` is formed from the gradient
        :math:`r = 2\\sigma(Hx - g) + J^\\top\\lambda`, whose entries are differences of terms of
        size :math:`(|H| |x| + |g|)_k`; at the exact optimum the computed r is their rounding, of
        size :math:`e_k = \\epsilon (|H| |x| + |g|)_k` in unknown directions (fixed
        pseudo-random signs here, so the floor is deterministic). The Hessian's condition
        number grows like :math:`T^4` with a Laplacian cost, so this floor grows with the
        length: on the RAIL skills about 1e-21 of J at 100 nodes, up to 2e-14 at 1,000,
        2e-10 at 3,000 and 2e-7 at 10,000. There the computed gaps stopped falling at 1e-9
        to 4e-8 and the iterates then drifted: SolverError after 100 iterations on 5 of 6
        RAIL pushing ensemble reproductions with a lower bound and ``max_step``, before this
        floor was counted. One more banded solve.
        """
        signs = st.get("signs")
        if signs is None:
            signs = st["signs"] = np.where(np.random.default_rng(0).random(len(x)) < 0.5, -1.0, 1.0)
        e = np.finfo(float).eps * (self._H2_abs @ np.abs(x) + np.abs(self._g2)) * signs
        e[st["fixed"]] = 0.0
        return max(0.5 * float(e @ self._solve(factor, e, st)), 0.0) / self._sigma

    def _objective(self, x: np.ndarray) -> float:
        """J(x) = sum_c w_c |M_c x - m_c|^2, from the residuals (x'Hx - 2g'x + c would cancel)."""
        return float(sum(w * c.value(x.reshape(self.n_nodes, self.n_dims)) for w, c in zip(self.weights, self.costs)))

    def _certify(self, problem: "_InteriorPointProblem", x, lam, f, d, it, final):
        """The solution if it meets the stated tolerances; else None, or (``final``) an error."""
        st, L, rho, hessian, grad_f0, jt = (problem.st, problem.L, problem.rho, problem.hessian, problem.grad_f0,
                                            problem.jt)
        n_up, n_lo, up_idx, lo_idx, steps, bounds = (problem.n_up, problem.n_lo, problem.up_idx, problem.lo_idx,
                                                     problem.steps, problem.bounds)
        T, n = self.n_nodes, self.n_dims
        violation_up = (x[up_idx] - bounds.upper.reshape(-1)[up_idx]) if n_up else np.zeros(0)
        violation_lo = (bounds.lower.reshape(-1)[lo_idx] - x[lo_idx]) if n_lo else np.zeros(0)
        step_len = np.sqrt(np.einsum("it,it->t", d, d)) if len(steps) else np.zeros(0)  # d: (n, steps)
        violation_st = step_len - rho if len(steps) else np.zeros(0)
        viol = np.concatenate([violation_up, violation_lo, violation_st])
        worst = int(np.argmax(viol))
        max_viol = float(viol[worst])
        if not np.all(np.isfinite(x)) or max_viol > self.feas_tol:
            if not final:
                return None
            if worst < n_up or worst < n_up + n_lo:
                k = (up_idx[worst] if worst < n_up else lo_idx[worst - n_up])
                what = (f"the {'upper' if worst < n_up else 'lower'} bound at node {k // n}, axis {k % n}")
            else:
                what = f"max_step={rho:.6g} between nodes {steps[worst - n_up - n_lo]} and {steps[worst - n_up - n_lo] + 1}"
            raise InfeasibleProblemError(
                f"no reproduction meets the bounds: after {it} interior-point iterations {what} is still "
                f"violated by {max_viol:.3g}; relax the bounds or max_step, or move the start, goal or via points"
            )
        lam = np.maximum(lam, 0.0)
        # Lagrange dual function at lam: L(x, lam) - 1/2 r^T (grad^2 L)^-1 r, a lower bound on the optimum
        r = grad_f0(x) + jt(lam, d)
        r[st["fixed"]] = 0.0
        factor = self._factor(hessian(lam, None, d, rank_one=False), st)
        newton = self._solve(factor, r, st)
        # J(x) - min_x L(x, lam) = -lam^T f(x) + r^T (grad^2 L)^-1 r / 2, formed directly:
        # J(x) and the dual value are both large, their difference would cancel
        objective = self._objective(x)
        gap_abs = max((-float(lam @ f) + 0.5 * float(r @ newton)) / self._sigma, 0.0)
        dual = objective - gap_abs
        gap = gap_abs / max(objective, 1e-300)
        floor = self._floor(x) + self._gradient_floor(x, factor, st)
        ok = gap_abs <= self.gap_tol * objective + floor
        if not ok and not final:
            return None
        self.last_report = SolveReport(it, objective, dual, gap, max(max_viol, 0.0), float(np.max(np.abs(r))),
                                       floor / max(objective, 1e-300))
        if not ok:
            raise SolverError(
                f"the interior-point method stopped after {it} iterations with a certified relative gap of "
                f"{gap:.3g} (tolerance {self.gap_tol:.3g}, rounding floor {floor / max(objective, 1e-300):.3g})"
            )
        return x.reshape(T, n)
