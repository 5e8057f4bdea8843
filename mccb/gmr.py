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

The mixture is fitted by EM (scikit-learn's :class:`~sklearn.mixture.GaussianMixture`)
on standardised data (each column centred and scaled to unit variance, mapped
back exactly afterwards), so that time indices and metre-scale positions are on
a par. It is initialised by splitting time into K equal bins (the usual
choice in programming by demonstration), which makes the fit deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp
from sklearn.mixture import GaussianMixture

from mccb.validation import check_positive_int
from mccb.exceptions import InvalidInputError, NotFittedError

__all__ = ["GaussianMixtureRegression", "GMRPrediction"]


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
        random_state: Seed for scikit-learn.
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
        t = np.asarray(t, dtype=float).reshape(-1)
        Y = np.asarray(Y, dtype=float)
        if Y.ndim != 2 or Y.shape[0] != t.shape[0]:
            raise InvalidInputError(f"GMR needs t of shape (M,) and Y of shape (M, n); got {t.shape} and {Y.shape}")
        K = check_positive_int(self.n_components, "n_components")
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

        kwargs: dict = {}
        if self.init == "time":
            kwargs = self._time_based_init(Zs, K)
        gmm = GaussianMixture(
            n_components=K,
            covariance_type="full",
            reg_covar=self.reg_covar,
            max_iter=self.max_iter,
            random_state=self.random_state,
            **kwargs,
        )
        gmm.fit(Zs)
        S = np.diag(scale)
        self.priors_ = gmm.weights_.copy()
        self.means_ = center + gmm.means_ * scale
        self.covariances_ = S @ gmm.covariances_ @ S
        self.scale_ = scale[1:].copy()
        return self

    def _time_based_init(self, Zs: np.ndarray, K: int) -> dict:
        edges = np.quantile(Zs[:, 0], np.linspace(0.0, 1.0, K + 1))
        labels = np.clip(np.searchsorted(edges, Zs[:, 0], side="right") - 1, 0, K - 1)
        d = Zs.shape[1]
        means = np.empty((K, d))
        precisions = np.empty((K, d, d))
        weights = np.empty(K)
        for k in range(K):
            members = Zs[labels == k]
            if len(members) < 2:  # fall back to the neighbourhood of the bin centre
                members = Zs[np.argsort(np.abs(Zs[:, 0] - 0.5 * (edges[k] + edges[k + 1])))[: max(2, d + 1)]]
            means[k] = members.mean(axis=0)
            cov = np.cov(members, rowvar=False).reshape(d, d) + np.eye(d) * max(self.reg_covar, 1e-3)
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
        h = np.exp(log_p - logsumexp(log_p, axis=1, keepdims=True))  # (Q, K)

        gain = cov_yt / var_t[:, None]  # (K, n) = Sigma_yt Sigma_t^-1
        cond_means = mu_y[None, :, :] + diff[:, :, None] * gain[None, :, :]  # (Q, K, n)
        mean = np.einsum("qk,qkn->qn", h, cond_means)
        cond_cov = cov_y - np.einsum("ki,kj->kij", cov_yt, cov_yt) / var_t[:, None, None]  # (K, n, n)
        cov = np.einsum("qk,kij->qij", h**2, cond_cov)
        n = mu_y.shape[1]
        cov = 0.5 * (cov + np.swapaxes(cov, 1, 2)) + np.eye(n)[None] * (self.reg_covar * self.scale_**2)[None, :, None]
        return GMRPrediction(mean=mean, covariance=cov)
