"""fit pins numerical libraries to one thread, restores them afterwards, and is reproducible."""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_info

import mccb
import mccb.gmr
from mccb.threads import single_threaded


def _threads() -> list[int]:
    return [pool["num_threads"] for pool in threadpool_info()]


def test_fit_runs_single_threaded_and_restores_the_pools(synthetic_demos, monkeypatch):
    seen: list[list[int]] = []
    original = mccb.gmr.fit_mixtures

    def recording_em(*args, **kwargs):  # every GMM fit (a batch of a model's coordinates) goes through it
        seen.append(_threads())
        return original(*args, **kwargs)

    monkeypatch.setattr(mccb.gmr, "fit_mixtures", recording_em)
    before = _threads()
    mccb.MCCB(n_components=5, alpha_resolution=4).fit(synthetic_demos)  # the ensemble: its members too
    assert seen and all(all(n == 1 for n in pools) for pools in seen)
    assert _threads() == before


def test_single_threaded_restores_after_an_error():
    before = _threads()
    try:
        with single_threaded():
            assert all(n == 1 for n in _threads())
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    assert _threads() == before


def test_same_seed_same_results_at_long_horizons(picking_demos):
    raw = [np.asarray(d) for d in picking_demos]  # 100-node demonstrations, resampled up to 1,500
    D1 = mccb.preprocess(raw, n_nodes=1500)
    D2 = mccb.preprocess(raw, n_nodes=1500)
    np.testing.assert_array_equal(D1, D2)
    fits = [mccb.MCCB(weights="paper", random_state=3, alpha_resolution=6).fit(D1, via_nodes=[465, 970])
            for _ in range(2)]
    np.testing.assert_array_equal(fits[0].weights_, fits[1].weights_)
    start, goal = D1[2, 0], D1[2, -1]
    lower = np.full((1500, 3), -np.inf)
    lower[600:800, 2] = D1[2, 600:800, 2] + 0.01
    X = [m.reproduce(start, goal, {465: D1[2, 465]}, lower=lower, max_step=0.01) for m in fits]
    np.testing.assert_array_equal(X[0], X[1])
