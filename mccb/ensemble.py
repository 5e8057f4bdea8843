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

Its GMM size K is chosen by the members themselves (``n_components="auto"``, the
default, :mod:`mccb.components`): the members of each candidate K reproduce the
demonstration they did not see, and the K of least mean held-out error is kept,
with its members. At the paper protocol's K = 5 the ensemble smooths away short
features of a skill (the lift after the first RAIL magnet); the chosen K keeps them.

Measured with ``scripts/balance_study.py`` (nested leave-one-out: every member and
every choice of K sees the training fold only; mean / median SSE; variant
``ens-cvk``), against the paper's balance:

=========  ==================  ==================  ============================
dataset    ensemble, K by CV   paper's balance     best other method
=========  ==================  ==================  ============================
LASA       216.1 / 134.0       248.4 / 162.5       uniform 278.3
picking    0.0385 / 0.0227     0.0490 / 0.0318     uniform 0.0529
pressing   0.0650 / 0.0416     0.0803 / 0.0524     DMP 0.0709
pushing    0.0950 / 0.0848     0.1226 / 0.1075     ProMP 0.2649
=========  ==================  ==================  ============================

With fewer than :data:`MIN_DEMONSTRATIONS` demonstrations the model is the
paper's MCCB alone (at K = 5): the wins above are measured with 6 and 7
demonstrations (members of 5 and 6), and members of two or three demonstrations
estimate their GMMs' spread from too few samples (with 3 pressing demonstrations
from ``mccb sim demonstrate``, the ensemble failed a new scene the paper's model
passed). Fitting costs |K| N + 1 paper fits (31 for six demonstrations and the five
candidate sizes), the |K| N fitted together (:meth:`mccb.MCCB.fit_together`: their GMMs' EM in
batches, their alpha searches side by side, to the same numbers as one fit each): on RAIL
picking at 100 nodes 0.68 s against 2.71 s for the earlier one-fit-after-the-other code
(``scripts/bench_core.py --reference``, interleaved fresh processes, load 1.5 to 4.8; pressing
1.05 s against 5.32 s, pushing 1.67 s against 7.66 s in the same run, as the load rose). With
``fit(..., executor=LocalExecutor(2))`` each model is one task, fitted alone: 0.78 s, no faster
than in one process. At a fixed ``n_components`` it costs N + 1 (0.15 s).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["ENSEMBLE", "MIN_DEMONSTRATIONS", "fit_members", "fit_subsets", "mean_reproduction"]

#: The balance name of the ensemble (``MCCB(weights="ensemble")``).
ENSEMBLE = "ensemble"
#: Fewest demonstrations for an ensemble (members of four or more; see the module doc).
MIN_DEMONSTRATIONS = 5


def fit_members(make_member: Callable[[], Any], D: np.ndarray, via_nodes: Sequence[int],
                executor: Any = None) -> list[Any]:
    """The model on each leave-one-out subset: member j never sees demonstration j.

    Args:
        make_member: Returns an unfitted model (for the ensemble, with the paper's balance).
        D: (N, T, n) demonstrations, N >= :data:`MIN_DEMONSTRATIONS`.
        via_nodes: The via nodes every member balances on.
        executor: An :class:`mccb.parallel.Executor` to fit the members on, one task each
            (None: here, one after the other); the members are the same either way.
    """
    return fit_subsets([(make_member(), np.delete(D, j, axis=0)) for j in range(D.shape[0])], via_nodes, executor)


def fit_subsets(jobs: Sequence[tuple[Any, np.ndarray]], via_nodes: Sequence[int], executor: Any = None) -> list[Any]:
    """``[model.fit(D_j, via_nodes) for model, D_j in jobs]``, here or on ``executor``.

    Here, models of one class that fit many at once (a ``fit_together(models, datasets,
    via_nodes)`` classmethod, as :meth:`mccb.MCCB.fit_together`: the same models, faster) are
    fitted so; on ``executor``, one task each.
    """
    via = [int(v) for v in via_nodes]
    if executor is None:
        kinds = {type(model) for model, _ in jobs}
        together = getattr(next(iter(kinds)), "fit_together", None) if len(kinds) == 1 else None
        if together is not None:
            return together([model for model, _ in jobs], [D_j for _, D_j in jobs], via)
        return [model.fit(D_j, via_nodes=via) for model, D_j in jobs]
    return executor.map(_fit_job, [(type(model), model.get_params(deep=False), D_j, via) for model, D_j in jobs])


def _fit_job(job: tuple[Any, dict, np.ndarray, list[int]]) -> Any:
    cls, params, D, via = job
    return cls(**params).fit(D, via_nodes=via)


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
