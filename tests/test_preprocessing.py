"""Resampling, DTW alignment and smoothing of raw demonstrations."""

from __future__ import annotations

import numpy as np
import pytest

import mccb
from mccb.preprocessing import moving_average


def _curve(s):
    return np.c_[np.cos(np.pi * s), np.sin(np.pi * s)]


def test_shapes_and_inputs_untouched():
    raw = [_curve(np.linspace(0, 1, n)) for n in (50, 120, 333)]
    copies = [r.copy() for r in raw]
    D = mccb.preprocess(raw, n_nodes=40)
    assert D.shape == (3, 40, 2)
    for r, c in zip(raw, copies):
        np.testing.assert_array_equal(r, c)


def test_alignment_undoes_a_time_warp():
    s = np.linspace(0, 1, 200)
    ref = _curve(s)
    warped = _curve(s**2)  # same path, traversed slow then fast
    plain = mccb.preprocess([ref, warped], n_nodes=100, align=False, smooth=False)
    aligned = mccb.preprocess([ref, warped], n_nodes=100, align=True, smooth=False)
    before = np.max(np.linalg.norm(plain[1] - plain[0], axis=1))
    after = np.max(np.linalg.norm(aligned[1] - aligned[0], axis=1))
    assert before > 0.5
    assert after < 0.05


def test_smoothing_keeps_end_points_and_straight_lines():
    line = np.c_[np.linspace(0, 1, 30), np.linspace(2, -1, 30)]
    np.testing.assert_allclose(moving_average(line), line, atol=1e-12)
    rng = np.random.default_rng(0)
    noisy = _curve(np.linspace(0, 1, 60)) + 0.01 * rng.normal(size=(60, 2))
    smooth = moving_average(noisy)
    np.testing.assert_allclose(smooth[[0, -1]], noisy[[0, -1]], atol=1e-12)
    assert np.std(np.diff(smooth, 2, axis=0)) < np.std(np.diff(noisy, 2, axis=0))


def test_reference_is_left_in_place_when_not_smoothing():
    raw = [_curve(np.linspace(0, 1, 100)), _curve(np.linspace(0, 1, 100) ** 1.5)]
    D = mccb.preprocess(raw, n_nodes=100, align=True, smooth=False, reference=0)
    np.testing.assert_allclose(D[0], raw[0])


@pytest.mark.parametrize(
    "raw,kwargs,match",
    [
        ([np.array([[0.0, np.nan], [1.0, 1.0]])], {}, "NaN or inf"),
        ([np.zeros((10, 2)), np.zeros((10, 3))], {}, "dimension"),
        ([np.zeros(10)], {}, r"\(T, n\)"),
        ([np.zeros((1, 2))], {}, "samples"),
        ([np.zeros((10, 2))], {"n_nodes": 2}, "n_nodes"),
        ([np.zeros((10, 2))], {"reference": 3}, "reference"),
        ([], {}, "no demonstrations"),
    ],
)
def test_bad_input_is_rejected(raw, kwargs, match):
    with pytest.raises(ValueError, match=match):
        mccb.preprocess(raw, **kwargs)
