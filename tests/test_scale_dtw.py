"""Linear-time DTW: the multiscale path against exact DTW, the alignment against an independent one."""

from __future__ import annotations

import numpy as np
import pytest
import similaritymeasures  # the test extra

import mccb
from mccb.metrics import EXACT_DTW_NODES, _accumulate, dtw_path, dtwd, multiscale_dtw_ranges
from mccb.preprocessing import resample
from scipy.spatial.distance import cdist


def _warped_curves(T: int, B: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A smooth 3-D reference and B copies traversed at other, random paces, with noise."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, T)

    def curve(u):
        return np.c_[np.cos(3 * u), np.sin(2 * u) + 0.3 * u, u**2]

    ref = curve(s)
    Ys = []
    for _ in range(B):
        a, b = rng.uniform(-0.25, 0.25, size=2)
        u = s + a * np.sin(np.pi * s) + b * np.sin(2 * np.pi * s) / 2  # monotone warp of [0, 1]
        Ys.append(curve(u) + 0.002 * rng.normal(size=(T, 3)))
    return ref, np.stack(Ys)


def _alignment_from_path(ref: np.ndarray, X: np.ndarray, path: np.ndarray) -> np.ndarray:
    out = np.zeros_like(ref)
    np.add.at(out, path[:, 0], X[path[:, 1]])
    return out / np.bincount(path[:, 0], minlength=len(ref))[:, None]


@pytest.mark.parametrize("T", [EXACT_DTW_NODES + 300, 1500])
def test_multiscale_path_is_the_exact_path(T):
    ref, Ys = _warped_curves(T, 3, seed=T)
    dist, ranges = multiscale_dtw_ranges(ref, Ys)
    for b in range(len(Ys)):
        path, exact = dtw_path(ref, Ys[b])  # full grid
        rows = np.repeat(np.arange(T), ranges[b, :, 1] - ranges[b, :, 0] + 1)
        cols = np.concatenate([np.arange(k, j + 1) for k, j in ranges[b]])
        np.testing.assert_array_equal(np.c_[rows, cols], path)
        assert dist[b] == pytest.approx(exact, rel=1e-12)


def test_multiscale_cost_is_never_below_exact_and_close_with_a_tiny_radius():
    ref, Ys = _warped_curves(900, 2, seed=3)
    dist, _ = multiscale_dtw_ranges(ref, Ys, radius=1)
    exact = np.array([dtwd(ref, Y) for Y in Ys])
    assert np.all(dist >= exact * (1 - 1e-12))  # a path inside a window costs at least the optimum
    assert np.all(dist <= exact * 1.05)


@pytest.mark.parametrize("shape", [(150, 150), (120, 170), (1, 40), (40, 1)])
def test_dtwd_matches_the_anti_diagonal_recursion(shape):
    rng = np.random.default_rng(sum(shape))
    X, Y = np.cumsum(rng.normal(size=(shape[0], 3)), 0), np.cumsum(rng.normal(size=(shape[1], 3)), 0)
    assert dtwd(X, Y) == pytest.approx(_accumulate(cdist(X, Y), np.add)[-1, -1], rel=1e-12)


def test_paper_alignment_equals_similaritymeasures_dtw():
    # 100 nodes (the paper's protocol): the exact DTW path; checked against an
    # independent DTW (similaritymeasures) and an independent averaging.
    rng = np.random.default_rng(0)
    raw = [_warped_curves(n, 1, seed=n)[1][0] for n in (80, 130, 210)]
    raw = [r + 0.01 * rng.normal(size=r.shape) for r in raw]
    D = mccb.preprocess(raw, n_nodes=100, smooth=False)
    ref = resample(raw[0], 100)
    for j in (1, 2):
        X = resample(raw[j], 100)
        _, acc = similaritymeasures.dtw(ref, X)
        expected = _alignment_from_path(ref, X, similaritymeasures.dtw_path(acc))
        np.testing.assert_allclose(D[j], expected, rtol=0, atol=1e-12)


def test_long_alignment_equals_exact_dtw_alignment():
    ref, Ys = _warped_curves(1200, 2, seed=1)
    D = mccb.preprocess([ref, *Ys], n_nodes=1200, smooth=False)
    for b, Y in enumerate(Ys):
        path, _ = dtw_path(ref, Y)
        np.testing.assert_allclose(D[b + 1], _alignment_from_path(ref, Y, path), rtol=0, atol=1e-12)


def test_preprocess_is_deterministic_and_rejects_a_bad_radius():
    ref, Ys = _warped_curves(700, 2, seed=2)
    a = mccb.preprocess([ref, *Ys], n_nodes=2000)
    b = mccb.preprocess([ref, *Ys], n_nodes=2000)
    np.testing.assert_array_equal(a, b)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="radius"):
            mccb.preprocess([ref, *Ys], n_nodes=500, radius=bad)


def test_multiscale_path_with_pauses_is_the_exact_path():
    # pauses make some rows' windows much wider than others: the row storage is reused
    # across chunks of different widths
    T = 2000
    ref, Ys = _warped_curves(T, 2, seed=5)
    idx = np.arange(T)
    for b, (at, length) in enumerate([(300, 250), (1200, 400)]):
        slow = np.concatenate([idx[:at], np.full(length, at), idx[at : T - length]])
        Ys[b] = Ys[b][slow]
    dist, ranges = multiscale_dtw_ranges(ref, Ys)
    assert np.max(ranges[:, :, 1] - ranges[:, :, 0]) > 100  # a long horizontal run
    for b in range(len(Ys)):
        path, exact = dtw_path(ref, Ys[b])
        rows = np.repeat(np.arange(T), ranges[b, :, 1] - ranges[b, :, 0] + 1)
        cols = np.concatenate([np.arange(k, j + 1) for k, j in ranges[b]])
        np.testing.assert_array_equal(np.c_[rows, cols], path)
        assert dist[b] == pytest.approx(exact, rel=1e-12)
