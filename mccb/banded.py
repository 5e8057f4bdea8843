"""Many small banded symmetric positive definite systems, assembled, factorised and solved at once.

The alpha search (:mod:`mccb.balancing`) solves the reduced system of eq. (12)
(:class:`mccb.solvers.EqualitySolver`) for a few hundred weight vectors per model,
and the default fit for some thirty models: at 100 nodes about 10,000 systems of
T n = 200 to 300 unknowns, half bandwidth 5 to 8, with one right-hand side per
demonstration. LAPACK's ``dpbtrf``/``dpbtrs`` (scipy) take 24 us and 12 us per
right-hand side for one such system on the development machine: the band is so narrow
that the time goes to the BLAS call per column, not to arithmetic. :func:`cholesky_solve`
runs the same algorithm on G systems side by side, the systems the innermost (contiguous,
vectorised) axis, compiled by numba, and assembles each system from its weights on the way
(:math:`H(w) = \\sum_c w_c H_c`, the fixed entries' rows and columns replaced by
:math:`d\\,I`, see :mod:`mccb.solvers`): on RAIL picking's grid (G = 232, N = 300, 8 sub-diagonals,
5 right-hand sides) about a sixth of LAPACK's time per system (measured side by side by
``scripts/bench_core.py``'s breakdown; 30 us against 183 us on a loaded machine).

The arithmetic is LAPACK's, operation for operation: the factor is ``dpbtf2``'s (lower,
unblocked: the only path ``dpbtrf`` takes for fewer than 32 sub-diagonals), the solve
``dpbtrs``'s two ``dtbsv`` sweeps (an axpy per column forward, a dot product per column
backward). With a BLAS whose small-vector kernels do not fuse multiply-adds (OpenBLAS on
the development machine) the results equal scipy's bit for bit; the tests check them to
rounding.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["BLOCK", "solve_weighted", "sse_weighted"]

#: Systems processed together in the compiled loops: a block's band columns in use stay in cache.
BLOCK = 32


@numba.njit(cache=True, error_model="numpy")
def _assemble(stack: np.ndarray, owner: np.ndarray, weights: np.ndarray, g0: int, out: np.ndarray) -> None:
    """out[r, g] = sum_c stack[owner[g0 + g], r, c] weights[g0 + g, c], the terms added in order of c."""
    C = weights.shape[1]
    m = out.shape[1]
    w = np.ascontiguousarray(weights[g0:g0 + m].T)  # (C, m)
    shared = True
    for g in range(1, m):
        shared = shared and owner[g0 + g] == owner[g0]
    if shared:  # one model's systems (a grid): each band entry is read once, the weights vectorised
        s = owner[g0]
        for r in range(out.shape[0]):
            b = stack[s, r, 0]
            for g in range(m):
                out[r, g] = b * w[0, g]
            for c in range(1, C):
                b = stack[s, r, c]
                for g in range(m):
                    out[r, g] += b * w[c, g]
        return
    for r in range(out.shape[0]):
        for g in range(m):
            s = owner[g0 + g]
            acc = stack[s, r, 0] * w[0, g]
            for c in range(1, C):
                acc += stack[s, r, c] * w[c, g]
            out[r, g] = acc


@numba.njit(cache=True, error_model="numpy")
def _reduce(a: np.ndarray, x: np.ndarray, width: int, zero_rows: np.ndarray, fixed: np.ndarray,
            values: np.ndarray, owner: np.ndarray, g0: int) -> None:
    """The reduced system: the rows coupling to fixed entries zeroed, the fixed entries' diagonal
    d (the mean diagonal, 1 if that is zero) and right-hand side d v."""
    N = a.shape[0] // width
    n_rhs = x.shape[0] // N
    m = a.shape[1]
    d = np.zeros(m)
    for j in range(N):
        for g in range(m):
            d[g] += a[j * width, g]
    for g in range(m):
        d[g] /= N
        if d[g] == 0.0:
            d[g] = 1.0
    for r in zero_rows:
        for g in range(m):
            a[r, g] = 0.0
    for k in range(len(fixed)):
        f = fixed[k]
        for g in range(m):
            a[f * width, g] = d[g]
            for b in range(n_rhs):
                x[f * n_rhs + b, g] = d[g] * values[owner[g0 + g], k, b]


@numba.njit(cache=True, error_model="numpy")
def _factor_solve(a: np.ndarray, x: np.ndarray, width: int, good: np.ndarray) -> None:
    """LAPACK's dpbtf2 and dpbtrs on the m systems of a block (columns of a, x), in place.

    Indexed a[row, g] rather than through row views: a view costs reference counting, which
    at 8 sub-diagonals cost more than the arithmetic.
    """
    N = a.shape[0] // width
    n_rhs = x.shape[0] // N
    m = a.shape[1]
    kd = width - 1
    t = np.empty(m)
    good[:] = True
    # dpbtf2: column j scaled by 1 / sqrt(a_jj), then the trailing band updated (dsyr)
    for j in range(N):
        d = j * width
        for g in range(m):
            if not a[d, g] > 0.0:
                good[g] = False
        for g in range(m):
            a[d, g] = np.sqrt(a[d, g])
            t[g] = 1.0 / a[d, g]
        kn = min(kd, N - 1 - j)
        for i in range(1, kn + 1):
            for g in range(m):
                a[d + i, g] *= t[g]
        for k in range(kn):
            for i in range(k, kn):
                r = (j + 1 + k) * width + i - k
                for g in range(m):
                    a[r, g] += a[d + i + 1, g] * (-a[d + k + 1, g])
    # dtbsv, lower, no transpose: x_j /= l_jj, then x_{j+i} -= x_j l_{j+i,j}
    for j in range(N):
        d = j * width
        kn = min(kd, N - 1 - j)
        for b in range(n_rhs):
            r = j * n_rhs + b
            for g in range(m):
                x[r, g] /= a[d, g]
            for i in range(1, kn + 1):
                ri = (j + i) * n_rhs + b
                for g in range(m):
                    x[ri, g] += (-x[r, g]) * a[d + i, g]
    # dtbsv, lower, transposed: x_j = (x_j - sum_i l_{j+i,j} x_{j+i}) / l_jj
    for j in range(N - 1, -1, -1):
        d = j * width
        kn = min(kd, N - 1 - j)
        for b in range(n_rhs):
            for g in range(m):
                t[g] = 0.0
            for i in range(1, kn + 1):
                ri = (j + i) * n_rhs + b
                for g in range(m):
                    t[g] += a[d + i, g] * x[ri, g]
            r = j * n_rhs + b
            for g in range(m):
                x[r, g] = (x[r, g] - t[g]) / a[d, g]


@numba.njit(cache=True, error_model="numpy")
def _factor_solve_one(a: np.ndarray, x: np.ndarray, width: int) -> bool:
    """:func:`_factor_solve` for one system (a (N width,), x (N B,)): the same operations in the
    same order, without the loops over systems that cost more than the arithmetic for one."""
    N = a.shape[0] // width
    n_rhs = x.shape[0] // N
    kd = width - 1
    good = True
    for j in range(N):
        d = j * width
        if not a[d] > 0.0:
            good = False
        a[d] = np.sqrt(a[d])
        t = 1.0 / a[d]
        kn = min(kd, N - 1 - j)
        for i in range(1, kn + 1):
            a[d + i] *= t
        for k in range(kn):
            lk = -a[d + k + 1]
            r = (j + 1 + k) * width - k
            for i in range(k, kn):
                a[r + i] += a[d + i + 1] * lk
    for j in range(N):
        d = j * width
        kn = min(kd, N - 1 - j)
        for b in range(n_rhs):
            r = j * n_rhs + b
            x[r] /= a[d]
            xr = -x[r]
            for i in range(1, kn + 1):
                x[(j + i) * n_rhs + b] += xr * a[d + i]
    for j in range(N - 1, -1, -1):
        d = j * width
        kn = min(kd, N - 1 - j)
        for b in range(n_rhs):
            t = 0.0
            for i in range(1, kn + 1):
                t += a[d + i] * x[(j + i) * n_rhs + b]
            r = j * n_rhs + b
            x[r] = (x[r] - t) / a[d]
    return good


@numba.njit(cache=True, error_model="numpy")
def _solve_block(bands, parts, owner, weights, zero_rows, fixed, values, width, g0, ok):
    """Block g0's systems assembled, reduced, factorised and solved: returns their solutions."""
    m = min(BLOCK, weights.shape[0] - g0)
    a = np.empty((bands.shape[1], m))  # a block of systems, contiguous: its rows are vectorised loops
    x = np.empty((parts.shape[1], m))
    _assemble(bands, owner, weights, g0, a)
    _assemble(parts, owner, weights, g0, x)
    _reduce(a, x, width, zero_rows, fixed, values, owner, g0)
    if m == 1:
        a1, x1 = a[:, 0].copy(), x[:, 0].copy()
        ok[g0] = _factor_solve_one(a1, x1, width)
        x[:, 0] = x1
    else:
        _factor_solve(a, x, width, ok[g0:g0 + m])
    return x


