r"""Similarity metrics between trajectories.

The four metrics of Ravichandar et al. (ICRA 2019, Sec. IV) compare a
reproduction :math:`X` with a demonstration :math:`Y`, both given as arrays of
shape ``(T, n)``: one row per time step, one column per spatial dimension.

* :func:`sse` -- sum of squared errors; needs equal lengths, penalises spatial
  *and* temporal misalignment (kinematic metric).
* :func:`sea` -- swept error area (Khansari-Zadeh & Billard, 2014); 2-D only,
  equal lengths, kinematic metric.
* :func:`dtwd` -- dynamic time warping distance; lengths may differ, ignores
  timing (geometric metric, aggregate).
* :func:`frechet` -- discrete Fréchet distance; lengths may differ, ignores
  timing (geometric metric, worst case).

:func:`dtw_path` exposes the optimal warping path of :func:`dtwd`, which is
what time-aligning demonstrations needs.

Every function validates its inputs and raises
:class:`mccb.exceptions.InvalidInputError` (a :class:`ValueError`) for
non-finite values, wrong number of array dimensions, mismatched spatial
dimension, too few samples or (for :func:`sse` and :func:`sea`) unequal
lengths.

The DTW recursion of :func:`dtwd` and :func:`dtw_path` runs one vectorised
step per row of the grid (a cumulative sum and a cumulative minimum along the
row, see :func:`_windowed_dtw`), for any window of columns: the full grid
(exact DTW, :math:`O(T_X T_Y)` time, :math:`O(T_Y)` memory for the distance)
or the window around a coarse path (:func:`multiscale_dtw_ranges`, linear in
time and memory, used to align long demonstrations). :func:`frechet` is
vectorised along anti-diagonals of the ``(T_X, T_Y)`` grid: every cell on the
anti-diagonal :math:`i + j = k` depends only on the anti-diagonals
:math:`k - 1` and :math:`k - 2`, so each one is computed in a single NumPy
expression.
"""

from __future__ import annotations

from typing import Callable

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.distance import cdist

from mccb.exceptions import InvalidInputError

__all__ = ["dtw_path", "dtwd", "frechet", "multiscale_dtw_ranges", "sea", "sse"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


# ---------------------------------------------------------------------------
# Input validation
# ---------------------------------------------------------------------------
def _check_trajectory(X: ArrayLike, name: str, min_samples: int) -> FloatArray:
    """Return ``X`` as a finite float64 array of shape ``(T, n)``.

    Raises
    ------
    InvalidInputError
        If ``X`` is not numeric, not 2-D, has no column, has fewer than
        ``min_samples`` rows, or holds NaN or inf.
    """
    try:
        arr = np.asarray(X)
    except Exception as exc:  # ragged nested sequences, exotic objects
        raise InvalidInputError(f"{name} cannot be converted to an array: {exc}") from exc
    if arr.dtype.kind not in "biuf":
        raise InvalidInputError(
            f"{name} must hold real numbers, got an array of dtype {arr.dtype}."
        )
    if arr.ndim != 2:
        hint = " (for a 1-D signal use X.reshape(-1, 1))" if arr.ndim == 1 else ""
        raise InvalidInputError(
            f"{name} must be a 2-D array of shape (T, n), got ndim={arr.ndim} "
            f"with shape {arr.shape}{hint}."
        )
    if arr.shape[1] < 1:
        raise InvalidInputError(f"{name} must have at least one column, got shape {arr.shape}.")
    if arr.shape[0] < min_samples:
        raise InvalidInputError(
            f"{name} must have at least {min_samples} sample(s) (rows), got {arr.shape[0]}."
        )
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} contains NaN or infinite values.")
    return arr


