"""The batched EM (mccb.mixture) against scikit-learn's GaussianMixture, fit for fit."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.mixture import GaussianMixture

from mccb.exceptions import InvalidInputError
from mccb.gmr import GaussianMixtureRegression, fit_regressions
from mccb.mixture import fit_mixtures


def _problem(seed: int, n_samples: int, d: int):
    """Samples of a curve in d - 1 dimensions over time, standardised, with a time-binned start."""
    rng = np.random.default_rng(seed)
    t = np.tile(np.linspace(0, 1, n_samples // 4), 4)
    Y = np.column_stack([np.sin((k + 1) * np.pi * t) + 0.05 * rng.normal(size=t.size) for k in range(d - 1)])
    Z = np.column_stack([t, Y])
    return (Z - Z.mean(0)) / Z.std(0)


def _init(Z, K):
    return GaussianMixtureRegression(K)._time_based_init(Z, K)


@pytest.mark.parametrize("K,d", [(1, 2), (4, 3), (8, 4)])
def test_batched_em_equals_scikit_learn_fit_for_fit(K, d):
    problems = [_problem(s, n, d) for s, n in ((0, 400), (1, 240), (2, 600))]  # padded to one batch
    inits = [_init(Z, K) for Z in problems]
    ours = fit_mixtures(problems, np.stack([i["weights_init"] for i in inits]),
                        np.stack([i["means_init"] for i in inits]), np.stack([i["precisions_init"] for i in inits]),
                        reg_covar=1e-6, tol=1e-3, max_iter=200)
    for Z, init, fit in zip(problems, inits, ours):
        ref = GaussianMixture(K, covariance_type="full", reg_covar=1e-6, tol=1e-3, max_iter=200, **init).fit(Z)
        assert fit.n_iter == ref.n_iter_ and fit.converged == ref.converged_
        np.testing.assert_allclose(fit.weights, ref.weights_, rtol=0, atol=1e-10)
        np.testing.assert_allclose(fit.means, ref.means_, rtol=0, atol=1e-10)
        np.testing.assert_allclose(fit.covariances, ref.covariances_, rtol=0, atol=1e-10)


def test_iteration_cap_stops_unconverged_mixtures_like_scikit_learn():
    Z = _problem(3, 400, 3)
    init = _init(Z, 6)
    (fit,) = fit_mixtures([Z], init["weights_init"][None], init["means_init"][None],
                          init["precisions_init"][None], max_iter=2)
    ref = GaussianMixture(6, covariance_type="full", reg_covar=1e-6, max_iter=2, **init)
    with pytest.warns(Warning):  # scikit-learn's ConvergenceWarning
        ref.fit(Z)
    assert fit.n_iter == 2 and not fit.converged
    np.testing.assert_allclose(fit.means, ref.means_, atol=1e-10)


def test_regressions_fitted_together_equal_each_fitted_alone():
    rng = np.random.default_rng(5)
    t = np.tile(np.linspace(0, 1, 60), 3)
    Ys = [np.column_stack([np.cos(np.pi * t), t ** 2]) + 0.01 * rng.normal(size=(t.size, 2)) for _ in range(3)]
    together = fit_regressions([GaussianMixtureRegression(5) for _ in Ys], [t] * 3, Ys)
    for Y, g in zip(Ys, together):
        alone = GaussianMixtureRegression(5).fit(t, Y)
        np.testing.assert_allclose(g.predict(t).mean, alone.predict(t).mean, atol=1e-12)
        np.testing.assert_allclose(g.predict(t).covariance, alone.predict(t).covariance, atol=1e-12)


def test_collapsed_samples_raise_a_clear_error():
    Z = np.zeros((40, 2))
    Z[:, 0] = np.repeat([0.0, 1.0], 20)  # each component sees one repeated point
    with pytest.raises(InvalidInputError, match="not positive definite"):
        fit_mixtures([Z], np.full((1, 2), 0.5), np.array([[[0.0, 0.0], [1.0, 0.0]]]),
                     np.broadcast_to(np.eye(2), (1, 2, 2, 2)).copy(), reg_covar=0.0)


def test_inconsistent_shapes_are_rejected():
    Z = _problem(0, 80, 2)
    with pytest.raises(InvalidInputError, match="must agree"):
        fit_mixtures([Z], np.full((1, 3), 1 / 3), np.zeros((1, 2, 2)), np.zeros((1, 3, 2, 2)))


def test_kmeans_start_equals_scikit_learns_default_fit():
    """init="kmeans" is scikit-learn's default start (one seeded k-means fit, then an M-step);
    on already standardised samples the GMR's parameters are those of GaussianMixture's fit."""
    Z = _problem(4, 400, 3)
    Z = (Z - Z.mean(0)) / Z.std(0)
    gmr = GaussianMixtureRegression(5, init="kmeans", random_state=3).fit(Z[:, 0], Z[:, 1:])
    ref = GaussianMixture(5, covariance_type="full", reg_covar=1e-6, max_iter=200, random_state=3).fit(Z)
    assert gmr.n_iter_ == ref.n_iter_
    np.testing.assert_allclose(gmr.priors_, ref.weights_, atol=1e-8)
    np.testing.assert_allclose(gmr.means_, ref.means_, atol=1e-8)
    np.testing.assert_allclose(gmr.covariances_, ref.covariances_, atol=1e-8)