@numba.njit(cache=True, error_model="numpy")
def _solve_blocks(bands, parts, owner, weights, zero_rows, fixed, values, width, out, ok) -> None:
    for g0 in range(0, weights.shape[0], BLOCK):
        x = _solve_block(bands, parts, owner, weights, zero_rows, fixed, values, width, g0, ok)
        out[:, g0:g0 + x.shape[1]] = x


@numba.njit(cache=True, error_model="numpy")
def _sse_blocks(systems, targets, sse, ok) -> None:
    """:func:`_solve_blocks`'s systems (``systems``: :func:`_arguments`' tuple), each solution's squared
    distance to its model's ``targets`` row into ``sse``."""
    bands, parts, owner, weights, zero_rows, fixed, values, width = systems
    for g0 in range(0, weights.shape[0], BLOCK):
        x = _solve_block(bands, parts, owner, weights, zero_rows, fixed, values, width, g0, ok)
        for g in range(x.shape[1]):
            t = targets[owner[g0 + g]]
            acc = 0.0
            for r in range(x.shape[0]):
                acc += (x[r, g] - t[r]) ** 2
            sse[g0 + g] = acc


def _arguments(bands, parts, owner, weights, zero_rows, fixed, values, width) -> tuple:
    return (np.ascontiguousarray(bands, dtype=float), np.ascontiguousarray(parts, dtype=float),
            np.ascontiguousarray(owner, dtype=np.intp), np.ascontiguousarray(weights, dtype=float),
            np.ascontiguousarray(zero_rows, dtype=np.intp), np.ascontiguousarray(fixed, dtype=np.intp),
            np.ascontiguousarray(values, dtype=float), int(width))


