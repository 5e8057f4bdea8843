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
evaluation is one banded system with a right-hand side per demonstration; the
grid's are assembled and solved side by side (:class:`mccb.solvers.SystemBatch`,
:mod:`mccb.banded`), as are the pattern-search steps of many models searched at
once (:func:`search_alphas`, the default fit's leave-one-out models): at the
paper's 100 nodes a model's search of about 300 evaluations takes a few
milliseconds. A point the pattern search revisits (its reverse step, a clipped
step) is not solved again.

Long demonstrations (more than :data:`EXACT_SEARCH_UNKNOWNS` unknowns ``T n``):
a few hundred banded solves of 30,000 unknowns take seconds, so the same
search (grid, then pattern search) runs on a Galerkin reduced model of the
error (:class:`mccb.surrogate.ReducedSSE`), built from exact reproductions at
the points of the resolution-2 grid and the uniform point. The best
:data:`SURROGATE_REFINE` grid points of the surrogate are then evaluated
exactly, the surrogate's minimiser is added to the basis until it stops moving
(at most :data:`SURROGATE_ROUNDS` times), damped Gauss-Newton steps on the exact
sensitivities of the reproductions refine the best exact point
(:func:`_gauss_newton`), and an exact pattern search at step ``tolerance``
ends the search, so the result is an exact local minimum to ``tolerance``,
never worse than the screened grid points. The surrogate's minimiser can lie 0.1
to 0.2 from the exact one in a flat valley (RAIL pressing at 10,000 nodes), and
the exact pattern search that polished it at a fixed step of ``8 * tolerance``
took up to 4,600 exact solves (21.7 s for one model) to walk there; Gauss-Newton
gets there in a few steps, and the pattern searches of this path lengthen their
step along a walk (``max_step``). The paper's tables (100 nodes) use the exact
search, with the fixed step.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations, product
from typing import Callable, Generator, Sequence

import numpy as np

from mccb.exceptions import InfeasibleProblemError, InvalidInputError
from mccb.objective import CoordinateCost
from mccb.solvers import EqualitySolver, SystemBatch
from mccb.surrogate import ReducedSSE

__all__ = [
    "scaling_factors",
    "simplex_grid",
    "search_alpha",
    "search_alphas",
    "AlphaProblem",
    "AlphaSearchResult",
    "BalanceProblem",
    "BALANCES",
    "DEFAULT_BALANCE",
    "PAPER_BALANCE",
    "balance",
    "EXACT_SEARCH_UNKNOWNS",
    "SURROGATE_REFINE",
    "sensitivities",
]

#: Above this many unknowns (T n) the alpha search screens with a reduced model
#: (:class:`mccb.surrogate.ReducedSSE`); at or below it every point is solved exactly.
EXACT_SEARCH_UNKNOWNS = 6000
#: Grid points of the surrogate's ranking that are evaluated exactly.
SURROGATE_REFINE = 4
#: Most times the surrogate's minimiser is solved exactly and added to its basis before the exact polish.
SURROGATE_ROUNDS = 4
#: Longest pattern-search step of the long-demonstration path (a quarter of a simplex edge).
MAX_STEP = 0.25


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
    return _simplex_grid(int(n_coords), int(resolution)).copy()


@lru_cache(maxsize=8)
def _simplex_grid(n_coords: int, resolution: int) -> np.ndarray:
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
        n_evaluations: Exact objective evaluations made (banded solves).
        method: ``"exact"`` (every point solved) or ``"surrogate"`` (screened by
            a reduced model; ``grid_error`` is then the best exact error of the
            screened grid points).
        n_surrogate_evaluations: Evaluations of the reduced model.
    """

    alpha: np.ndarray
    error: float
    grid_error: float
    n_evaluations: int
    method: str = "exact"
    n_surrogate_evaluations: int = 0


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
    return search_alphas([AlphaProblem(solver, beta, demos, nodes)], resolution, tolerance)[0]


@dataclass(frozen=True)
class AlphaProblem:
    """One model's alpha search (:func:`search_alphas`): the arguments of :func:`search_alpha`."""

    solver: EqualitySolver
    beta: np.ndarray
    demos: np.ndarray
    nodes: np.ndarray


def search_alphas(problems: Sequence[AlphaProblem], resolution: int = 20,
                  tolerance: float = 1e-4) -> list[AlphaSearchResult]:
    """:func:`search_alpha` for many models at once (the default fit's leave-one-out models).

    Each model's search is exactly its own (the same points evaluated in the same order, to the
    same numbers); the exact searches only share their banded solves: each grid is solved in one
    batch, and the pattern searches advance side by side, the next point of each solved together
    (:class:`mccb.solvers.SystemBatch`). Long demonstrations (more than
    :data:`EXACT_SEARCH_UNKNOWNS` unknowns) take the surrogate path, one model at a time.
    """
    results: list[AlphaSearchResult | None] = [None] * len(problems)
    errors = [_ExactError(p.solver, np.asarray(p.beta, dtype=float), p.demos, p.nodes) for p in problems]
    small = [i for i, p in enumerate(problems) if p.solver.n_nodes * p.solver.n_dims <= EXACT_SEARCH_UNKNOWNS]
    groups: dict[tuple, list[int]] = {}  # models whose systems can be solved together
    for i in small:
        p = problems[i]
        key = (np.asarray(p.nodes).tobytes(), p.demos.shape, p.solver.bandwidth)
        groups.setdefault(key, []).append(i)
    for idx in groups.values():
        shared = _SharedSystems(SystemBatch([problems[i].solver for i in idx], problems[idx[0]].nodes,
                                            [errors[i].values for i in idx], [problems[i].demos for i in idx]),
                                np.stack([errors[i].beta for i in idx]))
        for k, i in enumerate(idx):
            errors[i].systems, errors[i].index = shared, k
    starts: list[tuple[int, np.ndarray, float]] = []  # (model, grid minimiser, its error)
    for i, (p, error) in enumerate(zip(problems, errors)):
        # The grid, plus the alpha of uniform weighting (alpha ∝ beta), so the
        # result is never worse than the paper's "uniform" baseline either.
        grid = np.vstack([simplex_grid(len(error.beta), resolution), error.beta / error.beta.sum()])
        if i not in small:
            results[i] = _surrogate_search(error, grid, resolution, tolerance)
            continue
        grid_errors = error.many(grid)
        best = int(np.argmin(grid_errors))
        starts.append((i, grid[best].copy(), float(grid_errors[best])))
    searches = [_pattern_steps(alpha, e, 0.5 / resolution, tolerance) for _, alpha, e in starts]
    for (i, _, grid_error), (alpha, best_error) in zip(starts, _run_side_by_side(searches,
                                                                               [errors[i] for i, _, _ in starts])):
        results[i] = AlphaSearchResult(alpha=alpha, error=best_error, grid_error=grid_error,
                                       n_evaluations=errors[i].n_solved)
    return results  # type: ignore[return-value]


@dataclass(frozen=True)
class _SharedSystems:
    """The systems of models whose exact searches run together, and their betas by index."""

    batch: SystemBatch
    betas: np.ndarray


class _ExactError:
    """The demonstrations' total reproduction SSE at alpha (eq. 19), each alpha solved once.

    ``error(alpha, learn=f)`` (the long-demonstration path, on the solver's cached LAPACK
    factorisations) also hands a newly solved (N, T, n) reproduction to ``f``; :meth:`many` and
    :func:`_solve_errors` (the exact search) solve by :class:`mccb.solvers.SystemBatch`.
    """

    def __init__(self, solver: EqualitySolver, beta: np.ndarray, demos: np.ndarray, nodes: np.ndarray) -> None:
        self.solver, self.beta, self.demos, self.nodes = solver, beta, demos, nodes
        self.values = demos[:, nodes, :]
        self.systems: _SharedSystems | None = None  # the exact search's systems (model ``index`` of them)
        self.index = 0
        self._cache: dict[bytes, float] = {}

    @property
    def n_solved(self) -> int:
        return len(self._cache)

    def known(self, alpha: np.ndarray) -> float | None:
        """The error at alpha if it was solved already, else None."""
        return self._cache.get(np.asarray(alpha, dtype=float).tobytes())

    def many(self, alphas: np.ndarray) -> np.ndarray:
        """The errors at each row of ``alphas``, the new ones solved in one batch (:func:`_solve_errors`)."""
        keys = [np.asarray(a, dtype=float).tobytes() for a in alphas]
        new, seen = [], set(self._cache)
        for i, k in enumerate(keys):  # not solved yet, each once
            if k not in seen:
                seen.add(k)
                new.append(i)
        if new:  # (the batch keeps one block of systems at a time: its memory does not grow with their number)
            _solve_errors([self] * len(new), alphas[new])
        return np.array([self._cache[k] for k in keys])

    def __call__(self, alpha: np.ndarray, learn: Callable[[np.ndarray], object] | None = None) -> float:
        key = np.asarray(alpha, dtype=float).tobytes()
        if key not in self._cache:
            try:
                X = self.solver.solve(alpha / self.beta, self.nodes, self.values)
            except InfeasibleProblemError:
                self._cache[key] = np.inf
                return np.inf
            self._cache[key] = float(np.sum((X - self.demos) ** 2))
            if learn is not None:
                learn(X)
        return self._cache[key]


def _solve_errors(errors: Sequence[_ExactError], alphas: np.ndarray) -> np.ndarray:
    """The error of ``errors[g]`` at ``alphas[g]`` for each g, solved in one batch per
    :class:`~mccb.solvers.SystemBatch` and cached.

    Each error is summed in the compiled loop, in order of the entries, so it does not depend on
    what else is in the batch.
    """
    alphas = np.asarray(alphas, dtype=float)
    sse = np.empty(len(errors))
    groups: dict[int, list[int]] = {}
    for g, e in enumerate(errors):
        if e.systems is None:
            e.systems = _SharedSystems(SystemBatch([e.solver], e.nodes, [e.values], [e.demos]), e.beta[None])
            e.index = 0
        groups.setdefault(id(e.systems), []).append(g)
    for idx in groups.values():
        first = errors[idx[0]]
        shared = first.systems
        if all(errors[g] is first for g in idx):
            owner, beta = np.full(len(idx), first.index, dtype=np.intp), first.beta
        else:
            owner = np.array([errors[g].index for g in idx], dtype=np.intp)
            beta = shared.betas[owner]
        part, ok = shared.batch.squared_errors(owner, alphas[idx] / beta)
        sse[idx] = np.where(ok, part, np.inf)
    for e, a, v in zip(errors, alphas, sse):
        e._cache[a.tobytes()] = float(v)
    return sse


def _run_side_by_side(searches: Sequence[Generator[np.ndarray, float, tuple[np.ndarray, float]]],
                      errors: Sequence[_ExactError]) -> list[tuple[np.ndarray, float]]:
    """Run pattern searches (:func:`_pattern_steps`) side by side: each round, the next point of
    every unfinished search, those not solved yet solved in one batch (:func:`_solve_errors`).
    Returns each search's result."""
    results: list[tuple[np.ndarray, float] | None] = [None] * len(searches)
    pending: dict[int, np.ndarray] = {}
    for i, search in enumerate(searches):
        pending[i] = next(search)
    while pending:
        values = {i: errors[i].known(a) for i, a in pending.items()}
        new = [i for i, v in values.items() if v is None]
        if new:
            for i, v in zip(new, _solve_errors([errors[i] for i in new], np.stack([pending[i] for i in new]))):
                values[i] = float(v)
        for i in list(pending):
            try:
                pending[i] = searches[i].send(values[i])
            except StopIteration as stop:
                results[i] = stop.value
                del pending[i]
    return results  # type: ignore[return-value]


def _simplex_qp(alpha: np.ndarray, b: np.ndarray, G: np.ndarray) -> np.ndarray:
    """argmin of :math:`2 b^\\top \\Delta + \\Delta^\\top G \\Delta` over :math:`\\alpha + \\Delta` on the simplex
    (G symmetric positive definite): every face of the simplex solved exactly, the best kept."""
    C = len(alpha)
    best, best_m = np.zeros(C), 0.0
    for size in range(1, C + 1):
        for free in combinations(range(C), size):
            F = list(free)
            zero = [k for k in range(C) if k not in free]
            # Delta_k = -alpha_k off the face; on it min 2 b_F' D + D' G_FF D + 2 D' G_FZ D_Z s.t. sum D = sum alpha_Z
            dz = -alpha[zero]
            rhs_b = b[F] + G[np.ix_(F, zero)] @ dz
            K = np.zeros((size + 1, size + 1))
            K[:size, :size] = 2 * G[np.ix_(F, F)]
            K[:size, size] = 1.0
            K[size, :size] = 1.0
            try:
                sol = np.linalg.solve(K, np.concatenate([-2 * rhs_b, [-dz.sum()]]))
            except np.linalg.LinAlgError:
                continue
            D = np.zeros(C)
            D[F], D[zero] = sol[:size], dz
            if np.any(alpha + D < -1e-15):
                continue
            m = 2 * b @ D + D @ G @ D
            if m < best_m:
                best, best_m = D, m
    return best


def sensitivities(solver: EqualitySolver, alpha: np.ndarray, beta: np.ndarray, nodes: np.ndarray,
                  X: np.ndarray) -> np.ndarray:
    """Derivatives of the reproductions X (J, T, n) at ``alpha`` (w = alpha / beta) with respect to alpha.

    Differentiating the reduced system :math:`H_{FF}(w)\\, z_j = (g(w) - H(w)\\, e_j)_F` (the fixed
    entries of :math:`x_j = e_j + z_j` do not move) gives

    .. math:: \\frac{\\partial x_j}{\\partial \\alpha_i} = \\frac{1}{\\beta_i}\\,
              H_{FF}^{-1} \\big(g_i - H_i x_j\\big)_F ,

    one banded solve with C J right-hand sides on the factorisation of the solve of X.

    Returns:
        (T n, C, J): ``S[:, i, j]`` the derivative of demonstration j's flattened reproduction.
    """
    J = X.shape[0]
    flat = X.reshape(J, -1).T  # (Tn, J)
    rhs = np.concatenate([(c.g[:, None] - c.H @ flat) / beta[i] for i, c in enumerate(solver.costs)], axis=1)
    return solver.solve_free(alpha / beta, nodes, rhs).reshape(flat.shape[0], len(beta), J)


def _gauss_newton(error: _ExactError, alpha: np.ndarray, fx: float, tolerance: float,
                  max_iter: int = 30) -> tuple[np.ndarray, float]:
    """Damped Gauss-Newton steps on the simplex from ``alpha``, on exact sensitivities.

    With :math:`S_{ij} = \\partial x_j / \\partial \\alpha_i` from :func:`sensitivities` (one banded
    solve on the factor of the exact evaluation), the error is modelled as
    :math:`\\mathrm{SSE} + 2 b^\\top\\Delta + \\Delta^\\top G \\Delta`,
    :math:`b_i = \\sum_j S_{ij}^\\top (x_j - d_j)`, :math:`G = \\sum_j S_j^\\top S_j` (Levenberg-Marquardt
    damped), minimised on the simplex exactly (:func:`_simplex_qp`). Stops when a step is
    shorter than ``tolerance / 4`` or its model decrease below 1e-12 of the error.
    """
    solver, beta, nodes, values, demos = error.solver, error.beta, error.nodes, error.values, error.demos
    J, T, n = demos.shape
    lm = 1e-3  # Levenberg-Marquardt damping, relative to G's diagonal
    X = None  # the reproductions at alpha, when its evaluation just computed them
    solved: list[np.ndarray] = []
    for _ in range(max_iter):
        if X is None:
            try:
                X = solver.solve(alpha / beta, nodes, values)  # factor cached by the evaluation of alpha
            except InfeasibleProblemError:
                break
        R = (X - demos).reshape(J, T * n).T  # (Tn, J), zero at the fixed entries
        S = sensitivities(solver, alpha, beta, nodes, X)
        b = np.einsum("kij,kj->i", S, R)
        G = np.einsum("kij,klj->il", S, S)
        while True:
            D = _simplex_qp(alpha, b, G + lm * np.diag(np.diag(G)))
            predicted = -(2 * b @ D + D @ G @ D)
            if np.max(np.abs(D)) < tolerance / 4 or predicted <= 1e-12 * fx:
                return alpha, fx
            y = np.clip(alpha + D, 0.0, None)
            y /= y.sum()
            solved.clear()
            fy = error(y, learn=solved.append)
            if fy < fx:
                alpha, fx, X = y, fy, (solved[0] if solved else None)
                lm = max(lm / 3, 1e-9)
                break
            lm *= 10
            if lm > 1e6:
                return alpha, fx
    return alpha, fx


def _surrogate_search(error: _ExactError, grid: np.ndarray, resolution: int, tolerance: float,
                      max_rounds: int = SURROGATE_ROUNDS) -> AlphaSearchResult:
    """The alpha search of :func:`search_alpha` on a reduced model, polished exactly (long demonstrations)."""
    beta = error.beta
    model = ReducedSSE(error.solver.costs, error.demos, error.nodes)
    n_surrogate = 0

    def exact_and_learn(alpha: np.ndarray) -> float:
        return error(alpha, learn=model.add)  # a new exact solution goes into the basis

    def surrogate(alpha: np.ndarray) -> float:
        nonlocal n_surrogate
        n_surrogate += 1
        return model.error(alpha / beta)

    for a in np.vstack([simplex_grid(len(beta), 2), beta / beta.sum()]):
        exact_and_learn(a)
    ranked = np.argsort([surrogate(a) for a in grid], kind="stable")[:SURROGATE_REFINE]
    exact = [error(grid[i]) for i in ranked]
    best = int(np.argmin(exact))
    alpha, best_error = grid[ranked[best]].copy(), float(exact[best])
    grid_error = best_error
    a_s = alpha
    for _ in range(max_rounds):
        a_new, _ = _pattern_search(surrogate, a_s, surrogate(a_s), 0.5 / resolution, tolerance, MAX_STEP)
        e_new = exact_and_learn(a_new)
        if e_new < best_error:
            alpha, best_error = a_new.copy(), e_new
        if np.max(np.abs(a_new - a_s)) <= tolerance:
            break
        a_s = a_new
    alpha, best_error = _gauss_newton(error, alpha, best_error, tolerance)
    alpha, best_error = _pattern_search(error, alpha, best_error, tolerance, tolerance, MAX_STEP)
    return AlphaSearchResult(alpha=alpha, error=best_error, grid_error=grid_error, n_evaluations=error.n_solved,
                             method="surrogate", n_surrogate_evaluations=n_surrogate)


def _pattern_search(
    f: Callable[[np.ndarray], float], x: np.ndarray, fx: float, step: float, tolerance: float,
    max_step: float | None = None,
) -> tuple[np.ndarray, float]:
    """Compass search on the simplex along the edge directions e_i - e_k (:func:`_pattern_steps`),
    evaluating f at each point it asks for."""
    search = _pattern_steps(x, fx, step, tolerance, max_step)
    try:
        y = next(search)
        while True:
            y = search.send(f(y))
    except StopIteration as stop:
        return stop.value


def _pattern_steps(
    x: np.ndarray, fx: float, step: float, tolerance: float, max_step: float | None = None,
) -> Generator[np.ndarray, float, tuple[np.ndarray, float]]:
    """Compass search on the simplex along the edge directions e_i - e_k, as a generator: it yields
    each point to evaluate, is sent its value, and returns (x, f(x)) (:func:`_pattern_search`
    drives one search; :func:`_run_side_by_side` many).

    A sweep tries every direction in turn, keeping each improving step; a sweep without one
    halves the step, and the search ends when the step falls below ``tolerance`` (no edge step
    of that length improves: a local minimum to ``tolerance``). With ``max_step``, two
    improving sweeps in a row double the step while it stays at most ``max_step`` (so every
    step is the first one times a power of two, and the last one tried is ``tolerance`` when
    the first is a power-of-two multiple of it): a walk of length L then
    costs :math:`O(\\log(L / \\text{step}))` sweeps instead of :math:`O(L / \\text{step})`
    (the long-demonstration path, where a walk of 0.2 at a step of 8e-4 took 4,600 exact
    solves; the paper's exact search at 100 nodes keeps the fixed step).
    """
    C = len(x)
    directions = [np.eye(C)[i] - np.eye(C)[k] for i in range(C) for k in range(C) if i != k]
    walking = False
    while step >= tolerance:
        improved = False
        for d in directions:
            y = x + step * d
            if y.min() < -1e-15:
                y = np.clip(y, 0.0, None)
                y /= y.sum()
            fy = yield y
            if fy < fx - 1e-15 * max(1.0, abs(fx)):
                x, fx, improved = y, fy, True
        if not improved:
            step *= 0.5
            walking = False
        elif max_step is not None and walking:  # the second improving sweep in a row: stride longer
            if 2.0 * step <= max_step:
                step *= 2.0
            walking = False
        else:
            walking = True
    return x, fx


# --------------------------------------------------------------------------
# Balancing objectives beyond the paper's (issue 11): alpha for new situations.
# --------------------------------------------------------------------------

#: Turns training demonstrations (N, T, n) into one cost per coordinate (the
#: model's own encoding, with its hyper-parameters fixed).
Encoder = Callable[[np.ndarray], Sequence[CoordinateCost]]


class BalanceProblem:
    """What an alpha selection may look at: the training demonstrations, nothing else.

    For demonstration j with its points :math:`P_x X = X_j^*` (start, goal and the
    via nodes) and weights :math:`w = \\alpha / \\beta`,

    * the *training error* is :math:`e_j(\\alpha) = \\mathrm{SSE}(X_r^j(\\alpha), X_d^j)`
      with :math:`X_r^j` from the encoding of all N demonstrations (eq. 19);
    * the *held-out error* is :math:`\\tilde e_j(\\alpha) = \\mathrm{SSE}(\\tilde X_r^j(\\alpha), X_d^j)`
      with :math:`\\tilde X_r^j` from the encoding of the N - 1 others and their own
      :math:`\\beta^{(-j)}` (eq. 18 on those N - 1): the error the method makes
      on a demonstration it has not seen, which is what a new scene asks of it.

    The leave-one-out encodings are built on first use (N extra GMM fits).

    Args:
        demos: (N, T, n) training demonstrations.
        nodes: (m,) constrained nodes (start, via nodes, goal).
        solver: Equality solver over the encoding of all N demonstrations.
        beta: (C,) scaling factors of that encoding.
        encoder: Encodes a subset of the demonstrations as the model does.
        resolution: Grid step 1 / resolution of :meth:`search`.
        tolerance: Smallest pattern-search step of :meth:`search`.
    """

    def __init__(
        self,
        demos: np.ndarray,
        nodes: np.ndarray,
        solver: EqualitySolver,
        beta: np.ndarray,
        encoder: Encoder,
        resolution: int = 20,
        tolerance: float = 1e-4,
    ) -> None:
        self.demos = np.asarray(demos, dtype=float)
        self.nodes = np.asarray(nodes, dtype=np.intp)
        self.solver = solver
        self.beta = np.asarray(beta, dtype=float)
        self.encoder = encoder
        self.resolution = int(resolution)
        self.tolerance = float(tolerance)
        self._folds: list[tuple[EqualitySolver, np.ndarray]] | None = None
        self._cache: dict[tuple[str, bytes], np.ndarray] = {}
        self._results: dict[str, AlphaSearchResult] = {}

    @property
    def n_demos(self) -> int:
        return self.demos.shape[0]

    @property
    def uniform_alpha(self) -> np.ndarray:
        """The alpha of uniform weights, :math:`\\alpha \\propto \\beta`."""
        return self.beta / self.beta.sum()

    @property
    def folds(self) -> list[tuple[EqualitySolver, np.ndarray]]:
        """(solver, beta) of the encoding without demonstration j, for each j."""
        if self._folds is None:
            if self.n_demos < 3:
                raise InvalidInputError(
                    f"a held-out balance needs at least 3 demonstrations (2 to encode, 1 to hold out), "
                    f"got {self.n_demos}; use weights='paper' or a fixed weighting"
                )
            folds = []
            for j in range(self.n_demos):
                rest = np.delete(self.demos, j, axis=0)
                costs = tuple(self.encoder(rest))
                folds.append((EqualitySolver(costs), scaling_factors(costs, rest)))
            self._folds = folds
        return self._folds

    def training_errors(self, alpha: np.ndarray) -> np.ndarray:
        """(N,) training errors :math:`e_j(\\alpha)` (inf where infeasible)."""
        key = ("train", np.asarray(alpha, dtype=float).tobytes())
        if key not in self._cache:
            try:
                X = self.solver.solve(alpha / self.beta, self.nodes, self.demos[:, self.nodes, :])
                e = np.sum((X - self.demos) ** 2, axis=(1, 2))
            except InfeasibleProblemError:
                e = np.full(self.n_demos, np.inf)
            self._cache[key] = e
        return self._cache[key]

    def held_out_errors(self, alpha: np.ndarray, same_weights: bool = False) -> np.ndarray:
        """(N,) held-out errors :math:`\\tilde e_j(\\alpha)` (inf where infeasible).

        With ``same_weights`` every fold uses the final weights
        :math:`w = \\alpha / \\beta` (this problem's beta) instead of
        :math:`\\alpha / \\beta^{(-j)}`.
        """
        key = ("held_out_w" if same_weights else "held_out", np.asarray(alpha, dtype=float).tobytes())
        if key not in self._cache:
            e = np.empty(self.n_demos)
            for j, (solver, beta) in enumerate(self.folds):
                try:
                    X = solver.solve(alpha / (self.beta if same_weights else beta), self.nodes,
                                     self.demos[j, self.nodes, :])
                    e[j] = np.sum((X - self.demos[j]) ** 2)
                except InfeasibleProblemError:
                    e[j] = np.inf
            self._cache[key] = e
        return self._cache[key]

    def result(self, name: str) -> AlphaSearchResult:
        """The alpha of balance ``name`` on this problem, computed once (balances build on each other)."""
        if name not in self._results:
            self._results[name] = BALANCES[name](self)
        return self._results[name]

    def search(self, f: Callable[[np.ndarray], float]) -> AlphaSearchResult:
        """Minimise f over the simplex: the grid, the uniform point, then pattern search."""
        count = 0

        def g(alpha: np.ndarray) -> float:
            nonlocal count
            count += 1
            return float(f(alpha))

        grid = np.vstack([simplex_grid(len(self.beta), self.resolution), self.uniform_alpha])
        errors = np.array([g(a) for a in grid])
        best = int(np.argmin(errors))
        alpha, best_error = grid[best].copy(), float(errors[best])
        grid_error = best_error
        alpha, best_error = _pattern_search(g, alpha, best_error, 0.5 / self.resolution, self.tolerance)
        return AlphaSearchResult(alpha=alpha, error=best_error, grid_error=grid_error, n_evaluations=count)


def _balance_paper(p: BalanceProblem) -> AlphaSearchResult:
    """The paper's balance, eq. (19): least total *training* SSE (:func:`search_alpha`)."""
    return search_alpha(p.solver, p.beta, p.demos, p.nodes, p.resolution, p.tolerance)


def _balance_cv(p: BalanceProblem) -> AlphaSearchResult:
    """Least total held-out SSE: :math:`\\min_\\alpha \\sum_j \\tilde e_j(\\alpha)`."""
    return p.search(lambda a: np.sum(p.held_out_errors(a)))


def _balance_cv_log(p: BalanceProblem) -> AlphaSearchResult:
    """Least geometric mean of the held-out SSEs: :math:`\\min_\\alpha \\sum_j \\log \\tilde e_j(\\alpha)`.

    A relative criterion: every held-out demonstration counts alike, however
    large its own error, so one hard demonstration cannot pull alpha alone.
    """
    return p.search(lambda a: np.sum(np.log(np.maximum(p.held_out_errors(a), 1e-300))))


def _balance_cv_w(p: BalanceProblem) -> AlphaSearchResult:
    """As ``"cv"``, every fold using the final weights :math:`w = \\alpha / \\beta`."""
    return p.search(lambda a: np.sum(p.held_out_errors(a, same_weights=True)))


def _balance_cv_log_w(p: BalanceProblem) -> AlphaSearchResult:
    """As ``"cv-log"``, every fold using the final weights :math:`w = \\alpha / \\beta`."""
    return p.search(lambda a: np.sum(np.log(np.maximum(p.held_out_errors(a, same_weights=True), 1e-300))))


def _balance_blend(p: BalanceProblem) -> AlphaSearchResult:
    """Half training, half held-out error, each relative to its value at uniform weights.

    .. math:: \\min_\\alpha \\tfrac12 \\frac{\\sum_j e_j(\\alpha)}{\\sum_j e_j(\\alpha_u)}
              + \\tfrac12 \\frac{\\sum_j \\tilde e_j(\\alpha)}{\\sum_j \\tilde e_j(\\alpha_u)},
              \\qquad \\alpha_u \\propto \\beta.
    """
    u = p.uniform_alpha
    e0 = max(float(np.sum(p.training_errors(u))), 1e-300)
    h0 = max(float(np.sum(p.held_out_errors(u))), 1e-300)
    return p.search(lambda a: 0.5 * np.sum(p.training_errors(a)) / e0 + 0.5 * np.sum(p.held_out_errors(a)) / h0)


def _shrink(p: BalanceProblem, alpha: np.ndarray) -> AlphaSearchResult:
    """Shrink alpha towards the uniform point by the held-out evidence for it.

    :math:`\\alpha_s = \\alpha_u + s\\,(\\alpha - \\alpha_u)`, with s the fraction of
    held-out demonstrations that ``alpha`` reproduces better than uniform
    weights do: no evidence, uniform weights; unanimous evidence, ``alpha``.
    """
    u = p.uniform_alpha
    s = float(np.mean(p.held_out_errors(alpha) < p.held_out_errors(u)))
    a = u + s * (alpha - u)
    a = np.clip(a, 0.0, None)
    a /= a.sum()
    return AlphaSearchResult(alpha=a, error=float(np.sum(p.held_out_errors(a))), grid_error=np.nan, n_evaluations=3)


def _balance_shrink_paper(p: BalanceProblem) -> AlphaSearchResult:
    """The paper's alpha, shrunk towards uniform weights by the held-out evidence (:func:`_shrink`)."""
    return _shrink(p, p.result("paper").alpha)


def _balance_shrink_cv(p: BalanceProblem) -> AlphaSearchResult:
    """The held-out alpha (``"cv"``), shrunk towards uniform weights by the evidence (:func:`_shrink`)."""
    return _shrink(p, p.result("cv").alpha)


def _balance_segment(p: BalanceProblem) -> AlphaSearchResult:
    """The best held-out point on the segment from uniform weights to the paper's alpha.

    :math:`\\alpha_s = \\alpha_u + s\\,(\\alpha_{paper} - \\alpha_u)`, s in {0, 0.05, ..., 1},
    the s of least total held-out SSE: the training fit proposes a direction,
    the held-out error decides how far to go.
    """
    u, a = p.uniform_alpha, p.result("paper").alpha
    steps = np.linspace(0.0, 1.0, p.resolution + 1)
    errors = [float(np.sum(p.held_out_errors(u + s * (a - u)))) for s in steps]
    best = int(np.argmin(errors))
    alpha = u + steps[best] * (a - u)
    return AlphaSearchResult(alpha=alpha, error=errors[best], grid_error=min(errors), n_evaluations=len(steps))


def _balance_bagged(p: BalanceProblem) -> AlphaSearchResult:
    """The mean of the paper's alphas learned on each leave-one-out subset (bagging).

    Averages out the fold-to-fold variation of the training-error minimiser.
    """
    alphas = []
    for j, (solver, beta) in enumerate(p.folds):
        rest = np.delete(p.demos, j, axis=0)
        alphas.append(search_alpha(solver, beta, rest, p.nodes, p.resolution, p.tolerance).alpha)
    a = np.mean(alphas, axis=0)
    a /= a.sum()
    return AlphaSearchResult(alpha=a, error=float(np.sum(p.held_out_errors(a))), grid_error=np.nan,
                             n_evaluations=len(alphas))


#: Balancing objectives by name: each maps a :class:`BalanceProblem` to its alpha.
BALANCES: dict[str, Callable[[BalanceProblem], AlphaSearchResult]] = {
    "paper": _balance_paper,
    "cv": _balance_cv,
    "cv-log": _balance_cv_log,
    "cv-w": _balance_cv_w,
    "cv-log-w": _balance_cv_log_w,
    "blend": _balance_blend,
    "shrink-paper": _balance_shrink_paper,
    "shrink-cv": _balance_shrink_cv,
    "segment": _balance_segment,
    "bagged": _balance_bagged,
}
#: The paper's training-error balance (eqs. 19-21).
PAPER_BALANCE = "paper"
#: The balance of ``MCCB(weights="auto")`` (alias ``"mccb"``): ``"ensemble"``, the mean
#: reproduction of the paper's MCCB over the leave-one-out subsets (:mod:`mccb.ensemble`),
#: at the GMM size those members cross-validate best (:mod:`mccb.components`).
#: It is not an alpha objective: its members (and the model's own alpha) use the paper's.
#: Measured by ``scripts/balance_study.py`` (nested leave-one-out on LASA and the three
#: RAIL skills), it has the lowest mean held-out SSE of every method on all four datasets
#: and a median below the paper's on each; none of the alpha objectives above beat the
#: paper's overall.
DEFAULT_BALANCE = "ensemble"


def balance(name: str, problem: BalanceProblem) -> AlphaSearchResult:
    """Run the balancing objective ``name`` (a key of :data:`BALANCES`, or ``"auto"``)."""
    key = DEFAULT_BALANCE if name == "auto" else name
    if key == "ensemble":  # mccb.ensemble: its members, and the model's own alpha, use the paper's balance
        key = PAPER_BALANCE
    if key not in BALANCES:
        raise InvalidInputError(f"unknown balance {name!r}; choose one of auto, ensemble, {', '.join(BALANCES)}")
    return problem.result(key)

