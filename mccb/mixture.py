"""EM for many full-covariance Gaussian mixtures at once: scikit-learn's iteration, batched.

Every coordinate of every model MCCB fits is a small GMM (K <= 8 components over
d = 1 + n <= 4 columns, a few hundred to a few thousand samples), and the default
fit (:mod:`mccb.components`, :mod:`mccb.ensemble`) fits about a hundred of them.
:func:`fit_mixtures` runs scikit-learn's EM (:class:`~sklearn.mixture.GaussianMixture`,
``covariance_type="full"``, ``n_init=1``, given initial weights, means and precisions)
on a batch of B mixtures with the same K and d in one set of array operations:

* E-step, for component k with precision :math:`P_k = \\Sigma_k^{-1}`:

  .. math:: \\log p_{ik} = \\log\\pi_k - \\tfrac12\\big(d\\log 2\\pi - \\log\\det P_k
            + (x_i - \\mu_k)^\\top P_k (x_i - \\mu_k)\\big),
     \\qquad r_{ik} = \\frac{\\exp(\\log p_{ik})}{\\sum_l \\exp(\\log p_{il})};

* M-step: :math:`n_k = \\sum_i r_{ik} + 10\\,\\varepsilon`, :math:`\\pi_k = n_k / \\sum_l n_l`,
  :math:`\\mu_k = \\sum_i r_{ik} x_i / n_k`,
  :math:`\\Sigma_k = \\sum_i r_{ik} (x_i - \\mu_k)(x_i - \\mu_k)^\\top / n_k + \\lambda I`;

* stop when the mean log-likelihood :math:`\\frac1M \\sum_i \\log \\sum_k p_{ik}` (taken
  in the E-step, before the M-step) changes by less than ``tol``, or after ``max_iter``
  iterations; each mixture stops on its own.

These are scikit-learn's formulas, constants and stopping rule (``_e_step``,
``_m_step``, ``_estimate_gaussian_parameters``, ``fit_predict``). How they are
evaluated departs from scikit-learn's for speed: with the monomials
:math:`\\phi(x) = (1, x_a, x_a x_b)_{a \\le b}` of each sample (F = 1 + d + d(d+1)/2 of
them), the quadratic form is linear in :math:`\\phi`,

.. math:: \\log p_{ik} = \\theta_k^\\top \\phi(x_i), \\qquad
          \\sum_i r_{ik}\\, \\phi(x_i) = \\big(n_k,\\ n_k \\mu_k,\\ \\textstyle\\sum_i r_{ik} x_{ia} x_{ib}\\big),

so the E-step's densities of all K components and the M-step's moments are one matrix
product each over the samples (:math:`\\Sigma_k` is the second moment less
:math:`\\mu_k \\mu_k^\\top`, with scikit-learn's :math:`n_k` correction), instead of K
centred (M, d) copies of the samples per step; and :math:`\\exp` is taken only where
:math:`\\log p_{ik}` is within :data:`_NEGLIGIBLE` of the sample's largest (the rest,
below :math:`\\varepsilon / (2K)` of it, cannot move the sum by an ulp; ``exp`` of float64
is scalar code in numpy without AVX-512, 11-30 ns a number, and was the step's largest
cost). The data are standardised (:mod:`mccb.gmr`), so the moments lose at most a few
digits to cancellation: the fits equal scikit-learn's to about 1e-12 (the tests check
1e-10, and the same iteration counts). On RAIL picking's 18 leave-one-out GMMs at K = 8,
one batch: 93 ms against 399 ms for scikit-learn's formulas batched by model.
Mixtures of different sample counts share a batch by padding with zero monomials and
zero weights, which add exact zeros to every sum; a mixture's fit does not depend on
which others share its batch, as long as the padded length is the same.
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


def _negligible(K: int) -> float:
    """The log-density gap below a sample's largest past which a component's share is under
    eps / (2K) of the sum: its exp cannot change the sum's rounding, and is taken as zero."""
    return float(np.log(np.finfo(float).eps / (2 * K)))


