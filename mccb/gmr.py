"""Gaussian mixture regression over (time, coordinate) (Section III-B).

A GMM models the joint density of the time :math:`t` and a sample :math:`y` of
one coordinate system (a position, a tangent or a Laplacian vector)

.. math:: \\mathcal{P}(t, y) = \\sum_{k=1}^{K} \\pi^k\\,
          \\mathcal{N}\\!\\left([t; y];\\ \\mu^k, \\Sigma^k\\right),

and GMR reads the conditional density :math:`\\mathcal{P}(y \\mid t)` at every
time step (eqs. 4-5, 8-11):

.. math::
    h^k(t) &= \\frac{\\pi^k \\mathcal{N}(t; \\mu_t^k, \\Sigma_t^k)}
                   {\\sum_i \\pi^i \\mathcal{N}(t; \\mu_t^i, \\Sigma_t^i)} \\\\
    \\hat y(t) &= \\sum_k h^k(t)\\,\\big(\\mu_y^k + \\Sigma_{yt}^k (\\Sigma_t^k)^{-1}
                  (t - \\mu_t^k)\\big) \\\\
    \\hat\\Sigma_y(t) &= \\sum_k h^k(t)^2\\,\\big(\\Sigma_y^k - \\Sigma_{yt}^k
                  (\\Sigma_t^k)^{-1} \\Sigma_{ty}^k\\big) + \\epsilon\\,\\mathrm{diag}(s_y^2)

Eq. (4) as printed garbles :math:`b^k`; the conditional mean above is the
standard one (Cohn et al. 1996). Eq. (5) weighs the component covariances by
:math:`h^2`, as printed, which we follow. The ridge
:math:`\\epsilon\\,\\mathrm{diag}(s_y^2)` (:math:`s_y` the per-axis standard deviation
of the data) keeps every :math:`\\hat\\Sigma_y(t)` invertible, so the Mahalanobis
costs of eqs. (14)-(16) always exist.

The mixture is fitted by EM (:mod:`mccb.mixture`: scikit-learn's
:class:`~sklearn.mixture.GaussianMixture` iteration, batched over the coordinates
and models of a fit, checked against scikit-learn in the tests) on standardised data (each
column centred and scaled to unit variance, mapped back exactly afterwards), so
that time indices and metre-scale positions are on a par. It is initialised by
splitting time into K equal bins (the usual choice in programming by
demonstration), which makes the fit deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from mccb.exceptions import InvalidInputError, NotFittedError
from mccb.mixture import MixtureFit, fit_mixtures, m_step
from mccb.validation import check_positive_int

__all__ = ["GaussianMixtureRegression", "GMRPrediction", "fit_regressions"]

#: EM stops when the mean log-likelihood changes by less than this (scikit-learn's default).
EM_TOL = 1e-3


@dataclass(frozen=True)
class GMRPrediction:
    """Conditional mean and covariance at each query time.

    Attributes:
        mean: (Q, n) conditional means :math:`\\hat y(t)`.
        covariance: (Q, n, n) conditional covariances :math:`\\hat\\Sigma_y(t)`.
    """

    mean: np.ndarray
    covariance: np.ndarray


class GaussianMixtureRegression:
    """A GMM over (t, y) with vectorised Gaussian mixture regression.

    Args:
        n_components: Number of Gaussian components K.
        reg_covar: Ridge added to the diagonal of the covariances, relative to
            the variance of each (standardised) column; also used as the GMR
            ridge :math:`\\epsilon`.
        init: ``"time"`` (equal time bins, deterministic) or ``"kmeans"``
            (scikit-learn's default, seeded by ``random_state``).
        random_state: Seed of the k-means start (``init="kmeans"``).
        max_iter: Most EM iterations.
        max_em_samples: If set, EM runs on at most this many samples, evenly
            thinned (every k-th; the standardisation still uses all). EM costs
            O(samples) per iteration, so a cap makes the GMM fit constant in T.
            Default None here (all samples); :class:`mccb.MCCB` caps at 6,000,
            which leaves the paper's datasets (at most 7 x 100 samples) as they
            are and, on RAIL picking at 10,000 nodes, cuts the three GMM fits
            from about 2.6 s to a few tenths.

    Attributes:
        priors_: (K,) mixing weights :math:`\\pi^k`.
        means_: (K, 1 + n) component means, time first.
        covariances_: (K, 1 + n, 1 + n) component covariances.
        scale_: (n,) standard deviation of each output column (for the ridge).
    """

    def __init__(
        self,
        n_components: int = 5,
        reg_covar: float = 1e-6,
        init: str = "time",
        random_state: int | None = 0,
        max_iter: int = 200,
        max_em_samples: int | None = None,
    ) -> None:
        self.n_components = n_components
        self.reg_covar = reg_covar
        self.init = init
        self.random_state = random_state
        self.max_iter = max_iter
        self.max_em_samples = max_em_samples

    def fit(self, t: np.ndarray, Y: np.ndarray) -> "GaussianMixtureRegression":
        """Fit the joint GMM on samples (t_i, y_i).

        Args:
            t: (M,) times.
            Y: (M, n) outputs.
        """
        return fit_regressions([self], [t], [Y])[0]

    def _standardised(self, t: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Checked, standardised EM samples, their centre and scale, and the initial parameters."""
        t = np.asarray(t, dtype=float).reshape(-1)
        Y = np.asarray(Y, dtype=float)
        if Y.ndim != 2 or Y.shape[0] != t.shape[0]:
            raise InvalidInputError(f"GMR needs t of shape (M,) and Y of shape (M, n); got {t.shape} and {Y.shape}")
        K = check_positive_int(self.n_components, "n_components")
        check_positive_int(self.max_iter, "max_iter")
        if self.init not in ("time", "kmeans"):
            raise InvalidInputError(f"init must be 'time' or 'kmeans', got {self.init!r}")
        n_bins_with_data = len(np.unique(t))
        if n_bins_with_data < K:
            raise InvalidInputError(
                f"{K} Gaussian components need at least {K} distinct time steps, got {n_bins_with_data}; "
                "use more nodes or fewer components"
            )
        Z = np.column_stack([t, Y])
        center = Z.mean(axis=0)
        scale = Z.std(axis=0)
        scale[scale <= 0] = 1.0
        Zs = (Z - center) / scale
        if self.max_em_samples is not None and len(Zs) > self.max_em_samples:
            Zs = Zs[:: -(-len(Zs) // int(self.max_em_samples))]  # every k-th sample, k = ceil(M / max)
            if len(np.unique(Zs[:, 0])) < K:
                raise InvalidInputError(f"max_em_samples={self.max_em_samples} leaves fewer than {K} distinct times")
        init = self._time_based_init(Zs, K) if self.init == "time" else self._kmeans_init(Zs, K)
        return Zs, center, scale, init

    def _kmeans_init(self, Zs: np.ndarray, K: int) -> dict:
        """scikit-learn's default start: responsibilities from one seeded k-means fit, then one M-step."""
        from sklearn.cluster import KMeans

        labels = KMeans(n_clusters=K, n_init=1, random_state=self.random_state).fit(Zs).labels_
        weights, means, cov = m_step(Zs[None], np.eye(K)[labels].T[None], self.reg_covar)
        return {"means_init": means[0], "precisions_init": np.linalg.inv(cov[0]), "weights_init": weights[0]}

    def _set_fit(self, fit: MixtureFit, center: np.ndarray, scale: np.ndarray) -> None:
        """Map a fit on standardised samples back to the data's units."""
        S = np.diag(scale)
        self.priors_ = fit.weights.copy()
        self.means_ = center + fit.means * scale
        self.covariances_ = S @ fit.covariances @ S
        self.scale_ = scale[1:].copy()
        self.n_iter_, self.converged_ = fit.n_iter, fit.converged

    def _time_based_init(self, Zs: np.ndarray, K: int) -> dict:
        edges = np.quantile(Zs[:, 0], np.linspace(0.0, 1.0, K + 1))
        labels = np.clip(np.searchsorted(edges, Zs[:, 0], side="right") - 1, 0, K - 1)
        d = Zs.shape[1]
        counts = np.bincount(labels, minlength=K)
        ridge = np.eye(d) * max(self.reg_covar, 1e-3)
        if counts.min() >= 2:  # every bin's mean and sample covariance at once
            order = np.argsort(labels, kind="stable")
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            means = np.add.reduceat(Zs[order], starts) / counts[:, None]
            diff = Zs - means[labels]
            cov = np.add.reduceat((diff[:, :, None] * diff[:, None, :])[order], starts) / (counts - 1)[:, None, None]
            return {"means_init": means, "precisions_init": np.linalg.inv(cov + ridge),
                    "weights_init": counts / counts.sum()}
        means = np.empty((K, d))
        precisions = np.empty((K, d, d))
        weights = np.empty(K)
        for k in range(K):
            members = Zs[labels == k]
            if len(members) < 2:  # fall back to the neighbourhood of the bin centre
                members = Zs[np.argsort(np.abs(Zs[:, 0] - 0.5 * (edges[k] + edges[k + 1])))[: max(2, d + 1)]]
            means[k] = members.mean(axis=0)
            cov = np.cov(members, rowvar=False).reshape(d, d) + ridge
            precisions[k] = np.linalg.inv(cov)
            weights[k] = len(members)
        return {"means_init": means, "precisions_init": precisions, "weights_init": weights / weights.sum()}

    def predict(self, t: np.ndarray) -> GMRPrediction:
        """Conditional mean and covariance of y given each time in ``t`` (eqs. 4-5)."""
        if not hasattr(self, "means_"):
            raise NotFittedError("GaussianMixtureRegression.predict called before fit")
        t = np.asarray(t, dtype=float).reshape(-1)
        mu_t = self.means_[:, 0]  # (K,)
        mu_y = self.means_[:, 1:]  # (K, n)
        var_t = self.covariances_[:, 0, 0]  # (K,)
        cov_yt = self.covariances_[:, 1:, 0]  # (K, n)
        cov_y = self.covariances_[:, 1:, 1:]  # (K, n, n)

        diff = t[:, None] - mu_t[None, :]  # (Q, K)
        log_p = np.log(self.priors_)[None, :] - 0.5 * (np.log(2 * np.pi * var_t)[None, :] + diff**2 / var_t[None, :])
        top = log_p.max(axis=1, keepdims=True)
        h = np.exp(log_p - (np.log(np.exp(log_p - top).sum(axis=1, keepdims=True)) + top))  # (Q, K), log-sum-exp

        gain = cov_yt / var_t[:, None]  # (K, n) = Sigma_yt Sigma_t^-1
        cond_means = mu_y[None, :, :] + diff[:, :, None] * gain[None, :, :]  # (Q, K, n)
        mean = np.einsum("qk,qkn->qn", h, cond_means)
        cond_cov = cov_y - np.einsum("ki,kj->kij", cov_yt, cov_yt) / var_t[:, None, None]  # (K, n, n)
        cov = np.einsum("qk,kij->qij", h**2, cond_cov)
        n = mu_y.shape[1]
        cov = 0.5 * (cov + np.swapaxes(cov, 1, 2)) + np.eye(n)[None] * (self.reg_covar * self.scale_**2)[None, :, None]
        return GMRPrediction(mean=mean, covariance=cov)


def fit_regressions(models: Sequence[GaussianMixtureRegression], ts: Sequence[np.ndarray],
                    Ys: Sequence[np.ndarray]) -> list[GaussianMixtureRegression]:
    """``[m.fit(t, Y) for ...]``, with the EM of models of one size and dimension run as one batch.

    Each model is standardised and initialised on its own; models that share K, the
    number and dimension of their EM samples, ``reg_covar`` and ``max_iter`` run EM
    together (:func:`mccb.mixture.fit_mixtures`, scikit-learn's iteration), so no batch is
    padded and a model's fit does not depend on which others are fitted with it. Returns
    the models.
    """
    prepared = [m._standardised(t, Y) for m, t, Y in zip(models, ts, Ys)]
    groups: dict[tuple, list[int]] = {}
    for i, (m, (Zs, _, _, _)) in enumerate(zip(models, prepared)):
        groups.setdefault((int(m.n_components), Zs.shape, float(m.reg_covar), int(m.max_iter)), []).append(i)
    for (_, _, reg_covar, max_iter), idx in groups.items():
        inits = [prepared[i][3] for i in idx]
        fits = fit_mixtures([prepared[i][0] for i in idx], np.stack([p["weights_init"] for p in inits]),
                            np.stack([p["means_init"] for p in inits]),
                            np.stack([p["precisions_init"] for p in inits]), reg_covar=reg_covar, tol=EM_TOL,
                            max_iter=max_iter)
        for i, fit in zip(idx, fits):
            models[i]._set_fit(fit, prepared[i][1], prepared[i][2])
    return list(models)
