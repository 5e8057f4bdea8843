"""EM for many full-covariance Gaussian mixtures at once: scikit-learn's iteration, batched.

Every coordinate of every model MCCB fits is a small GMM (K <= 8 components over
d = 1 + n <= 4 columns, a few hundred to a few thousand samples). scikit-learn's
:class:`~sklearn.mixture.GaussianMixture` fits one at a time and loops over the
components in Python; at these sizes that overhead is most of the fit (RAIL picking,
K = 8, 700 samples: about 0.8 ms an EM iteration per GMM, plus a 7.6 ms k-means start
it discards when the start is given; the batch of a model's three GMMs here costs
about 0.9 ms an iteration in all, 24 ms against 80 ms for the three fits).
:func:`fit_mixtures` runs the same EM on a batch of B mixtures with the same K and d
in one set of array operations:

* E-step, for component k with precision :math:`P_k = U_k U_k^\\top`:

  .. math:: \\log p_{ik} = \\log\\pi_k - \\tfrac12\\big(d\\log 2\\pi
            + \\lVert (x_i - \\mu_k)^\\top U_k \\rVert^2\\big) + \\sum_j \\log (U_k)_{jj},
     \\qquad r_{ik} = \\exp\\big(\\log p_{ik} - \\operatorname{logsumexp}_k \\log p_{ik}\\big);

* M-step: :math:`n_k = \\sum_i r_{ik} + 10\\,\\varepsilon`, :math:`\\pi_k = n_k / \\sum_l n_l`,
  :math:`\\mu_k = \\sum_i r_{ik} x_i / n_k`,
  :math:`\\Sigma_k = \\sum_i r_{ik} (x_i - \\mu_k)(x_i - \\mu_k)^\\top / n_k + \\lambda I`;

* stop when the mean log-likelihood :math:`\\frac1M \\sum_i \\operatorname{logsumexp}_k
  \\log p_{ik}` (taken in the E-step, before the M-step) changes by less than ``tol``,
  or after ``max_iter`` iterations; each mixture stops on its own.

These are scikit-learn's formulas, constants and stopping rule (``_e_step``,
``_m_step``, ``_estimate_gaussian_parameters``, ``fit_predict`` with ``n_init=1``
and given initial weights, means and precisions), so the result equals
``GaussianMixture(covariance_type="full", ...).fit`` to rounding; the tests check
it against scikit-learn. Mixtures of different sample counts share a batch by
padding with samples of weight zero, which add exact zeros to every sum.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from mccb.exceptions import InvalidInputError

__all__ = ["MixtureFit", "fit_mixtures", "m_step"]

_LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass(frozen=True)
class MixtureFit:
    """One fitted mixture (:func:`fit_mixtures`).

    Attributes:
        weights: (K,) mixing weights.
        means: (K, d) component means.
        covariances: (K, d, d) component covariances (ridge included).
        n_iter: EM iterations run.
        converged: Whether the log-likelihood change fell below ``tol``.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    n_iter: int
    converged: bool


def _precision_factor(cov: np.ndarray) -> np.ndarray:
    """U with U U^T = inv(cov), upper triangular (scikit-learn's ``precisions_cholesky_``)."""
    try:
        L = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        raise InvalidInputError(
            "fitting a Gaussian mixture failed: a component's covariance is not positive definite "
            "(too few distinct samples for the components, or collapsed samples); use fewer "
            "components or increase reg_covar") from None
    eye = np.broadcast_to(np.eye(cov.shape[-1]), cov.shape)
    return np.swapaxes(np.linalg.solve(L, eye), -1, -2)


def _log_prob(X: np.ndarray, means: np.ndarray, U: np.ndarray, log_w: np.ndarray) -> np.ndarray:
    """(B, K, M) weighted log densities log pi_k + log N(x_i; mu_k, Sigma_k)."""
    d = X.shape[-1]
    Y = X[:, None] @ U - (means[:, :, None, :] @ U)  # (B, K, M, d)
    log_det = np.log(np.diagonal(U, axis1=-2, axis2=-1)).sum(-1)  # (B, K)
    return -0.5 * (d * _LOG_2PI + np.einsum("bkmd,bkmd->bkm", Y, Y)) + (log_det + log_w)[:, :, None]


