"""GMR (eqs. 4-5) against numerical integration of the fitted joint density."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from mccb.gmr import GaussianMixtureRegression

#: numpy >= 2 names it trapezoid; numpy 1.26 (the lowest pyproject.toml allows) only trapz
trapezoid = getattr(np, "trapezoid", None) or np.trapz


def _data(seed=0):
    rng = np.random.default_rng(seed)
    t = np.tile(np.linspace(0, 1, 80), 5)
    y = np.sin(2 * np.pi * t) + 0.1 * rng.normal(size=t.size)
    return t, y[:, None]


def _joint_pdf(gmr, t, y):
    pts = np.column_stack([np.full_like(y, t), y])
    return sum(
        p * multivariate_normal(m, c).pdf(pts) for p, m, c in zip(gmr.priors_, gmr.means_, gmr.covariances_)
    )


def test_conditional_mean_matches_numerical_integration_of_the_joint_density():
    t, Y = _data()
    gmr = GaussianMixtureRegression(n_components=5).fit(t, Y)
    pred = gmr.predict(np.array([0.1, 0.37, 0.8]))
    ygrid = np.linspace(-6, 6, 20001)
    for i, tq in enumerate([0.1, 0.37, 0.8]):
        p = _joint_pdf(gmr, tq, ygrid)
        expected = trapezoid(ygrid * p, ygrid) / trapezoid(p, ygrid)
        assert pred.mean[i, 0] == pytest.approx(expected, abs=1e-6)


def test_single_component_variance_is_the_exact_conditional_variance():
    t, Y = _data(1)
    gmr = GaussianMixtureRegression(n_components=1, reg_covar=1e-9).fit(t, Y)
    pred = gmr.predict(np.array([0.5]))
    ygrid = np.linspace(-8, 8, 40001)
    p = _joint_pdf(gmr, 0.5, ygrid)
    p /= trapezoid(p, ygrid)
    mean = trapezoid(ygrid * p, ygrid)
    var = trapezoid((ygrid - mean) ** 2 * p, ygrid)
    assert pred.covariance[0, 0, 0] == pytest.approx(var, rel=1e-5)


def test_mean_tracks_the_data_and_covariances_are_positive_definite():
    t, Y = _data(2)
    gmr = GaussianMixtureRegression(n_components=5).fit(t, Y)
    tq = np.linspace(0, 1, 50)
    pred = gmr.predict(tq)
    assert np.max(np.abs(pred.mean[:, 0] - np.sin(2 * np.pi * tq))) < 0.15
    assert np.all(np.linalg.eigvalsh(pred.covariance) > 0)


def test_fit_is_deterministic():
    t, Y = _data(3)
    a = GaussianMixtureRegression(5, random_state=0).fit(t, Y).predict(t[:80])
    b = GaussianMixtureRegression(5, random_state=0).fit(t, Y).predict(t[:80])
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.covariance, b.covariance)


def test_identical_demonstrations_still_give_invertible_covariances():
    t = np.tile(np.linspace(0, 1, 40), 4)
    Y = np.column_stack([t, t**2])  # no variance across demonstrations at all
    pred = GaussianMixtureRegression(5).fit(t, Y).predict(np.linspace(0, 1, 40))
    assert np.all(np.linalg.eigvalsh(pred.covariance) > 0)


def test_too_many_components_for_the_time_steps_is_rejected():
    t = np.tile(np.linspace(0, 1, 3), 4)
    with pytest.raises(ValueError, match="distinct time steps"):
        GaussianMixtureRegression(5).fit(t, np.ones((12, 1)))