def _check_pair(
    X: ArrayLike,
    Y: ArrayLike,
    *,
    min_samples: int = 1,
    same_length: bool = False,
    metric: str,
) -> tuple[FloatArray, FloatArray]:
    """Validate two trajectories that are compared with each other."""
    Xa = _check_trajectory(X, "X", min_samples)
    Ya = _check_trajectory(Y, "Y", min_samples)
    if Xa.shape[1] != Ya.shape[1]:
        raise InvalidInputError(
            f"X and Y must have the same spatial dimension, got X with {Xa.shape[1]} "
            f"and Y with {Ya.shape[1]} columns."
        )
    if same_length and Xa.shape[0] != Ya.shape[0]:
        raise InvalidInputError(
            f"{metric} needs X and Y of the same length, got {Xa.shape[0]} and "
            f"{Ya.shape[0]} samples; resample them first or use dtwd/frechet."
        )
    return Xa, Ya


# ---------------------------------------------------------------------------
# Time-aligned metrics
# ---------------------------------------------------------------------------
def sse(X: ArrayLike, Y: ArrayLike) -> float:
    r"""Sum of squared errors between two time-aligned trajectories.

    .. math::

        \mathrm{SSE}(X, Y) = \sum_{t=1}^{T} \lVert X(t) - Y(t) \rVert_2^2

    Parameters
    ----------
    X, Y : array-like of shape (T, n)
        Trajectories sampled at the same ``T`` time steps.

    Returns
    -------
    float
        The SSE, in squared units of the positions.

    Raises
    ------
    InvalidInputError
        If the inputs are not finite 2-D arrays of equal shape with ``T >= 1``.
    """
    Xa, Ya = _check_pair(X, Y, same_length=True, metric="sse")
    return float(np.sum((Xa - Ya) ** 2))


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """z-component of the cross product of stacked 2-D vectors (last axis)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _quad_areas(P0: FloatArray, P1: FloatArray, P2: FloatArray, P3: FloatArray) -> FloatArray:
    r"""Unsigned areas of the quadrilaterals ``P0 P1 P2 P3`` (rows are quads).

    A simple quadrilateral (convex or not) has the shoelace area
    :math:`\tfrac12 |(P_2 - P_0) \times (P_3 - P_1)|`.  A self-intersecting
    one (a "bow-tie") is split at the crossing point :math:`Q` of its two
    crossing edges into two triangles whose *unsigned* areas are added; the
    shoelace formula would instead return the difference of the two (the two
    loops have opposite orientation).  The edges that can cross are the
    opposite pairs ``(P0P1, P2P3)`` and ``(P1P2, P3P0)``; a crossing is proper
    when each segment strictly separates the end points of the other.
    """
    area = 0.5 * np.abs(_cross(P2 - P0, P3 - P1))

    def orient(a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
        return np.sign(_cross(b - a, c - a))

    def proper_crossing(
        a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray
    ) -> NDArray[np.bool_]:
        # segments ab and cd cross at a single interior point
        return (orient(a, b, c) * orient(a, b, d) < 0) & (orient(c, d, a) * orient(c, d, b) < 0)

    def intersection(a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray) -> FloatArray:
        # a + s (b - a) = c + u (d - c)  =>  s = ((c - a) x (d - c)) / ((b - a) x (d - c))
        r, q = b - a, d - c
        s = _cross(c - a, q) / _cross(r, q)
        return a + s[:, None] * r

    def tri(a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
        return 0.5 * np.abs(_cross(b - a, c - a))

    # Case 1: edges P0P1 and P2P3 cross at Q -> loops P0 Q P3 and Q P1 P2.
    m = proper_crossing(P0, P1, P2, P3)
    if np.any(m):
        a, b, c, d = P0[m], P1[m], P2[m], P3[m]
        Q = intersection(a, b, c, d)
        area[m] = tri(a, Q, d) + tri(Q, b, c)
    # Case 2: edges P1P2 and P3P0 cross at Q -> loops P0 P1 Q and Q P2 P3.
    m = proper_crossing(P1, P2, P3, P0)
    if np.any(m):
        a, b, c, d = P0[m], P1[m], P2[m], P3[m]
        Q = intersection(b, c, d, a)
        area[m] = tri(a, b, Q) + tri(Q, c, d)
    return area


def sea(X: ArrayLike, Y: ArrayLike) -> float:
    r"""Swept error area between two time-aligned planar trajectories.

    Following Khansari-Zadeh & Billard (2014, "Learning control Lyapunov
    function to ensure stability of dynamical system-based robot reaching
    motions", Robot. Auton. Syst.), the swept error area is the sum of the
    areas of the quadrilaterals spanned by consecutive samples:

    .. math::

        \mathrm{SEA}(X, Y) = \sum_{t=1}^{T-1}
            \mathcal{A}\big(X(t),\, X(t+1),\, Y(t+1),\, Y(t)\big)

    where :math:`\mathcal{A}` is the area of the polygon with these vertices
    in this order.  For a simple quadrilateral :math:`\mathcal{A}` is the
    shoelace area

    .. math::

        \mathcal{A}(P_0, P_1, P_2, P_3) =
            \tfrac12 \big| (P_2 - P_0) \times (P_3 - P_1) \big| .

    **Self-intersecting quadrilaterals.**  When the two trajectories cross
    between ``t`` and ``t + 1`` (edge :math:`X(t)X(t+1)` crosses
    :math:`Y(t+1)Y(t)`), or move in opposite directions so that the connecting
    edges :math:`X(t+1)Y(t+1)` and :math:`Y(t)X(t)` cross, the quadrilateral
    is a bow-tie.  It is split at the crossing point :math:`Q` into its two
    triangles and their *unsigned* areas are added, e.g. for the first case
    :math:`\mathcal{A} = |\triangle X(t)\,Q\,Y(t)| + |\triangle Q\,X(t+1)\,Y(t+1)|`.
    The area is therefore never reduced by a signed cancellation, and it is
    zero only when the two swept segments coincide.

    Parameters
    ----------
    X, Y : array-like of shape (T, 2)
        Planar trajectories sampled at the same ``T >= 2`` time steps.

    Returns
    -------
    float
        The SEA, in squared units of the positions.

    Raises
    ------
    InvalidInputError
        If the inputs are not finite ``(T, 2)`` arrays of equal length with
        ``T >= 2``.
    """
    Xa, Ya = _check_pair(X, Y, min_samples=2, same_length=True, metric="sea")
    if Xa.shape[1] != 2:
        raise InvalidInputError(
            f"sea is defined for 2-D (planar) trajectories only, got {Xa.shape[1]} columns."
        )
    return float(np.sum(_quad_areas(Xa[:-1], Xa[1:], Ya[1:], Ya[:-1])))


# ---------------------------------------------------------------------------
# Fréchet recursion (anti-diagonal dynamic programming)
# ---------------------------------------------------------------------------
def _accumulate(
    C: FloatArray, combine: Callable[[FloatArray, FloatArray], FloatArray]
) -> FloatArray:
    r"""Fill the padded accumulated-cost table of a DTW-like recursion.

    Returns ``D`` of shape ``(n + 1, m + 1)`` with ``D[0, 0] = 0``, the rest of
    row 0 and column 0 equal to ``+inf``, and for ``i, j >= 1``

    .. math::

        D_{i,j} = \mathrm{combine}\big(C_{i-1,j-1},
                  \min(D_{i-1,j},\, D_{i,j-1},\, D_{i-1,j-1})\big).

    The table is filled one anti-diagonal ``i + j = k`` at a time.
    """
    n, m = C.shape
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for k in range(n + m - 1):  # k = i + j on the unpadded grid
        i = np.arange(max(0, k - m + 1), min(k, n - 1) + 1)
        j = k - i
        best = np.minimum(np.minimum(D[i, j + 1], D[i + 1, j]), D[i, j])
        D[i + 1, j + 1] = combine(C[i, j], best)
    return D


# ---------------------------------------------------------------------------
# Dynamic time warping: a row-wise recursion over a window of columns
# ---------------------------------------------------------------------------
#: Cells of local costs computed at once (bounds the working memory).
_COST_CELLS = 1 << 17


def _windowed_dtw(
    X: FloatArray, Ys: FloatArray, lo: IntArray, hi: IntArray, want_path: bool
) -> tuple[FloatArray, IntArray | None]:
    r"""DTW of ``X`` against each of ``Ys`` inside a window of columns per row.

    Row ``i`` of pair ``b`` may use the columns ``lo[b, i] <= j < hi[b, i]``
    (the full grid when ``lo = 0`` and ``hi = T_Y``). With
    :math:`a_j = c_{ij} + \min(D_{i-1,j}, D_{i-1,j-1})` the recursion
    :math:`D_{ij} = \min(a_j,\ c_{ij} + D_{i,j-1})` unrolls along the row into

    .. math:: D_{ij} = S_j + \min_{k \le j} (a_k - S_k), \qquad S_j = \sum_{l \le j} c_{il},

    a cumulative sum and a cumulative minimum: one vectorised step per row and
    all pairs at once, :math:`O(T_X W)` time for a window of width W and
    :math:`O(W)` memory for the distance (:math:`O(T_X W)` with the path).

    Returns:
        The (B,) distances and, if ``want_path``, the (B, T_X, 2) column range
        ``[k_i, j_i]`` of the optimal path in each row, with the tie-breaking
        of :func:`dtw_path`.
    """
    B, TY, _ = Ys.shape
    TX = X.shape[0]
    W = int(np.max(hi - lo))
    P = W + 2  # a stored row: inf, the W window cells, inf (cells outside any window read inf)
    ar = np.arange(W)
    # two rows of D in turn, row-major layouts (row, pair, column): per-row slices are contiguous
    Dall = np.full((2, B, P), np.inf)
    flat = Dall.reshape(-1)
    if want_path:  # what the backtrack needs, one bit per cell
        attained = np.empty((TX, B, W), dtype=bool)
        diag = np.empty((TX, B, W), dtype=bool)
    b_off = (np.arange(B) * P)[None, :, None]
    loT, hiT = lo.T, hi.T  # (TX, B)
    Yd = [np.ascontiguousarray(Ys[:, :, d]) for d in range(Ys.shape[2])]
    b_rows = np.arange(B)[None, :, None]
    chunk = max(1, min(64, _COST_CELLS // (B * W)))
    filled = [W, W]  # columns of each stored row that may hold finite values
    for i0 in range(0, TX, chunk):  # local costs, their row sums and gather indices, a chunk of rows at a time
        i1 = min(i0 + chunk, TX)
        Wc = int(np.max(hiT[i0:i1] - loT[i0:i1]))  # this chunk's widest window
        arc = ar[:Wc]
        cols = loT[i0:i1, :, None] + arc  # (rows, B, Wc)
        invalid = cols >= hiT[i0:i1, :, None]
        cols = np.minimum(cols, TY - 1)
        C = np.zeros(cols.shape)
        for d, Y in enumerate(Yd):
            e = Y[b_rows, cols]
            e -= X[i0:i1, d, None, None]
            e *= e
            C += e
        np.sqrt(C, out=C)
        C[invalid] = 0.0
        S = np.cumsum(C, axis=2)
        C[invalid] = np.inf  # no path through a cell outside the window
        S_out = S.copy()
        S_out[invalid] = np.inf
        # cell (i, j) reads row i-1 at j (up) and j - 1 (diagonal): stored column j - lo[i-1] + 1
        rows = np.arange(i0, i1)
        rel = (loT[i0:i1] - loT[np.maximum(rows - 1, 0)])[:, :, None] + arc
        base = b_off + (((rows - 1) % 2) * B * P)[:, None, None]
        up_at = base + np.minimum(rel + 1, P - 1)
        dg_at = base + np.minimum(rel, P - 1)
        for r in range(i1 - i0):
            i = i0 + r
            if i == 0:
                a = np.full((B, Wc), np.inf)
                a[:, 0] = C[0, :, 0]
                if want_path:
                    diag[0] = False
            else:
                up = flat.take(up_at[r])
                dg = flat.take(dg_at[r])
                if want_path:
                    np.less_equal(dg, up, out=diag[i, :, :Wc])  # the diagonal wins ties
                a = np.minimum(up, dg)
                a += C[r]
            v = a - S[r]
            m = np.minimum.accumulate(v, axis=1)
            buf = i % 2
            if filled[buf] > Wc:  # a wider row was stored here: its cells past this width must read inf
                Dall[buf, :, Wc + 1 :] = np.inf
            filled[buf] = Wc
            np.add(S_out[r], m, out=Dall[buf, :, 1 : Wc + 1])
            if want_path:
                np.less_equal(v, m, out=attained[i, :, :Wc])  # the running minimum is (re)attained at k
    b = np.arange(B)
    dist = Dall[(TX - 1) % 2, b, hi[:, -1] - lo[:, -1]]
    if not want_path:
        return dist, None
    # backtrack: the path enters row i at the last k <= j where the running minimum was attained
    ranges = np.empty((TX, B, 2), dtype=np.intp)
    j = hi[:, -1] - 1 - lo[:, -1]  # window position of the current cell
    rev = ar[::-1]
    for i in range(TX - 1, -1, -1):
        hit = attained[i] & (ar <= j[:, None])
        k = rev[np.argmax(hit[:, ::-1], axis=1)]
        ranges[i, :, 0] = k + loT[i]
        ranges[i, :, 1] = j + loT[i]
        if i:
            j = k + loT[i] - loT[i - 1] - diag[i, b, k]  # window position in row i - 1
    return dist, ranges.transpose(1, 0, 2)


def _full_window(TX: int, TY: int, B: int = 1) -> tuple[IntArray, IntArray]:
    return np.zeros((B, TX), dtype=np.intp), np.full((B, TX), TY, dtype=np.intp)


def _ranges_to_path(ranges: IntArray) -> IntArray:
    """(T_X, 2) column ranges of one path -> its (L, 2) index pairs."""
    lengths = ranges[:, 1] - ranges[:, 0] + 1
    rows = np.repeat(np.arange(len(ranges)), lengths)
    starts = np.repeat(ranges[:, 0] - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
    return np.column_stack([rows, starts + np.arange(len(rows))]).astype(np.intp)


def _coarsen(Z: FloatArray, factor: int) -> FloatArray:
    """Means of consecutive blocks of ``factor`` samples along axis -2 (last block partial)."""
    T = Z.shape[-2]
    edges = np.arange(0, T, factor)
    sums = np.add.reduceat(Z, edges, axis=-2)
    counts = np.diff(np.append(edges, T))
    return sums / counts[:, None]


def _project(ranges: IntArray, TX: int, TY: int, factor: int, radius: int) -> tuple[IntArray, IntArray]:
    """Window on the fine grid around a coarse path (FastDTW's projection and dilation)."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    coarse_row = np.arange(TX) // factor
    lo = ranges[:, coarse_row, 0] * factor
    hi = np.minimum((ranges[:, coarse_row, 1] + 1) * factor, TY)
    size = 2 * radius + 1
    lo = np.maximum(minimum_filter1d(lo, size, axis=1, mode="nearest") - radius, 0)
    hi = np.minimum(maximum_filter1d(hi, size, axis=1, mode="nearest") + radius, TY)
    return lo.astype(np.intp), hi.astype(np.intp)


#: Default search radius (fine nodes) of :func:`multiscale_dtw_ranges`. With it (and the
#: coarsening factor 8) the paths of the RAIL skills at 1,000 and 3,000 nodes are the exact
#: DTW paths (all 30 pairs); radii 4 and 16, factors 2 and 4 gave the same paths.
DTW_RADIUS = 8
#: Grids at most this long (in both directions) are solved exactly.
EXACT_DTW_NODES = 256


def multiscale_dtw_ranges(
    X: FloatArray,
    Ys: FloatArray,
    radius: int = DTW_RADIUS,
    factor: int = 8,
    exact_nodes: int = EXACT_DTW_NODES,
) -> tuple[FloatArray, IntArray]:
    r"""Warping paths of ``X`` against each of ``Ys`` (B, T_Y, n), coarse to fine.

    FastDTW's scheme (Salvador & Chan, 2007) with a coarsening ``factor``: both
    series are averaged over blocks of ``factor`` samples until they are at
    most ``exact_nodes`` long, DTW is solved exactly there, and each finer
    level is solved inside the coarse path projected onto it and dilated by
    ``radius`` nodes. Time and memory are :math:`O(T\,(f + \text{radius}))`:
    linear in T. The result equals exact DTW whenever the optimal path stays
    inside the windows, always when both lengths are at most ``exact_nodes``.

    Returns:
        (B,) path costs (upper bounds of the exact DTW distances) and
        (B, T_X, 2) the column range of each path in each row of X.
    """
    B, TY, _ = Ys.shape
    TX = X.shape[0]
    if max(TX, TY) <= exact_nodes or min(TX, TY) < 2 * factor:
        return _windowed_dtw(X, Ys, *_full_window(TX, TY, B), want_path=True)  # type: ignore[return-value]
    _, coarse = multiscale_dtw_ranges(_coarsen(X, factor), _coarsen(Ys, factor), radius, factor, exact_nodes)
    lo, hi = _project(coarse, TX, TY, factor, radius)
    return _windowed_dtw(X, Ys, lo, hi, want_path=True)  # type: ignore[return-value]


def dtw_path(X: ArrayLike, Y: ArrayLike) -> tuple[IntArray, float]:
    r"""Optimal dynamic time warping path and distance.

    The local cost is the Euclidean distance
    :math:`c(i, j) = \lVert X_i - Y_j \rVert_2` (not squared), and the
    accumulated cost follows the classic symmetric recursion (Sakoe & Chiba,
    1978; Senin, 2008) with steps ``(1, 0)``, ``(0, 1)`` and ``(1, 1)``:

    .. math::

        D(i, j) = c(i, j) + \min\{D(i-1, j),\ D(i, j-1),\ D(i-1, j-1)\},
        \qquad D(0, 0) = c(0, 0),

    with :math:`D = +\infty` outside the grid.  The DTW distance is
    :math:`D(T_X - 1, T_Y - 1)`, i.e. the sum of the local costs along the
    optimal path, without any normalisation by the path length.

    The path is recovered by backtracking from the last cell, moving each time
    to the predecessor with the smallest accumulated cost; ties are broken in
    favour of the diagonal step, then ``(i-1, j)``, then ``(i, j-1)``.

    Parameters
    ----------
    X : array-like of shape (T_X, n)
    Y : array-like of shape (T_Y, n)
        Trajectories with the same spatial dimension ``n``; the lengths may
        differ.

    Returns
    -------
    path : ndarray of shape (L, 2), dtype intp
        Index pairs ``(i, j)`` matching ``X[i]`` with ``Y[j]``, starting at
        ``(0, 0)`` and ending at ``(T_X - 1, T_Y - 1)``.  Both columns are
        non-decreasing and consecutive rows differ by one of the three steps,
        so ``max(T_X, T_Y) <= L <= T_X + T_Y - 1``.  ``X[path[:, 0]]`` and
        ``Y[path[:, 1]]`` are the two trajectories aligned in time.
    distance : float
        The DTW distance, equal to ``dtwd(X, Y)`` (to rounding) and to
        ``sum(norm(X[path[:, 0]] - Y[path[:, 1]], axis=1))``.

    Raises
    ------
    InvalidInputError
        If the inputs are not finite 2-D arrays with the same number of
        columns and at least one sample each.
    """
    Xa, Ya = _check_pair(X, Y, metric="dtw")
    dist, ranges = _windowed_dtw(Xa, Ya[None], *_full_window(len(Xa), len(Ya)), want_path=True)
    return _ranges_to_path(ranges[0]), float(dist[0])


def dtwd(X: ArrayLike, Y: ArrayLike) -> float:
    r"""Dynamic time warping distance with Euclidean local cost.

    .. math::

        \mathrm{DTWD}(X, Y) = \min_{\pi} \sum_{(i, j) \in \pi}
            \lVert X_i - Y_j \rVert_2

    over all warping paths :math:`\pi` from ``(0, 0)`` to
    ``(T_X - 1, T_Y - 1)`` with steps ``(1, 0)``, ``(0, 1)``, ``(1, 1)``.
    See :func:`dtw_path` for the recursion and for the path itself.  This is
    the same quantity as ``similaritymeasures.dtw(X, Y)[0]`` with its default
    ``metric="euclidean"``.

    Parameters
    ----------
    X : array-like of shape (T_X, n)
    Y : array-like of shape (T_Y, n)
        Trajectories with the same spatial dimension; lengths may differ.

    Returns
    -------
    float
        The DTW distance, in units of the positions.

    Raises
    ------
    InvalidInputError
        If the inputs are not finite 2-D arrays with the same number of
        columns and at least one sample each.
    """
    Xa, Ya = _check_pair(X, Y, metric="dtw")
    return float(_dtw_recursion(cdist(Xa, Ya, metric="euclidean")))


@numba.njit(cache=True)
def _dtw_recursion(C: FloatArray) -> float:
    """D(T_X - 1, T_Y - 1) of the DTW recursion :math:`D_{ij} = c_{ij} + \\min(D_{i-1,j}, D_{i,j-1},
    D_{i-1,j-1})` on the local costs C, row by row in a compiled loop (an evaluation scores every
    demonstration of every method: 2.8 ms at 100 x 100 vectorised by rows, a few tens of us so).
    The same value as :func:`dtw_path`'s to rounding (the sums run in a different order)."""
    n, m = C.shape
    row = np.empty(m)
    row[0] = C[0, 0]
    for j in range(1, m):
        row[j] = C[0, j] + row[j - 1]
    for i in range(1, n):
        diagonal = row[0]
        row[0] = C[i, 0] + row[0]
        for j in range(1, m):
            up = row[j]
            row[j] = C[i, j] + min(up, row[j - 1], diagonal)
            diagonal = up
    return row[m - 1]


def frechet(X: ArrayLike, Y: ArrayLike) -> float:
    r"""Discrete Fréchet distance (Eiter & Mannila, 1994).

    The coupling distance of the best monotone coupling of the two point
    sequences, computed by the recursion

    .. math::

        F(i, j) = \max\Big\{ \lVert X_i - Y_j \rVert_2,\
                  \min\{F(i-1, j),\ F(i, j-1),\ F(i-1, j-1)\} \Big\},
        \qquad F(0, 0) = \lVert X_0 - Y_0 \rVert_2,

    with :math:`F = +\infty` outside the grid; the distance is
    :math:`F(T_X - 1, T_Y - 1)`, i.e.
    :math:`\min_\pi \max_{(i,j) \in \pi} \lVert X_i - Y_j \rVert_2` over the
    same warping paths as DTW.

    Parameters
    ----------
    X : array-like of shape (T_X, n)
    Y : array-like of shape (T_Y, n)
        Trajectories with the same spatial dimension; lengths may differ.

    Returns
    -------
    float
        The discrete Fréchet distance, in units of the positions.

    Raises
    ------
    InvalidInputError
        If the inputs are not finite 2-D arrays with the same number of
        columns and at least one sample each.
    """
    Xa, Ya = _check_pair(X, Y, metric="frechet")
    return float(_frechet_recursion(cdist(Xa, Ya, metric="euclidean")))


@numba.njit(cache=True)
def _frechet_recursion(C: FloatArray) -> float:
    """F(T_X - 1, T_Y - 1) of :func:`frechet`'s recursion on the distances C, row by row.

    Only max and min: the same number as the anti-diagonal :func:`_accumulate` (C, np.maximum),
    bit for bit, in a compiled loop (an evaluation computes it for every demonstration and
    method; the vectorised anti-diagonals cost 4 ms at 100 x 100, half a LASA shape's scoring).
    """
    n, m = C.shape
    row = np.empty(m)
    row[0] = C[0, 0]
    for j in range(1, m):
        row[j] = max(C[0, j], row[j - 1])
    for i in range(1, n):
        diagonal = row[0]
        row[0] = max(C[i, 0], row[0])
        for j in range(1, m):
            up = row[j]
            row[j] = max(C[i, j], min(up, row[j - 1], diagonal))
            diagonal = up
    return row[m - 1]
