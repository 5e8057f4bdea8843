"""A reduced-basis surrogate of the alpha search's objective, for long demonstrations.

The alpha search (:func:`mccb.balancing.search_alpha`, eqs. 19-21) evaluates the
demonstrations' reproduction error at a few hundred weights; each evaluation is a
banded solve of :math:`Tn` unknowns, so at 10,000 nodes the search alone takes
seconds. This module replaces most of those solves by a Galerkin reduced model.

For fixed entries C carrying demonstration j's own points :math:`v_j` (start,
goal, via nodes), its reproduction under weights w (eq. 12) is
:math:`x_j(w) = e_j + z_j(w)`, with :math:`e_j` equal to :math:`v_j` on C and zero
elsewhere, and :math:`z_j` zero on C and solving

.. math:: H(w)\\,z_j = g(w) - H(w)\\,e_j \\ \\text{on the free entries}, \\qquad
          H(w) = \\sum_i w_i H_i,\\quad g(w) = \\sum_i w_i g_i .

Given an orthonormal basis Q (columns zero on C) spanning exact solutions
:math:`z_j(w_s)` at a few weights :math:`w_s` (the *snapshots*), the Galerkin
approximation :math:`z_j \\approx Q y_j` solves the k x k system

.. math:: \\Big(\\sum_i w_i A_i\\Big) y_j = \\sum_i w_i b_{ij}, \\qquad
          A_i = Q^\\top H_i Q, \\quad b_{ij} = Q^\\top (g_i - H_i e_j),

and the error of demonstration j is

.. math:: \\mathrm{SSE}_j \\approx \\lVert Q y_j - d_j \\rVert^2
          = \\lVert y_j - Q^\\top d_j \\rVert^2 + \\lVert (I - QQ^\\top) d_j \\rVert^2,

with :math:`d_j` the demonstration's free entries. Since :math:`H(w)` is positive
definite on the free entries, :math:`Q y_j` is the best approximation of
:math:`z_j` in span(Q) in the energy norm of :math:`H(w)` (Cea's lemma); it is
exact wherever :math:`z_j(w)` lies in the span, in particular at every snapshot.
Building costs :math:`O(Tn k^2)`, an evaluation :math:`O(k^3)` independent of T.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.linalg import LinAlgError, cho_factor, cho_solve

from mccb.objective import CoordinateCost

__all__ = ["ReducedSSE"]


class ReducedSSE:
    """Galerkin reduced model of the demonstrations' reproduction SSE over the weights.

    Args:
        costs: The coordinate costs (the model's encoding).
        demos: (N, T, n) demonstrations; demonstration j is reproduced under its
            own points at ``nodes``.
        nodes: (m,) fixed node indices.
        rtol: Snapshot directions whose part outside the basis is smaller than
            ``rtol`` times their norm are dropped (they add nothing).

    Attributes:
        n_basis: k, the basis size.
        n_snapshots: Exact solutions added so far.
    """

    def __init__(self, costs: Sequence[CoordinateCost], demos: np.ndarray, nodes: np.ndarray,
                 rtol: float = 1e-9) -> None:
        demos = np.asarray(demos, dtype=float)
        J, T, n = demos.shape
        self._H = [c.H.tocsr() for c in costs]
        fixed_idx = (np.asarray(nodes, dtype=np.intp)[:, None] * n + np.arange(n)).reshape(-1)
        self._free = np.ones(T * n, dtype=bool)
        self._free[fixed_idx] = False
        flat = demos.reshape(J, T * n)
        E = np.zeros((T * n, J))
        E[fixed_idx] = flat[:, fixed_idx].T
        self._rhs = [c.g[:, None] - H @ E for c, H in zip(costs, self._H)]  # (Tn, J): g_i - H_i e_j
        self._d = (flat * self._free).T  # (Tn, J), zero on C
        self._dd = np.sum(self._d**2, axis=0)
        self._E = E
        self.rtol = float(rtol)
        C = len(self._H)
        self._Q = np.zeros((T * n, 0))
        self._A = np.zeros((C, 0, 0))
        self._B = np.zeros((C, 0, J))
        self._c = np.zeros((0, J))
        self.n_snapshots = 0

    @property
    def n_basis(self) -> int:
        return self._Q.shape[1]

    def add(self, X: np.ndarray) -> int:
        """Add exact reproductions X (J, T, n) of the demonstrations (one weight) to the basis.

        Returns the number of basis vectors added.
        """
        Z = np.asarray(X, dtype=float).reshape(X.shape[0], -1).T - self._E  # (Tn, J): z_j
        Z[~self._free] = 0.0
        norms = np.linalg.norm(Z, axis=0)
        Q = self._Q
        for _ in range(2):  # classical Gram-Schmidt, twice ("twice is enough")
            Z -= Q @ (Q.T @ Z)
        U, s, _ = np.linalg.svd(Z, full_matrices=False)
        keep = s > self.rtol * max(float(np.max(norms, initial=0.0)), np.finfo(float).tiny)
        new = U[:, keep]
        self.n_snapshots += X.shape[0]
        if new.shape[1] == 0:
            return 0
        new[~self._free] = 0.0
        k, m, C = Q.shape[1], new.shape[1], len(self._H)
        A = np.zeros((C, k + m, k + m))
        for i, H in enumerate(self._H):
            Hn = H @ new  # (Tn, m)
            A[i, :k, :k] = self._A[i]
            A[i, k:, :k] = Hn.T @ Q  # = new^T H_i Q (H_i symmetric)
            A[i, :k, k:] = A[i, k:, :k].T
            A[i, k:, k:] = new.T @ Hn
        self._A = A
        self._B = np.concatenate([self._B, np.stack([new.T @ r for r in self._rhs])], axis=1)
        self._c = np.concatenate([self._c, new.T @ self._d])
        self._out_of_span = np.maximum(self._dd - np.sum(self._c**2, axis=0), 0.0)  # |(I - QQ^T) d_j|^2
        self._Q = np.hstack([Q, new])
        return m

    def errors(self, weights: np.ndarray) -> np.ndarray:
        """(J,) approximate SSE of each demonstration's reproduction (inf where singular)."""
        w = np.asarray(weights, dtype=float)
        J = self._c.shape[1]
        if self.n_basis == 0:
            return self._dd.copy()
        M = np.tensordot(w, self._A, axes=1)
        R = np.tensordot(w, self._B, axes=1)
        try:
            Y = cho_solve(cho_factor(M, lower=True, check_finite=False), R, check_finite=False)
        except (LinAlgError, ValueError):
            return np.full(J, np.inf)
        return np.sum((Y - self._c) ** 2, axis=0) + self._out_of_span

    def error(self, weights: np.ndarray) -> float:
        """Approximate total SSE, :math:`\\sum_j \\mathrm{SSE}_j`."""
        return float(np.sum(self.errors(weights)))
