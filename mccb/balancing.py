"""Automated cost balancing (Section III-D).

The weights are :math:`w_i = \\alpha_i / \\beta_i` (eq. 17). The scaling factors
correct for the different magnitudes of the costs (eq. 18):

.. math:: \\beta_i = \\frac{\\sum_j J_i(X_d^j)}{\\sum_l \\sum_j J_l(X_d^j)}.

The preferential weights :math:`\\alpha` lie on the simplex and minimise the
reproduction error of the demonstrations under their own constraints
(eqs. 19-21):

.. math:: \\alpha = \\arg\\min_{\\alpha \\in \\Delta} \\sum_j
          \\mathrm{SSE}\\big(X_r^j(\\alpha), X_d^j\\big).

Departure from the original implementation: it ran one local SQP from a
random start, which can stop in a poor local minimum and differs from run to
run. :func:`search_alpha` is deterministic: it evaluates a regular grid on the
simplex (step ``1 / resolution``) and the alpha of uniform weights
(:math:`\\alpha \\propto \\beta`), then refines the best grid point by a
pattern search along the simplex edge directions :math:`e_i - e_k` with a
halving step. The result is never worse than the best grid point. Each
evaluation shares one banded factorisation across all demonstrations
(:class:`mccb.solvers.EqualitySolver`), so a few hundred evaluations take
well under a second.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product
from typing import Callable, Sequence

import numpy as np

from mccb.exceptions import InfeasibleProblemError
from mccb.objective import CoordinateCost
from mccb.solvers import EqualitySolver

__all__ = ["scaling_factors", "simplex_grid", "search_alpha", "AlphaSearchResult"]


def scaling_factors(costs: Sequence[CoordinateCost], demos: np.ndarray) -> np.ndarray:
    """The scaling factors beta of eq. (18) from the demonstrations' own costs.

    Args:
        costs: One cost per coordinate.
        demos: (N, T, n) demonstrations.

    Returns:
        (C,) factors in (0, 1] that sum to one.
    """
    totals = np.array([float(np.sum(c.value(demos))) for c in costs])
    totals = np.maximum(totals, np.finfo(float).tiny)
    return totals / totals.sum()


def simplex_grid(n_coords: int, resolution: int) -> np.ndarray:
    """All points of the simplex with coordinates in multiples of 1/resolution.

    There are :math:`\\binom{r + C - 1}{C - 1}` of them (231 for C = 3, r = 20).
    """
    points = [p for p in product(range(resolution + 1), repeat=n_coords - 1) if sum(p) <= resolution]
    grid = np.array([list(p) + [resolution - sum(p)] for p in points], dtype=float)
    return grid / resolution


@dataclass(frozen=True)
class AlphaSearchResult:
    """Outcome of :func:`search_alpha`.

    Attributes:
        alpha: (C,) the minimiser found.
        error: Total SSE of the reproductions at ``alpha``.
        grid_error: Best total SSE on the grid and the uniform-weights point
            (``error <= grid_error``).
        n_evaluations: Objective evaluations made.
    """

    alpha: np.ndarray
    error: float
    grid_error: float
    n_evaluations: int


def search_alpha(
    solver: EqualitySolver,
    beta: np.ndarray,
    demos: np.ndarray,
    nodes: np.ndarray,
    resolution: int = 20,
    tolerance: float = 1e-4,
) -> AlphaSearchResult:
    """Minimise the demonstrations' reproduction SSE over alpha on the simplex.

    Args:
        solver: Equality solver over the coordinate costs.
        beta: (C,) scaling factors.
        demos: (N, T, n) demonstrations; demonstration j is reproduced under
            its own points at ``nodes`` (start, goal and via nodes).
        nodes: (m,) constrained node indices.
        resolution: Grid step is ``1 / resolution``.
        tolerance: Smallest pattern-search step.
    """
    beta = np.asarray(beta, dtype=float)
    values = demos[:, nodes, :]
    count = 0

    def error(alpha: np.ndarray) -> float:
        nonlocal count
        count += 1
        try:
            X = solver.solve(alpha / beta, nodes, values)
        except InfeasibleProblemError:
            return np.inf
        return float(np.sum((X - demos) ** 2))

    # The grid, plus the alpha of uniform weighting (alpha ∝ beta), so the
    # result is never worse than the paper's "uniform" baseline either.
    grid = np.vstack([simplex_grid(len(beta), resolution), beta / beta.sum()])
    errors = np.array([error(a) for a in grid])
    best = int(np.argmin(errors))
    alpha, best_error = grid[best].copy(), float(errors[best])
    grid_error = best_error
    alpha, best_error = _pattern_search(error, alpha, best_error, 0.5 / resolution, tolerance)
    return AlphaSearchResult(alpha=alpha, error=best_error, grid_error=grid_error, n_evaluations=count)


def _pattern_search(
    f: Callable[[np.ndarray], float], x: np.ndarray, fx: float, step: float, tolerance: float
) -> tuple[np.ndarray, float]:
    """Compass search on the simplex along the edge directions e_i - e_k."""
    C = len(x)
    directions = [np.eye(C)[i] - np.eye(C)[k] for i in range(C) for k in range(C) if i != k]
    while step >= tolerance:
        improved = False
        for d in directions:
            y = x + step * d
            if np.any(y < -1e-15):
                y = np.clip(y, 0.0, None)
                y /= y.sum()
            fy = f(y)
            if fy < fx - 1e-15 * max(1.0, abs(fx)):
                x, fx, improved = y, fy, True
        if not improved:
            step *= 0.5
    return x, fx
