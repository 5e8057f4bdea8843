"""The Mahalanobis costs of eqs. (14)-(16) as sparse least-squares terms.

For one coordinate with operator :math:`A \\in \\mathbb{R}^{R \\times T}`, GMR means
:math:`\\hat y(r)` and covariances :math:`\\hat\\Sigma(r)`, the cost of a trajectory X is

.. math:: J(X) = (\\mathcal{A}\\,x - \\hat y)^\\top \\hat\\Sigma^{-1} (\\mathcal{A}\\,x - \\hat y),
          \\qquad \\mathcal{A} = A \\otimes I_n,\\ x = X(:),

with :math:`x` the node-major vectorisation (``X.reshape(-1)``, i.e. the paper's
"vertically stacking x(t)") and :math:`\\hat\\Sigma` block diagonal. Writing
:math:`\\hat\\Sigma(r) = C_r C_r^\\top` (Cholesky) and :math:`B = \\mathrm{blockdiag}(C_r^{-1})`,

.. math:: J(X) = \\lVert M x - m \\rVert^2, \\qquad M = B\\mathcal{A},\\ m = B \\hat y,

so the weighted sum :math:`\\sum_c w_c J_c` has Hessian :math:`2H`, with
:math:`H = \\sum_c w_c M_c^\\top M_c` banded: its half bandwidth is
:math:`(b+1)\\,n - 1` for an operator of half bandwidth b (Laplacian: b = 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from mccb.exceptions import InvalidInputError

__all__ = ["CoordinateCost", "block_diagonal", "MAX_WHITENED"]

#: Largest entry of a whitened cost (C^-1 and C^-1 mean): its square enters the Hessian.
MAX_WHITENED = 1e100


def block_diagonal(blocks: np.ndarray) -> sp.csr_matrix:
    """Sparse block-diagonal matrix of an (R, n, n) stack of blocks."""
    R, n, _ = blocks.shape
    indptr = np.arange(R + 1)
    indices = np.arange(R)
    return sp.bsr_matrix((blocks, indices, indptr), shape=(R * n, R * n)).tocsr()


@dataclass(frozen=True)
class CoordinateCost:
    """The cost :math:`J(X) = \\lVert M x - m \\rVert^2` of one coordinate.

    The solvers need :math:`H = M^\\top M` and :math:`g = M^\\top m`; they are formed directly
    from the operator's rows, :math:`H = \\sum_r (a_r a_r^\\top) \\otimes \\hat\\Sigma(r)^{-1}`,
    :math:`g = \\sum_r a_r \\otimes \\hat\\Sigma(r)^{-1} \\hat y(r)` (a_r row r of A), in LAPACK's
    lower band storage (:attr:`band`), without the sparse products (a model's three costs took
    7 ms so, a twentieth of a paper fit at 100 nodes). M, m and the sparse H are built on first use
    (the bounded and convex solvers, the surrogate).

    Attributes:
        name: Coordinate name.
        operator: (R, T) time-axis operator A.
        mean: (R, n) GMR means at the operator's rows.
        covariance: (R, n, n) GMR covariances at the operator's rows.
        whiten: (R, n, n) :math:`C_r^{-1}` with :math:`\\hat\\Sigma(r) = C_r C_r^\\top` (Cholesky).
        band: (b + 1, T n) H in lower band storage, ``band[i, j] = H[j + i, j]``, b its half bandwidth.
        g: (T n,) :math:`M^\\top m`.
    """

    name: str
    operator: sp.csr_matrix
    mean: np.ndarray
    covariance: np.ndarray
    whiten: np.ndarray = field(init=False, repr=False)
    band: np.ndarray = field(init=False, repr=False)
    g: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        R, n = self.mean.shape
        if self.operator.shape[0] != R or self.covariance.shape != (R, n, n):
            raise InvalidInputError(
                f"cost {self.name!r}: operator {self.operator.shape}, mean {self.mean.shape} and "
                f"covariance {self.covariance.shape} do not match"
            )
        try:
            chol = np.linalg.cholesky(self.covariance)
        except np.linalg.LinAlgError as exc:
            raise InvalidInputError(f"cost {self.name!r}: a GMR covariance is not positive definite") from exc
        with np.errstate(all="ignore"):
            whiten = np.linalg.inv(chol)  # (R, n, n), lower triangular
            m = np.einsum("rij,rj->ri", whiten, self.mean)
        # whitened values beyond 1e100 have squares (the Hessian) that overflow once weighted and summed
        bad = ~(np.abs(np.nan_to_num(whiten, nan=np.inf)) <= MAX_WHITENED).all(axis=(1, 2)) \
            | ~(np.abs(np.nan_to_num(m, nan=np.inf)) <= MAX_WHITENED).all(axis=1)
        if np.any(bad):
            r = int(np.flatnonzero(bad)[0])
            raise InvalidInputError(
                f"cost {self.name!r}: the GMR covariance at row {r} is degenerate (smallest variance "
                f"{float(np.min(np.linalg.eigvalsh(self.covariance[r]))):.3g}: its inverse overflows)")
        precision = np.swapaxes(whiten, 1, 2) @ whiten  # W_r' W_r = inv(Sigma_r)
        A = sp.coo_matrix(self.operator)
        row, col, val = A.row, A.col, A.data
        # every pair of non-zeros (r, t1), (r, t2) of a row with t1 >= t2 adds v1 v2 P_r to block (t1, t2)
        order = np.argsort(row, kind="stable")
        row, col, val = row[order], col[order], val[order]
        starts = np.searchsorted(row, np.arange(R))
        counts = np.diff(np.append(starts, len(row)))
        i, j = _pairs_within_rows(starts, counts)
        keep = col[i] >= col[j]
        i, j = i[keep], j[keep]
        T = self.operator.shape[1]
        p, q = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        offset = (col[i] - col[j])[:, None, None] * n + (p - q)[None]  # H[t1 n + p, t2 n + q]: band row
        lower = offset >= 0
        values = (val[i] * val[j])[:, None, None] * precision[row[i]]
        column = (col[j][:, None, None] * n + q[None]) + np.zeros_like(offset)
        width = int(offset[lower].max()) + 1 if lower.any() else 1
        band = np.bincount((offset[lower] * (T * n) + column[lower]), weights=values[lower],
                           minlength=width * T * n).reshape(width, T * n)
        g = np.zeros((T, n))
        np.add.at(g, col, val[:, None] * np.einsum("rij,rj->ri", precision, self.mean)[row])
        object.__setattr__(self, "whiten", whiten)
        object.__setattr__(self, "band", band)
        object.__setattr__(self, "g", g.reshape(-1))

    @cached_property
    def M(self) -> sp.csr_matrix:
        """:math:`M = \\mathrm{blockdiag}(C_r^{-1}) (A \\otimes I_n)`."""
        n = self.mean.shape[1]
        return (block_diagonal(self.whiten) @ sp.kron(self.operator, sp.identity(n), format="csr")).tocsr()

    @cached_property
    def m(self) -> np.ndarray:
        """:math:`m = \\mathrm{blockdiag}(C_r^{-1})\\, \\hat y`."""
        return np.einsum("rij,rj->ri", self.whiten, self.mean).reshape(-1)

    @cached_property
    def H(self) -> sp.csr_matrix:
        """H as a sparse symmetric matrix (from :attr:`band`)."""
        width, N = self.band.shape
        offsets = np.arange(width)
        diagonals = [self.band[o, :N - o] for o in offsets]
        lower = sp.diags(diagonals, -offsets, shape=(N, N), format="csr")
        upper = sp.diags(diagonals[1:], offsets[1:], shape=(N, N), format="csr")
        return (lower + upper).tocsr()

    @property
    def n_nodes(self) -> int:
        return self.operator.shape[1]

    @property
    def n_dims(self) -> int:
        return self.mean.shape[1]

    def value(self, X: np.ndarray) -> np.ndarray | float:
        """J(X) for a (T, n) trajectory, or a vector of costs for an (N, T, n) batch."""
        X = np.asarray(X, dtype=float)
        batch = X.reshape(-1, self.n_nodes, self.n_dims)
        AX = (self.operator @ batch.transpose(1, 0, 2).reshape(self.n_nodes, -1)).reshape(
            self.operator.shape[0], len(batch), self.n_dims)
        residual = np.einsum("rij,rbj->rbi", self.whiten, AX - self.mean[:, None, :])
        costs = np.einsum("rbi,rbi->b", residual, residual)
        return float(costs[0]) if X.ndim == 2 else costs


def _pairs_within_rows(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) of all ordered pairs of entries within each row (rows given by the
    start and count of their entries in a row-sorted list)."""
    rows = np.repeat(np.arange(len(counts)), counts ** 2)
    within = np.arange(len(rows)) - np.repeat(np.cumsum(counts ** 2) - counts ** 2, counts ** 2)
    c = counts[rows]
    return starts[rows] + within // c, starts[rows] + within % c
