r"""ProMP and DMP baselines that the evaluation compares against MCCB.

Both baselines are thin, scikit-learn-style wrappers around the
``movement_primitives`` library (hyper-parameters in ``__init__``, ``fit``
returns ``self``, learned attributes end in ``_``).  They share one interface:

* ``fit(D)`` with ``D`` an ``(N, T, n)`` array of ``N >= 2`` time-aligned
  demonstrations of ``T >= 3`` nodes in ``n`` dimensions;
* ``reproduce(start, goal, via=None)`` returning a ``(T, n)`` trajectory over
  the same ``T`` nodes, where ``via`` maps a node index in ``[0, T-1]`` to a
  point of shape ``(n,)``.

Time is normalised: node ``k`` sits at phase ``t_k = k / (T - 1)`` in
``[0, 1]``, so a reproduction has the duration of the demonstrations.

:func:`constraint_error` scores how well any method meets the constraints.

ProMP (Paraschos et al. 2013)
-----------------------------
A trajectory is :math:`y_t = \Psi_t^\top w` with normalised Gaussian basis
functions :math:`\Psi_t` (block-diagonal over the ``n`` dimensions) and a
Gaussian weight distribution :math:`w \sim \mathcal{N}(\mu_w, \Sigma_w)`
estimated from the per-demonstration least-squares weights.  Conditioning on
an observation :math:`y^*_t` with observation covariance :math:`\Sigma_y^*`
(Paraschos et al., NIPS 2013, Eqs. 5-6) gives

.. math::

    L &= \Sigma_w \Psi_t (\Sigma_y^* + \Psi_t^\top \Sigma_w \Psi_t)^{-1} \\
    \mu_w^{new} &= \mu_w + L (y^*_t - \Psi_t^\top \mu_w) \\
    \Sigma_w^{new} &= \Sigma_w - L \Psi_t^\top \Sigma_w

and the reproduction is the mean of the conditioned ProMP.  The start, goal and
via points are applied one after the other with the library's
``ProMP.condition_position``; for Gaussians, sequential conditioning equals
joint conditioning.

DMP (Ijspeert et al. 2013)
--------------------------
The library's ``DMP`` integrates the transformation system

.. math::

    \tau^2 \ddot y = \alpha_y (\beta_y (g - y) - \tau \dot y) + f(z),
    \qquad f(z) = z \, \frac{\sum_i \psi_i(z) w_i}{\sum_i \psi_i(z)},

with the canonical phase :math:`z` decaying from 1 to 0.01 over :math:`\tau`.
Note that this implementation does *not* scale :math:`f` by
:math:`(g - y_0)` (Ijspeert et al. 2013, Eq. 2.1, uses that scaling): the
learned forcing term is replayed in absolute units whatever the new start and
goal, which avoids the degenerate case :math:`g \approx y_0`.
"""

from __future__ import annotations

import numbers
from typing import Any, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mccb.constraints import PointConstraints
from mccb.exceptions import InvalidInputError, NotFittedError, require
from mccb.model import check_demonstrations
from mccb.validation import check_positive_float, check_positive_int

__all__ = ["ProMPBaseline", "DMPBaseline", "constraint_error"]

FloatArray = NDArray[np.float64]
Via = Mapping[int, ArrayLike] | None




# --------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------


def _as_float_array(value: Any, name: str) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a numeric array: {exc}") from exc
    return arr


def _check_demos(D: ArrayLike) -> FloatArray:
    """The core's validation of (N, T, n) demonstrations, plus T >= 3."""
    arr = check_demonstrations(D, who="this baseline")
    if arr.shape[1] < 3:
        raise InvalidInputError(f"demonstrations need at least 3 nodes (T >= 3), got T={arr.shape[1]}")
    return arr


def _constraints(start: ArrayLike, goal: ArrayLike, via: Via, T: int, n: int) -> PointConstraints:
    """Start, goal and via points validated exactly as :meth:`mccb.MCCB.reproduce` does."""
    return PointConstraints.from_points(start, goal, via, T, n)


def _check_positive_int(value: Any, name: str, minimum: int) -> int:
    return check_positive_int(value, name, minimum)