def _e_step(X, mask, counts, means, U, log_w):
    """Mean log-likelihood (B,) and responsibilities (B, K, M), zero on padding."""
    lp = _log_prob(X, means, U, log_w)
    top = lp.max(axis=1, keepdims=True)
    norm = np.log(np.exp(lp - top).sum(axis=1)) + top[:, 0]  # (B, M) logsumexp over k
    resp = np.exp(lp - norm[:, None]) * mask[:, None]
    return (norm * mask).sum(-1) / counts, resp


def m_step(X: np.ndarray, resp: np.ndarray, reg_covar: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights (B, K), means (B, K, d) and covariances (B, K, d, d) from samples X (B, M, d) and
    responsibilities (B, K, M) (zero on padding): the M-step of the module doc."""
    eps = 10 * np.finfo(float).eps
    nk = resp.sum(-1) + eps  # (B, K)
    means = (resp @ X) / nk[..., None]  # (B, K, d)
    diff = X[:, None] - means[:, :, None]  # (B, K, M, d)
    cov = np.swapaxes(resp[..., None] * diff, -1, -2) @ diff / nk[..., None, None]
    d = X.shape[-1]
    cov[..., np.arange(d), np.arange(d)] += reg_covar
    return nk / nk.sum(-1, keepdims=True), means, cov


def fit_mixtures(samples: Sequence[np.ndarray], weights_init: np.ndarray, means_init: np.ndarray,
                 precisions_init: np.ndarray, reg_covar: float = 1e-6, tol: float = 1e-3,
                 max_iter: int = 100) -> list[MixtureFit]:
    """Fit B full-covariance Gaussian mixtures by EM from given initial parameters (module doc).

    Args:
        samples: B arrays (M_b, d) of samples, the same d for all.
        weights_init: (B, K) initial mixing weights.
        means_init: (B, K, d) initial means.
        precisions_init: (B, K, d, d) initial precision matrices (inverse covariances).
        reg_covar: Ridge added to each covariance's diagonal.
        tol: Stop when the mean log-likelihood changes by less than this.
        max_iter: Most EM iterations.

    Returns:
        The B fits, in order.

    Raises:
        InvalidInputError: inconsistent shapes, or a covariance that is not positive definite.
    """
    B = len(samples)
    if B == 0:
        return []
    d = samples[0].shape[1]
    K = np.shape(weights_init)[1]
    if (any(s.ndim != 2 or s.shape[1] != d for s in samples) or np.shape(weights_init) != (B, K)
            or np.shape(means_init) != (B, K, d) or np.shape(precisions_init) != (B, K, d, d)):
        raise InvalidInputError("fit_mixtures: samples (M_b, d), weights (B, K), means (B, K, d) and "
                                "precisions (B, K, d, d) must agree")
    M = max(len(s) for s in samples)
    X = np.zeros((B, M, d))
    mask = np.zeros((B, M))
    for b, s in enumerate(samples):
        X[b, :len(s)] = s
        mask[b, :len(s)] = 1.0
    counts = mask.sum(-1)
    w = np.array(weights_init, dtype=float)
    mu = np.array(means_init, dtype=float)
    # scikit-learn's initial precision factor is the lower Cholesky factor of the given precision;
    # any U with U U^T = P gives the same densities
    U = np.linalg.cholesky(np.asarray(precisions_init, dtype=float))
    cov = np.linalg.inv(np.asarray(precisions_init, dtype=float))
    n_iter = np.zeros(B, dtype=int)
    converged = np.zeros(B, dtype=bool)
    lower = np.full(B, -np.inf)
    active = np.arange(B)
    for it in range(1, max_iter + 1):
        a = active
        ll, resp = _e_step(X[a], mask[a], counts[a], mu[a], U[a], np.log(w[a]))
        w_a, mu_a, cov_a = m_step(X[a], resp, reg_covar)
        w[a], mu[a], cov[a], U[a] = w_a, mu_a, cov_a, _precision_factor(cov_a)
        change = ll - lower[a]
        lower[a] = ll
        n_iter[a] = it
        done = np.abs(change) < tol
        converged[a[done]] = True
        active = a[~done]
        if len(active) == 0:
            break
    return [MixtureFit(w[b].copy(), mu[b].copy(), cov[b].copy(), int(n_iter[b]), bool(converged[b]))
            for b in range(B)]
