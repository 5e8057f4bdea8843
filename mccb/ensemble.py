"""The default balance: the mean reproduction of the paper's MCCB over the leave-one-out subsets.

The paper's balance (eqs. 19-21) chooses alpha by the least *training* error. Held
out, the alpha it picks and the GMR encodings it balances vary from one training set
to the next, and on some skills (RAIL pressing) that variation costs more than
the balance gains. ``MCCB(weights="ensemble")`` -- the default, ``"mccb"`` /
``"auto"`` -- averages the variation out in the reproduction itself (bagging by
the jackknife): for the N demonstrations :math:`D = \\{X_d^1, \\dots, X_d^N\\}`,
member j is the paper's MCCB fitted on :math:`D \\setminus X_d^j` (its own encoding,
:math:`\\beta^{(-j)}` of eq. 18 and :math:`\\alpha^{(-j)}` of eq. 19), and

.. math:: X_r = \\frac1N \\sum_{j=1}^{N} X_r^{(-j)} .

Every member meets the start, goal and via points exactly, and they are affine
constraints, so the mean meets them too (the fixed nodes are then set to their
values, so they hold to the last bit). Position bounds and a largest step
:math:`\\lVert x_{t+1} - x_t \\rVert \\le \\rho` are convex, so the mean of
feasible members is feasible. Departure from the paper: the mean is not the
minimiser of one eq. (12) objective; the model's own ``encoding_``, ``alpha_``
and ``weights_`` (the paper's balance on all N demonstrations) are kept for
:meth:`~mccb.model.MCCB.cost`, :meth:`~mccb.model.MCCB.with_weights` and display.

Measured with ``scripts/balance_study.py`` (nested leave-one-out: every member
is fitted on the training fold only; mean / median SSE; variant ``ens-bag``),
against the paper's balance:

=========  ==================  ==================  ============================
dataset    ensemble            paper's balance     best other method
=========  ==================  ==================  ============================
LASA       245.8 / 157.8       248.4 / 162.5       uniform 278.3
picking    0.0419 / 0.0299     0.0490 / 0.0318     uniform 0.0529
pressing   0.0647 / 0.0400     0.0803 / 0.0524     DMP 0.0709
pushing    0.1041 / 0.1024     0.1226 / 0.1075     ProMP 0.2649
=========  ==================  ==================  ============================

With fewer than :data:`MIN_DEMONSTRATIONS` demonstrations the model is the
paper's MCCB alone: the wins above are measured with 6 and 7 demonstrations
(members of 5 and 6), and members of two or three demonstrations estimate their
GMMs' spread from too few samples (with 3 pressing demonstrations from
``mccb sim demonstrate``, the ensemble failed a new scene the paper's model passed). Fitting costs N + 1 paper fits: 0.5 s for six
demonstrations of 100 nodes.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["ENSEMBLE", "MIN_DEMONSTRATIONS", "fit_members", "mean_reproduction"]

#: The balance name of the ensemble (``MCCB(weights="ensemble")``).
ENSEMBLE = "ensemble"
#: Fewest demonstrations for an ensemble (members of four or more; see the module doc).
MIN_DEMONSTRATIONS = 5


def fit_members(make_member: Callable[[], Any], D: np.ndarray, via_nodes: Sequence[int]) -> list[Any]:
    """The paper's MCCB on each leave-one-out subset: member j never sees demonstration j.

    Args:
        make_member: Returns an unfitted model with the paper's balance.
        D: (N, T, n) demonstrations, N >= :data:`MIN_DEMONSTRATIONS`.
        via_nodes: The via nodes every member balances on.
    """
    return [make_member().fit(np.delete(D, j, axis=0), via_nodes=list(via_nodes)) for j in range(D.shape[0])]


def mean_reproduction(members: Sequence[Any], nodes: np.ndarray, values: np.ndarray,
                      reproduce: Callable[[Any], np.ndarray]) -> np.ndarray:
    """The mean of ``reproduce(member)`` over the members, with the fixed nodes set to their values.

    ``reproduce`` returns one (T, n) (or (B, T, n)) reproduction per member, each
    equal to ``values`` (m, n) (or (B, m, n)) at ``nodes``; their mean equals them up
    to rounding, and is set to them exactly.
    """
    X = np.mean([reproduce(m) for m in members], axis=0)
    X[..., nodes, :] = values
    return X
