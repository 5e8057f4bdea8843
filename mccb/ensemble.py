"""Bagged MCCB: the mean of the reproductions of MCCBs fitted on leave-one-out subsets (issue 11).

The paper's balance (eqs. 19-21) chooses alpha by the least *training* error, and
held out its alpha and its GMR encodings vary from one training set to the next.
Bagging averages that variation out in the reproduction itself: for the N
demonstrations :math:`D = \\{X_d^1, \\dots, X_d^N\\}`, member j is the paper's MCCB
(encoding, :math:`\\beta^{(-j)}` of eq. 18 and :math:`\\alpha^{(-j)}` of eq. 19, all on
:math:`D \\setminus X_d^j`), and

.. math:: X_r = \\frac1N \\sum_{j=1}^{N} X_r^{(-j)}.

Every member meets the start, goal and via points exactly, and these
constraints are affine, so their mean meets them exactly too. Position bounds
and a largest step are convex sets, so the mean of feasible members is feasible
as well. The mean is not the minimiser of one eq. (12) objective: it is an
estimator of the reproduction over training sets, not one cost balance.

Measured by ``scripts/balance_study.py`` (variant ``ens-bag``, which this class
reproduces to 1e-15; nested leave-one-out, mean / median SSE): LASA 245.8 / 157.8
(paper's MCCB 248.4 / 162.5), picking 0.0419 / 0.0299 (0.0490 / 0.0318),
pressing 0.0647 / 0.0400 (0.0803 / 0.0524; DMP 0.0709), pushing 0.1041 / 0.1024
(0.1226 / 0.1075): the lowest mean of the fixed weightings, the paper's MCCB,
ProMP and DMP on all four, and a lower median than the paper's MCCB on each.
Fit: N paper fits on N - 1 demonstrations, 0.53 s for 6 x 100 x 3 (paper: 0.09 s).
Not yet saved by :mod:`mccb.persistence`.

>>> import numpy as np
>>> t = np.linspace(0, 1, 40)
>>> D = np.stack([np.c_[t, np.sin(np.pi * t) * (1 + 0.1 * j)] for j in range(4)])
>>> model = BaggedMCCB(n_components=3).fit(D)
>>> X = model.reproduce([0.0, 0.1], [1.0, 0.0], via={20: [0.5, 1.2]})
>>> len(model.members_), bool(np.allclose(X[20], [0.5, 1.2]))
(4, True)
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from sklearn.base import BaseEstimator

from mccb.balancing import PAPER_BALANCE
from mccb.constraints import PointConstraints
from mccb.coordinates import Coordinate
from mccb.exceptions import InvalidInputError, NotFittedError
from mccb.model import MCCB, check_demonstrations
from mccb.threads import single_threaded

__all__ = ["BaggedMCCB"]


class BaggedMCCB(BaseEstimator):
    """The mean reproduction of the paper's MCCB over the N leave-one-out subsets.

    Args:
        n_components: Gaussian components of each member's GMMs (paper: 5).
        reg_covar: Covariance ridge of the members' GMMs and GMR.
        alpha_resolution: Grid step 1 / alpha_resolution of each member's alpha search.
        random_state: Seed of the members' GMM fits.
        coordinates: The coordinate systems (default: Cartesian, tangent, Laplacian).

    Attributes:
        members_: The N fitted :class:`~mccb.model.MCCB` models, member j without demonstration j.
        alphas_: (N, C) the members' preferential weights.
        n_nodes_, n_dims_: T and n of the demonstrations.
    """

    enforces = frozenset({"start", "goal", "via", "bounds"})

    def __init__(
        self,
        n_components: int = 5,
        reg_covar: float = 1e-6,
        alpha_resolution: int = 20,
        random_state: int | None = 0,
        coordinates: Sequence[Coordinate] | None = None,
    ) -> None:
        self.n_components = n_components
        self.reg_covar = reg_covar
        self.alpha_resolution = alpha_resolution
        self.random_state = random_state
        self.coordinates = coordinates

    def fit(self, D, via_nodes: Sequence[int] | None = None) -> "BaggedMCCB":
        """Fit one paper MCCB per leave-one-out subset of the demonstrations.

        Raises:
            InvalidInputError: fewer than 3 demonstrations (each subset needs 2), or
                what :meth:`MCCB.fit` rejects.
        """
        D = check_demonstrations(D, "BaggedMCCB")
        if D.shape[0] < 3:
            raise InvalidInputError(
                f"BaggedMCCB needs at least 3 demonstrations (each leave-one-out subset needs 2), "
                f"got {D.shape[0]}; use MCCB(weights='paper') instead"
            )
        with single_threaded():
            self.members_ = [
                MCCB(self.n_components, PAPER_BALANCE, self.reg_covar, self.alpha_resolution, self.random_state,
                     self.coordinates).fit(np.delete(D, j, axis=0), via_nodes=via_nodes)
                for j in range(D.shape[0])
            ]
        self.alphas_ = np.stack([m.alpha_ for m in self.members_])
        self.n_nodes_, self.n_dims_ = D.shape[1], D.shape[2]
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "members_"):
            raise NotFittedError("this BaggedMCCB model is not fitted yet: call fit(D) first")

    def reproduce(self, start, goal, via=None, *, lower=None, upper=None, max_step: float | None = None) -> np.ndarray:
        """The mean of the members' reproductions (see :meth:`MCCB.reproduce` for the arguments).

        Raises:
            InvalidInputError, InfeasibleProblemError, SolverError: as :meth:`MCCB.reproduce`.
        """
        self._check_fitted()
        PointConstraints.from_points(start, goal, via, self.n_nodes_, self.n_dims_)  # the error names the problem
        X = np.mean([m.reproduce(start, goal, via, lower=lower, upper=upper, max_step=max_step)
                     for m in self.members_], axis=0)
        return X

    def reproduce_batch(self, starts, goals, via=None) -> np.ndarray:
        """Many reproductions with the same via nodes (see :meth:`MCCB.reproduce_batch`)."""
        self._check_fitted()
        return np.mean([m.reproduce_batch(starts, goals, via) for m in self.members_], axis=0)