def _precision(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Precision matrices inv(cov) and their log-determinants, by Cholesky factors."""
    try:
        L = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        raise InvalidInputError(
            "fitting a Gaussian mixture failed: a component's covariance is not positive definite "
            "(too few distinct samples for the components, or collapsed samples); use fewer "
            "components or increase reg_covar") from None
    L_inv = np.linalg.inv(L)
    return np.swapaxes(L_inv, -1, -2) @ L_inv, -2.0 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(-1)


def _monomials(samples: Sequence[np.ndarray], M: int, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(B, M, F) monomials (1, x_a, x_a x_b for the pairs a <= b) of each sample, zero on padding,
    and the (B, M) mask."""
    d = samples[0].shape[1]
    phi = np.zeros((len(samples), M, 1 + d + len(a)))
    mask = np.zeros((len(samples), M))
    for i, s in enumerate(samples):
        phi[i, :len(s), 0] = 1.0
        phi[i, :len(s), 1:1 + d] = s
        phi[i, :len(s), 1 + d:] = s[:, a] * s[:, b]
        mask[i, :len(s)] = 1.0
    return phi, mask


def _log_density_coefficients(w: np.ndarray, mu: np.ndarray, P: np.ndarray, log_det: np.ndarray,
                              a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(B, K, F) coefficients theta with log pi_k + log N(x; mu_k, inv(P_k)) = theta_k . phi(x)."""
    d = mu.shape[-1]
    P_mu = (P @ mu[..., None])[..., 0]
    theta = np.empty((*w.shape, 1 + d + len(a)))
    theta[..., 0] = np.log(w) + 0.5 * (log_det - d * _LOG_2PI - (P_mu * mu).sum(-1))
    theta[..., 1:1 + d] = P_mu
    theta[..., 1 + d:] = P[..., a, b] * np.where(a == b, -0.5, -1.0)  # x'Px = sum_a P_aa x_a^2 + 2 sum_{a<b} P_ab x_a x_b
    return theta


def _e_step(phi_t: np.ndarray, mask: np.ndarray, counts: np.ndarray, theta: np.ndarray,
            negligible: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean log-likelihood (B,) and responsibilities (B, K, M), zero on padding, from the
    monomials (B, F, M)."""
    lp = theta @ phi_t  # (B, K, M)
    top = lp.max(axis=1, keepdims=True)
    lp -= top
    e = np.zeros_like(lp)
    np.exp(lp, out=e, where=lp > negligible)
    total = e.sum(axis=1, keepdims=True)
    ll = ((np.log(total[:, 0]) + top[:, 0]) * mask).sum(-1) / counts
    e *= mask[:, None] / total
    return ll, e


def _moments_m_step(resp: np.ndarray, phi: np.ndarray, reg_covar: float, a: np.ndarray, b: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The M-step of the module doc from the responsibilities' moments of the monomials."""
    S = resp @ phi  # (B, K, F): sum_i r_ik phi(x_i)
    d = int(a.max()) + 1
    nk = S[..., 0] + 10 * np.finfo(float).eps
    means = S[..., 1:1 + d] / nk[..., None]
    second = np.empty((*nk.shape, d, d))
    second[..., a, b] = S[..., 1 + d:]
    second[..., b, a] = S[..., 1 + d:]
    # sum_i r (x - mu)(x - mu)' = S_xx - (2 n_k - sum_i r) mu mu' with mu = S_x / n_k (n_k has the 10 eps)
    cov = (second - (2 * nk - S[..., 0])[..., None, None] * (means[..., :, None] * means[..., None, :])) \
        / nk[..., None, None]
    cov[..., np.arange(d), np.arange(d)] += reg_covar
    return nk / nk.sum(-1, keepdims=True), means, cov


def m_step(X: np.ndarray, resp: np.ndarray, reg_covar: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights (B, K), means (B, K, d) and covariances (B, K, d, d) from samples X (B, M, d) and
    responsibilities (B, K, M) (zero on padding): scikit-learn's M-step, with centred samples
    (for a start from given responsibilities, e.g. k-means labels)."""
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
    a, b = np.triu_indices(d)  # the pairs of the second-order monomials
    phi, mask = _monomials(samples, max(len(s) for s in samples), a, b)
    counts = mask.sum(-1)
    w = np.array(weights_init, dtype=float)
    mu = np.array(means_init, dtype=float)
    P = np.array(precisions_init, dtype=float)
    log_det = 2.0 * np.log(np.diagonal(np.linalg.cholesky(P), axis1=-2, axis2=-1)).sum(-1)
    cov = np.linalg.inv(P)
    negligible = _negligible(K)
    n_iter = np.zeros(B, dtype=int)
    converged = np.zeros(B, dtype=bool)
    lower = np.full(B, -np.inf)
    active = np.arange(B)
    # the active mixtures' monomials (and their transposes for the E-step), taken again only when one stops
    phi_a, phi_t, mask_a, counts_a = phi, np.ascontiguousarray(np.swapaxes(phi, 1, 2)), mask, counts
    for it in range(1, max_iter + 1):
        act = active
        ll, resp = _e_step(phi_t, mask_a, counts_a,
                           _log_density_coefficients(w[act], mu[act], P[act], log_det[act], a, b), negligible)
        w[act], mu[act], cov[act] = _moments_m_step(resp, phi_a, reg_covar, a, b)
        P[act], log_det[act] = _precision(cov[act])
        change = ll - lower[act]
        lower[act] = ll
        n_iter[act] = it
        done = np.abs(change) < tol
        if done.any():
            converged[act[done]] = True
            active = act[~done]
            if len(active) == 0:
                break
            phi_a, phi_t, mask_a, counts_a = phi_a[~done], phi_t[~done], mask_a[~done], counts_a[~done]
    return [MixtureFit(w[b].copy(), mu[b].copy(), cov[b].copy(), int(n_iter[b]), bool(converged[b]))
            for b in range(B)]
