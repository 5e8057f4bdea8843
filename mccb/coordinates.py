"""Differential coordinates of a discrete trajectory (Section III-A of the paper).

A trajectory :math:`X = [x(1) \\cdots x(T)]^\\top \\in \\mathbb{R}^{T \\times n}` is
seen as a path graph. Each coordinate system is a *linear* operator
:math:`A \\in \\mathbb{R}^{R \\times T}` acting on the time axis, so the
trajectory in that coordinate is :math:`A X \\in \\mathbb{R}^{R \\times n}`:

* **Cartesian**: :math:`A = I_T`.
* **Tangent** (eq. 3): :math:`\\Gamma = G X` with the graph incidence matrix,
  :math:`\\gamma(t) = x(t+1) - x(t)`.
* **Laplacian** (eq. 1-2): :math:`\\Delta = L X` with the graph Laplacian,
  :math:`\\delta(t) = x(t) - \\tfrac12 (x(t-1) + x(t+1))` in the interior and
  :math:`\\delta(1) = x(1) - x(2)`, :math:`\\delta(T) = x(T) - x(T-1)` at the ends,
  as printed in eq. 2.

Boundary handling (a departure from the printed G): the last row of G in the
paper is :math:`[0 \\cdots 0\\ -1]`, i.e. :math:`\\gamma(T) = -x(T)`, which is not a
difference at all but a (negated) position. Kept, it puts a sample of the
order of the workspace size among samples of the order of one step into the
tangent GMM, which distorts the component that covers the end of the motion.
Under the goal constraint that every reproduction has, its cost is a
constant, so dropping it changes no reproduction but the GMM fit. We
therefore use the :math:`T-1` difference rows of G only. L is used as printed.

New coordinate systems are added by implementing :class:`Coordinate`: the
solver only ever needs ``operator(T)``.

Example
-------
>>> import numpy as np
>>> from mccb.coordinates import TANGENT
>>> X = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 1.0]])
>>> TANGENT.transform(X)
array([[1., 0.],
       [2., 1.]])
"""

from __future__ import annotations

from functools import lru_cache
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

from mccb.exceptions import InvalidInputError
from mccb.validation import is_integer

__all__ = [
    "Coordinate",
    "LinearCoordinate",
    "CARTESIAN",
    "TANGENT",
    "LAPLACIAN",
    "DEFAULT_COORDINATES",
    "incidence_matrix",
    "laplacian_matrix",
]


@runtime_checkable
class Coordinate(Protocol):
    """A coordinate system given by a linear operator on the time axis.

    Attributes:
        name: Short identifier (``"cartesian"``, ``"tangent"``, ...).
    """

    name: str

    def operator(self, n_nodes: int) -> sp.csr_matrix:
        """The (R, n_nodes) sparse matrix A, so the coordinate of X is A @ X."""
        ...


def incidence_matrix(n_nodes: int) -> sp.csr_matrix:
    """Graph incidence matrix G of a path graph, eq. (3), without its last row.

    Rows :math:`t = 1 \\ldots T-1` give :math:`\\gamma(t) = x(t+1) - x(t)`; see the
    module docstring for why the printed last row is dropped.

    Returns:
        A (T-1, T) CSR matrix.
    """
    _check_nodes(n_nodes, 2)
    T = n_nodes
    return sp.diags([-np.ones(T - 1), np.ones(T - 1)], [0, 1], shape=(T - 1, T), format="csr")


def laplacian_matrix(n_nodes: int) -> sp.csr_matrix:
    """Graph Laplacian L of a path graph with unit edge weights, eq. (2).

    Interior rows are :math:`[-\\tfrac12,\\ 1,\\ -\\tfrac12]`; the first row is
    :math:`[1, -1, 0, \\ldots]` and the last :math:`[\\ldots, 0, -1, 1]`, since an
    end node has a single neighbour (the umbrella operator of Lipman et al. 2004).

    Returns:
        A (T, T) CSR matrix.
    """
    _check_nodes(n_nodes, 3)
    T = n_nodes
    lower = np.full(T - 1, -0.5)
    upper = np.full(T - 1, -0.5)
    upper[0] = -1.0
    lower[-1] = -1.0
    return sp.diags([lower, np.ones(T), upper], [-1, 0, 1], shape=(T, T), format="csr")


class LinearCoordinate:
    """A :class:`Coordinate` given by a function that builds its operator.

    Operators are cached per number of nodes.

    Args:
        name: Identifier of the coordinate.
        builder: ``builder(n_nodes)`` returns the sparse operator.
        min_nodes: Fewest nodes the operator is defined for.
    """

    def __init__(self, name: str, builder, min_nodes: int = 1) -> None:
        self.name = name
        self.min_nodes = min_nodes
        self._operator = lru_cache(maxsize=32)(builder)

    def operator(self, n_nodes: int) -> sp.csr_matrix:
        _check_nodes(n_nodes, self.min_nodes, self.name)
        return self._operator(int(n_nodes))

    def transform(self, X: np.ndarray) -> np.ndarray:
        """The trajectory X of shape (T, n) in this coordinate, shape (R, n)."""
        X = np.asarray(X, dtype=float)
        if X.ndim != 2:
            raise InvalidInputError(f"a trajectory must be a (T, n) array, got shape {X.shape}")
        return np.asarray(self.operator(X.shape[0]) @ X)

    def __repr__(self) -> str:
        return f"LinearCoordinate({self.name!r})"


def _identity(n_nodes: int) -> sp.csr_matrix:
    return sp.identity(n_nodes, format="csr")


def _check_nodes(n_nodes: int, minimum: int, name: str = "operator") -> None:
    if not is_integer(n_nodes) or n_nodes < minimum:
        raise InvalidInputError(f"the {name} coordinate needs at least {minimum} nodes, got {n_nodes}")


CARTESIAN = LinearCoordinate("cartesian", _identity, min_nodes=1)
TANGENT = LinearCoordinate("tangent", incidence_matrix, min_nodes=2)
LAPLACIAN = LinearCoordinate("laplacian", laplacian_matrix, min_nodes=3)

#: The paper's three coordinates, in the order of the weight vectors.
DEFAULT_COORDINATES: tuple[LinearCoordinate, ...] = (CARTESIAN, TANGENT, LAPLACIAN)
