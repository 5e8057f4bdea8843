"""Bring raw demonstrations to a common time base (the paper's protocol, Sec. III-A, IV).

Raw demonstrations come with any number of samples. :func:`preprocess`

1. **resamples** each to ``n_nodes`` samples, linearly over its own sample index;
2. **aligns** each in time to a reference demonstration by dynamic time
   warping: on the optimal warping path, node i of the aligned demonstration
   is the mean of the demonstration's samples matched to node i of the
   reference (the paper: "if the raw demonstrations are of varying duration
   in time, we perform time alignment using dynamic time warping"). Up to
   :data:`~mccb.metrics.EXACT_DTW_NODES` nodes (the paper's 100 among them)
   the path is the exact DTW path; above, it is found coarse to fine
   (:func:`mccb.metrics.multiscale_dtw_ranges`, FastDTW's scheme), so
   preprocessing stays linear in ``n_nodes`` in time and memory. On the RAIL
   skills resampled to 1,000 and 3,000 nodes the multiscale path is the exact
   one (``scripts/bench_scale.py`` prints the check);
3. **smooths** each with a centred 5-point moving average. The ends are
   padded by point reflection, :math:`x(-k) = 2x(0) - x(k)`, so the average
   keeps the end points and straight ends where they are, instead of pulling
   the path inwards as zero padding or shrinking windows would.

Example
-------
>>> import numpy as np, mccb
>>> raw = [np.c_[np.linspace(0, 1, 50), np.linspace(0, 1, 50) ** 2],
...        np.c_[np.linspace(0, 1, 80), np.linspace(0, 1, 80) ** 2]]
>>> mccb.preprocess(raw, n_nodes=20).shape
(2, 20, 2)
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from mccb.exceptions import InvalidInputError
from mccb.metrics import DTW_RADIUS, multiscale_dtw_ranges
from mccb.validation import as_real_array, check_magnitude, check_memory, check_n_nodes

#: Bytes one node of one demonstration takes while preprocessing (measured: 7 LASA demonstrations at
#: 100,000 nodes take 330 MB), with headroom.
BYTES_PER_NODE = 800

__all__ = ["preprocess", "resample", "moving_average", "as_demonstrations"]


def as_demonstrations(demos: Sequence[np.ndarray] | np.ndarray, min_samples: int = 2) -> list[np.ndarray]:
    """Validate a list of (T_i, n) demonstrations; returns float copies."""
    if isinstance(demos, np.ndarray) and demos.ndim == 3:
        demos = list(demos)
    if isinstance(demos, (np.ndarray, str, bytes)) or not hasattr(demos, "__len__"):
        raise InvalidInputError("demonstrations must be a list of (T_i, n) arrays or an (N, T, n) array")
    out = []
    for j, D in enumerate(demos):
        D = as_real_array(D, f"demonstration {j}")
        if D.ndim != 2:
            raise InvalidInputError(f"demonstration {j} must be a (T, n) array, got shape {D.shape}")
        if D.shape[0] < min_samples:
            raise InvalidInputError(f"demonstration {j} has {D.shape[0]} samples; at least {min_samples} are needed")
        if not np.all(np.isfinite(D)):
            bad = np.argwhere(~np.isfinite(D))[0]
            raise InvalidInputError(f"demonstration {j} has a NaN or inf at sample {bad[0]}, axis {bad[1]}")
        out.append(check_magnitude(D, f"demonstration {j}"))
    if len(out) < 1:
        raise InvalidInputError("no demonstrations given")
    dims = {D.shape[1] for D in out}
    if len(dims) > 1:
        raise InvalidInputError(f"demonstrations differ in dimension: {sorted(dims)}")
    return out


def resample(X: np.ndarray, n_nodes: int) -> np.ndarray:
    """Linear resampling of a (T, n) trajectory to (n_nodes, n) over its sample index."""
    T = X.shape[0]
    s_old = np.linspace(0.0, 1.0, T)
    s_new = np.linspace(0.0, 1.0, n_nodes)
    return np.column_stack([np.interp(s_new, s_old, X[:, d]) for d in range(X.shape[1])])


def _aligned(reference: np.ndarray, Xs: np.ndarray, radius: int) -> np.ndarray:
    """Warp each of Xs (B, T, n) onto the time base of ``reference`` (T_ref, n)."""
    _, ranges = multiscale_dtw_ranges(reference, Xs, radius=radius)
    lengths = ranges[:, :, 1] - ranges[:, :, 0] + 1  # (B, T_ref) samples matched to each node
    out = np.empty((Xs.shape[0], len(reference), Xs.shape[2]))
    rows = np.arange(len(reference))
    for b in range(Xs.shape[0]):
        # the path's cells, row by row; each row's samples are one contiguous run
        ends = np.cumsum(lengths[b])
        cols = np.arange(ends[-1]) - np.repeat(ends - lengths[b] - ranges[b, :, 0], lengths[b])
        acc = np.zeros((len(reference), Xs.shape[2]))
        np.add.at(acc, np.repeat(rows, lengths[b]), Xs[b][cols])  # summed in path order, as before
        out[b] = acc / lengths[b][:, None].astype(float)
    return out


def moving_average(X: np.ndarray, window: int = 5) -> np.ndarray:
    """Centred moving average with point-reflected ends (keeps the end points)."""
    if window < 1 or window % 2 == 0:
        raise InvalidInputError(f"the smoothing window must be a positive odd number, got {window}")
    half = window // 2
    if half == 0 or len(X) < 2:
        return X.copy()
    half = min(half, len(X) - 1)
    padded = np.pad(X, ((half, half), (0, 0)), mode="reflect", reflect_type="odd")
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    return np.column_stack([np.convolve(padded[:, d], kernel, mode="valid") for d in range(X.shape[1])])


def preprocess(
    demos: Sequence[np.ndarray] | np.ndarray,
    n_nodes: int = 100,
    align: bool = True,
    smooth: bool = True,
    reference: int = 0,
    window: int = 5,
    radius: int = DTW_RADIUS,
) -> np.ndarray:
    """Resample, align and smooth demonstrations of any lengths.

    Args:
        demos: N arrays of shape (T_i, n).
        n_nodes: Number of nodes T of every output demonstration.
        align: Align each demonstration to ``demos[reference]`` by DTW.
        smooth: Apply the 5-point (``window``) moving average.
        reference: Index of the reference demonstration for alignment.
        window: Moving-average window (odd).
        radius: Search radius, in nodes, of the multiscale DTW used above
            :data:`~mccb.metrics.EXACT_DTW_NODES` nodes.

    Returns:
        An (N, n_nodes, n) array. The input arrays are not modified.

    Raises:
        InvalidInputError: NaN/inf, complex values, ragged lists, wrong shapes, mixed
            dimensions, fewer than two samples in a demonstration, n_nodes < 3 or above
            :data:`mccb.validation.MAX_NODES`, more memory than is available, a bad
            reference index or radius.
    """
    n_nodes = check_n_nodes(n_nodes)
    if isinstance(radius, (bool, np.bool_)) or int(radius) != radius or radius < 1:
        raise InvalidInputError(f"radius must be a positive integer, got {radius!r}")
    D = as_demonstrations(demos)
    check_memory(len(D) * (n_nodes + max(len(X) for X in D)) * BYTES_PER_NODE,
                 f"preprocessing {len(D)} demonstrations to {n_nodes} nodes")
    if not -len(D) <= reference < len(D):
        raise InvalidInputError(f"reference must index one of the {len(D)} demonstrations, got {reference}")
    R = [resample(X, n_nodes) for X in D]
    if align:
        ref = reference % len(R)
        others = [j for j in range(len(R)) if j != ref]
        if others:  # every pair in one pass over the reference's nodes
            warped = _aligned(R[ref], np.stack([R[j] for j in others]), int(radius))
            for j, X in zip(others, warped):
                R[j] = X
    if smooth:
        R = [moving_average(X, window) for X in R]
    return np.stack(R)
