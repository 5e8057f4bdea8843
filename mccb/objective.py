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

    Attributes:
        name: Coordinate name.
        operator: (R, T) time-axis operator A.
        mean: (R, n) GMR means at the operator's rows.
        covariance: (R, n, n) GMR covariances at the operator's rows.
    """

    name: str
    operator: sp.csr_matrix
    mean: np.ndarray
    covariance: np.ndarray
    M: sp.csr_matrix = field(init=False, repr=False)
    m: np.ndarray = field(init=False, repr=False)
    H: sp.csr_matrix = field(init=False, repr=False)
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
            m = np.einsum("rij,rj->ri", whiten, self.mean).reshape(-1)
        # whitened values beyond 1e100 have squares (the Hessian) that overflow once weighted and summed
        bad = ~(np.abs(np.nan_to_num(whiten, nan=np.inf)) <= MAX_WHITENED).all(axis=(1, 2)) \
            | ~(np.abs(np.nan_to_num(m.reshape(R, n), nan=np.inf)) <= MAX_WHITENED).all(axis=1)
        if np.any(bad):
            r = int(np.flatnonzero(bad)[0])
            raise InvalidInputError(
                f"cost {self.name!r}: the GMR covariance at row {r} is degenerate (smallest variance "
                f"{float(np.min(np.linalg.eigvalsh(self.covariance[r]))):.3g}: its inverse overflows)")
        B = block_diagonal(whiten)
        M = (B @ sp.kron(self.operator, sp.identity(n), format="csr")).tocsr()
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "m", m)
        object.__setattr__(self, "H", (M.T @ M).tocsr())
        object.__setattr__(self, "g", M.T @ m)

    @property
    def n_nodes(self) -> int:
        return self.operator.shape[1]

    @property
    def n_dims(self) -> int:
        return self.mean.shape[1]

    def value(self, X: np.ndarray) -> np.ndarray | float:
        """J(X) for a (T, n) trajectory, or a vector of costs for an (N, T, n) batch."""
        X = np.asarray(X, dtype=float)
        batch = X.reshape(-1, self.n_nodes * self.n_dims).T  # (nT, N)
        residual = self.M @ batch - self.m[:, None]
        costs = np.einsum("ij,ij->j", residual, residual)
        return float(costs[0]) if X.ndim == 2 else costs