def solve_weighted(bands: np.ndarray, parts: np.ndarray, owner: np.ndarray, weights: np.ndarray,
                   zero_rows: np.ndarray, fixed: np.ndarray, values: np.ndarray, width: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Assemble and solve G reduced systems of eq. (12), each with B right-hand sides.

    System g is that of model ``owner[g]`` at ``weights[g]`` (C,):

    * its band, in LAPACK's lower storage transposed (row ``j * width + i`` holds
      :math:`H[j + i, j]`), is :math:`\\sum_c w_c` ``bands[owner[g], :, c]``;
    * its right-hand sides (row ``k * B + b`` the k-th entry of the b-th) are
      :math:`\\sum_c w_c` ``parts[owner[g], :, c]``;
    * the rows ``zero_rows`` of the band (the couplings to fixed entries) are zero, each fixed
      entry f has diagonal d (the band's mean diagonal, 1 if zero) and right-hand side
      ``d * values[owner[g], k, b]``.

    Each system's numbers are the same whatever else is in the batch.

    Args:
        bands: (S, T n width, C) the per-coordinate bands of each model.
        parts: (S, T n B, C) the per-coordinate right-hand sides of each model.
        owner: (G,) the model of each system.
        weights: (G, C) the weights of each system.
        zero_rows: Rows of the band storage zeroed.
        fixed: (k,) the fixed entries.
        values: (S, k, B) the fixed entries' values, per model and right-hand side.
        width: Sub-diagonals plus one.

    Returns:
        ``(x, ok)``: (T n B, G) solutions and (G,) whether each system is positive definite
        (its solution is meaningless where not, as for LAPACK's ``info > 0``).
    """
    G = len(weights)
    out = np.empty((np.shape(parts)[1], G))
    ok = np.empty(G, dtype=np.bool_)
    _solve_blocks(*_arguments(bands, parts, owner, weights, zero_rows, fixed, values, width), out, ok)
    return out, ok


def sse_weighted(bands: np.ndarray, parts: np.ndarray, owner: np.ndarray, weights: np.ndarray,
                 zero_rows: np.ndarray, fixed: np.ndarray, values: np.ndarray, width: int,
                 targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`solve_weighted`'s systems, but only each solution's squared distance to its model's
    ``targets`` (S, T n B) row (summed in order of the rows): (G,) sums and (G,) ``ok``."""
    G = len(weights)
    sse = np.empty(G)
    ok = np.empty(G, dtype=np.bool_)
    _sse_blocks(_arguments(bands, parts, owner, weights, zero_rows, fixed, values, width),
                np.ascontiguousarray(targets, dtype=float), sse, ok)
    return sse, ok
