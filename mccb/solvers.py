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
Many right-hand sides (one per demonstration) share one factorisation.

**With inequalities** (:class:`ConvexSolver`): cvxpy with Clarabel, on
:math:`\\sum_c w_c \\lVert M_c x - m_c \\rVert^2` (see :mod:`mccb.objective`). The
problem is built once per constraint *structure* (which nodes are fixed,
which bounds are finite, whether a step bound is present) with every value a
``cp.Parameter``, and cached, so repeated solves do not recompile.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Sequence

import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dpbtrf as _pbtrf
from scipy.linalg.lapack import dpbtrs as _pbtrs

from mccb.constraints import Bounds, PointConstraints
from mccb.exceptions import InfeasibleProblemError
from mccb.objective import CoordinateCost

__all__ = ["EqualitySolver", "ConvexSolver", "lower_band"]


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
        self.bandwidth = self._bandwidth()
        self._bands = np.stack([lower_band(c.H, self.bandwidth) for c in self.costs])  # (C, bw+1, nT)
        N = self.n_nodes * self.n_dims
        # Row j + i of band entry ab[i, j]; indexes a fixed-node mask padded by the bandwidth.
        self._partner = np.arange(N)[None, :] + np.arange(self.bandwidth + 1)[:, None]
        self._g = np.stack([c.g for c in self.costs])  # (C, nT)

    def _bandwidth(self) -> int:
        bw = 0
        for c in self.costs:
            C = c.H.tocoo()
            if C.nnz:
                bw = max(bw, int(np.max(np.abs(C.row - C.col))))
        return bw

    def _columns(self, ab: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Dense columns ``H[:, idx]`` of the symmetric matrix in lower band storage ``ab``."""
        N, bw = ab.shape[1], self.bandwidth
        offsets = np.arange(-bw, bw + 1)[:, None]  # row - column
        rows = idx[None, :] + offsets  # (2 bw + 1, k)
        ok = (rows >= 0) & (rows < N)
        # H[c + o, c] = ab[o, c] below the diagonal and ab[-o, c + o] above it.
        band_col = np.where(offsets >= 0, idx[None, :], rows)
        out = np.zeros((N, len(idx)))
        cols = np.broadcast_to(np.arange(len(idx)), rows.shape)
        out[rows[ok], cols[ok]] = ab[np.abs(offsets).repeat(len(idx), 1)[ok], band_col[ok]]
        return out

    def _prepare(self, weights: np.ndarray, nodes: np.ndarray) -> tuple:
        """Factorise the reduced system for these weights and fixed nodes."""
        key = (weights.tobytes(), nodes.tobytes())
        if key in self._factors:
            self._factors.move_to_end(key)
            return self._factors[key]
        n, N = self.n_dims, self.n_nodes * self.n_dims
        ab = (weights @ self._bands.reshape(len(weights), -1)).reshape(self._bands.shape[1:])
        fixed = np.zeros(N + self.bandwidth, dtype=bool)
        fixed_idx = (nodes[:, None] * n + np.arange(n)[None, :]).reshape(-1)
        fixed[fixed_idx] = True
        columns = self._columns(ab, fixed_idx)  # H_{:,C}, read off the band before it is modified
        columns[fixed_idx] = 0.0
        d = float(np.mean(ab[0])) or 1.0
        ab[fixed[:N][None, :] | fixed[self._partner]] = 0.0  # ab[i, j] couples rows j + i and j
        fixed = fixed[:N]
        ab[0, fixed] = d
        factor, info = _pbtrf(ab, lower=1)  # LAPACK banded Cholesky
        if info != 0:
            raise InfeasibleProblemError(
                f"the reproduction problem has no unique solution with weights {weights.tolist()} and "
                f"fixed nodes {nodes.tolist()}: give a positive weight to a coordinate that "
                "the constraints determine (the Cartesian one always is)"
            )
        rhs0 = weights @ self._g
        rhs0[fixed] = 0.0
        entry = (factor, columns, rhs0, fixed_idx, d)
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
        factor, columns, rhs0, fixed_idx, d = self._prepare(weights, nodes)
        rhs = rhs0[:, None] - columns @ V
        rhs[fixed_idx] = d * V
        x, info = _pbtrs(factor, rhs, lower=1)
        if info != 0:  # pragma: no cover - only on an invalid argument
            raise RuntimeError(f"LAPACK pbtrs failed with info={info}")
        X = x.T.reshape(-1, self.n_nodes, self.n_dims)
        return X[0] if single else X


class ConvexSolver:
    """cvxpy solver for reproductions with inequality constraints.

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
        if problem.status not in ("optimal", "optimal_inaccurate") or x.value is None:
            raise InfeasibleProblemError(
                f"no reproduction satisfies the constraints (solver status: {problem.status}); "
                "relax the bounds or max_step, or move the start, goal or via points"
            )
        return np.asarray(x.value).reshape(self.n_nodes, self.n_dims)