def _check_positive_float(value: Any, name: str) -> float:
    return check_positive_float(value, name)


def _data_scale(D: FloatArray) -> float:
    """Spatial extent of the demonstrations: largest per-dimension range (1 if 0)."""
    scale = float(np.max(np.ptp(D.reshape(-1, D.shape[2]), axis=0)))
    return scale if scale > 0.0 else 1.0


# --------------------------------------------------------------------------
# constraint error
# --------------------------------------------------------------------------


def constraint_error(X: ArrayLike, start: ArrayLike, goal: ArrayLike, via: Via = None) -> float:
    r"""Largest distance between a trajectory and its constraints.

    .. math::

        e(X) = \max\bigl(\lVert x_0 - s\rVert_2,\ \lVert x_{T-1} - g\rVert_2,\
               \max_{k \in \mathcal{V}} \lVert x_k - v_k\rVert_2\bigr)

    Parameters
    ----------
    X : array, shape (T, n)
        Trajectory.
    start, goal : array, shape (n,)
        Targets of node 0 and node T-1.
    via : dict {node_index: point (n,)}, optional
        Via points, node indices in [0, T-1].

    Returns
    -------
    float
        The max Euclidean distance over start, goal and via nodes.
    """
    arr = _as_float_array(X, "trajectory X")
    if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 1:
        raise InvalidInputError(f"trajectory X must have shape (T, n) with T >= 2, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError("trajectory X contains NaN or inf")
    points = _constraints(start, goal, via, *arr.shape)
    return float(np.max(np.linalg.norm(arr[points.nodes] - points.values, axis=1)))


# --------------------------------------------------------------------------
# ProMP
# --------------------------------------------------------------------------


class ProMPBaseline:
    r"""ProMP baseline conditioned on start, goal and via points.

    Parameters
    ----------
    n_weights_per_dim : int, default 20
        Normalised Gaussian basis functions per dimension (library default: 10).
        20 fits the 100-node RAIL demonstrations to within ~3 mm (10: ~12 mm;
        30: ~1.5 mm) while keeping :math:`\Sigma_w` small (20 n x 20 n).
    cov_reg : float, default 1e-6
        Ridge added to the weight covariance, relative to the squared data
        scale :math:`s^2` (:math:`s` = largest per-dimension range of the
        demonstrations): :math:`\Sigma_w = \mathrm{cov}(w_{1..N}) + \lambda I`,
        :math:`\lambda = \text{cov\_reg}\, s^2`.  With N demonstrations the
        sample covariance has rank at most N-1 < 20 n, so without it a
        constraint outside the demonstrated variation could not be met (and
        :math:`\Psi_t^\top \Sigma_w \Psi_t` may be singular).
    obs_std : float, default 1e-6
        Observation standard deviation of the constraints, relative to
        :math:`s`: :math:`\Sigma_y^* = (\text{obs\_std}\, s)^2 I`.  The
        residual at a constraint is about
        :math:`\Sigma_y^* (\Sigma_y^* + \Psi_t^\top\Sigma_w\Psi_t)^{-1}` times
        the prior's miss, i.e. ~1e-6 of it with the defaults.
    random_state : None
        Unused and accepted only so every baseline can be built the same way:
        :meth:`reproduce` returns the conditional *mean*, which is
        deterministic.

    Attributes
    ----------
    promp_ : movement_primitives.promp.ProMP
        Learned (unconditioned) ProMP.
    weights_ : array, shape (N, n * n_weights_per_dim)
        Least-squares weights of each demonstration.
    weight_mean_, weight_cov_ : arrays
        :math:`\mu_w` and the regularised :math:`\Sigma_w`.
    n_nodes_, n_dims_ : int
        T and n of the training data.
    scale_ : float
        Data scale :math:`s`.
    """

    def __init__(
        self,
        n_weights_per_dim: int = 20,
        cov_reg: float = 1e-6,
        obs_std: float = 1e-6,
        random_state: Any = None,
    ) -> None:
        self.n_weights_per_dim = n_weights_per_dim
        self.cov_reg = cov_reg
        self.obs_std = obs_std
        self.random_state = random_state

    #: Constraints met (to ``obs_std``) by :meth:`reproduce` (see :mod:`mccb.methods`).
    enforces = frozenset({"start", "goal", "via"})

    def fit(self, D: ArrayLike, via_nodes: Any = None) -> "ProMPBaseline":
        """Learn the weight distribution from (N, T, n) demonstrations.

        Each demonstration's weights come from the library's least-squares
        fit ``ProMP.weights``; :math:`\\mu_w` and :math:`\\Sigma_w` are their
        sample mean and (unbiased) covariance plus the ridge ``cov_reg``.
        (The library's EM ``ProMP.imitate`` is not used: it is slower, and
        with N=6 the plain ML estimate is what Paraschos et al. 2013 use.)
        """
        K = _check_positive_int(self.n_weights_per_dim, "n_weights_per_dim", 2)
        cov_reg = _check_positive_float(self.cov_reg, "cov_reg")
        _check_positive_float(self.obs_std, "obs_std")
        arr = _check_demos(D)
        N, T, n = arr.shape
        times = self._times(T)
        ProMP = require("movement_primitives.promp", "eval", "the ProMP baseline").ProMP
        promp = ProMP(n_dims=n, n_weights_per_dim=K)
        # ProMP._rbfs_1d_sequence normalises the time array in place: pass copies.
        W = np.stack([promp.weights(times.copy(), arr[i]) for i in range(N)])
        mean = W.mean(axis=0)
        cov = np.cov(W, rowvar=False, ddof=1).reshape(n * K, n * K)
        scale = _data_scale(arr)
        cov = 0.5 * (cov + cov.T) + cov_reg * scale**2 * np.eye(n * K)
        promp.from_weight_distribution(mean, cov)

        self.promp_ = promp
        self.weights_ = W
        self.weight_mean_ = mean
        self.weight_cov_ = cov
        self.n_nodes_ = T
        self.n_dims_ = n
        self.n_demos_ = N
        self.scale_ = scale
        return self

    @staticmethod
    def _times(T: int) -> FloatArray:
        return np.linspace(0.0, 1.0, T)

    def _check_fitted(self) -> None:
        if not hasattr(self, "promp_"):
            raise NotFittedError("ProMPBaseline is not fitted yet: call fit(D) before reproduce()")

    def mean_trajectory(self) -> FloatArray:
        """Unconditioned mean trajectory :math:`\\Psi^\\top \\mu_w`, shape (T, n)."""
        self._check_fitted()
        return np.asarray(self.promp_.mean_trajectory(self._times(self.n_nodes_)), dtype=np.float64)

    def reproduce(self, start: ArrayLike, goal: ArrayLike, via: Via = None) -> FloatArray:
        """Mean of the ProMP conditioned on start (node 0), goal (node T-1) and via points.

        Constraints are applied node by node with
        ``ProMP.condition_position(y, y_cov, t=k/(T-1), t_max=1)``. They are
        validated as :meth:`mccb.MCCB.reproduce` validates them (a via point
        on node 0 or T-1 must equal the start or goal).

        Returns
        -------
        array, shape (T, n)
        """
        self._check_fitted()
        T, n = self.n_nodes_, self.n_dims_
        points = _constraints(start, goal, via, T, n)
        y_cov = (self.obs_std * self.scale_) ** 2 * np.eye(n)
        promp = self.promp_
        for k, point in zip(points.nodes, points.values):
            promp = promp.condition_position(point, y_cov=y_cov, t=k / (T - 1), t_max=1.0)
        Y = promp.mean_trajectory(self._times(T))
        return np.ascontiguousarray(Y, dtype=np.float64)


# --------------------------------------------------------------------------
# DMP
# --------------------------------------------------------------------------


class DMPBaseline:
    r"""DMP baseline learned from the mean demonstration.

    ``fit`` imitates the node-wise mean of the (time-aligned) demonstrations
    with the library's ``DMP.imitate``.  The DMP's target forcing term
    :math:`f_{target} = \tau^2\ddot y - \alpha_y(\beta_y(g - y) - \tau\dot y)`
    (finite differences, :math:`g = y_{T-1}`) and the ridge regression onto
    the weights are both linear in the demonstration, so imitating the mean is
    exactly the same as averaging the N per-demonstration weight vectors; it
    is the DMP's natural "one model from N demos".

    ``reproduce`` runs the DMP open loop from ``start`` (at rest) to ``goal``
    with :math:`\tau = 1` and :math:`\Delta t = 1/(T-1)`, i.e. over the same T
    nodes and duration as the demonstrations.  **Via points are ignored**: a
    DMP cannot enforce them; they are accepted (and validated) only so that
    :func:`constraint_error` can score them.  The start is met exactly; the
    goal only approximately (the attractor has not fully converged at
    :math:`t = \tau`).

    Parameters
    ----------
    n_weights_per_dim : int, default 20
        Forcing-term basis functions per dimension (library default: 10).
    alpha_y, beta_y : float, default 25.0, 6.25
        Transformation-system gains (critically damped, the library default).
    regularization : float, default 0.0
        Ridge coefficient of the weight regression (library default 0).

    Attributes
    ----------
    dmp_ : movement_primitives.dmp.DMP
        The learned DMP.
    mean_demo_ : array, shape (T, n)
        Imitated mean demonstration.
    n_nodes_, n_dims_ : int
    """

    def __init__(
        self,
        n_weights_per_dim: int = 20,
        alpha_y: float = 25.0,
        beta_y: float = 6.25,
        regularization: float = 0.0,
    ) -> None:
        self.n_weights_per_dim = n_weights_per_dim
        self.alpha_y = alpha_y
        self.beta_y = beta_y
        self.regularization = regularization

    #: Constraints met exactly by :meth:`reproduce`: the start (the goal only approximately).
    enforces = frozenset({"start"})

    def fit(self, D: ArrayLike, via_nodes: Any = None) -> "DMPBaseline":
        """Imitate the mean of the (N, T, n) demonstrations (``via_nodes`` is accepted and unused)."""
        K = _check_positive_int(self.n_weights_per_dim, "n_weights_per_dim", 2)
        alpha_y = _check_positive_float(self.alpha_y, "alpha_y")
        beta_y = _check_positive_float(self.beta_y, "beta_y")
        try:
            reg = float(self.regularization)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"regularization must be a number, got {self.regularization!r}") from exc
        if not np.isfinite(reg) or reg < 0.0:
            raise InvalidInputError(f"regularization must be a finite number >= 0, got {self.regularization!r}")
        arr = _check_demos(D)
        _, T, n = arr.shape
        mean_demo = arr.mean(axis=0)
        _DMP = require("movement_primitives.dmp", "eval", "the DMP baseline").DMP
        dmp = _DMP(
            n_dims=n,
            execution_time=1.0,
            dt=1.0 / (T - 1),
            n_weights_per_dim=K,
            alpha_y=alpha_y,
            beta_y=beta_y,
        )
        dmp.imitate(np.linspace(0.0, 1.0, T), mean_demo, regularization_coefficient=reg)
        self.dmp_ = dmp
        self.mean_demo_ = mean_demo
        self.n_nodes_ = T
        self.n_dims_ = n
        return self

    def reproduce(self, start: ArrayLike, goal: ArrayLike, via: Via = None) -> FloatArray:
        """Integrate the DMP from ``start`` to ``goal`` over T nodes; ``via`` is ignored.

        Returns
        -------
        array, shape (T, n)
        """
        if not hasattr(self, "dmp_"):
            raise NotFittedError("DMPBaseline is not fitted yet: call fit(D) before reproduce()")
        T, n = self.n_nodes_, self.n_dims_
        points = _constraints(start, goal, via, T, n)  # via points validated, not enforced
        self.dmp_.configure(start_y=points.values[0].copy(), goal_y=points.values[-1].copy())
        _, Y = self.dmp_.open_loop()
        # open_loop builds its time grid with np.arange(0, tau + dt, dt), which
        # for some T (7, 10, 22, ...) yields T + 1 steps; the first T are the
        # nodes t_k = k / (T - 1).
        if Y.shape[0] < T:  # pragma: no cover - never seen for T <= 2000
            raise RuntimeError(f"DMP produced {Y.shape[0]} steps, expected {T}")
        return np.ascontiguousarray(Y[:T], dtype=np.float64)
