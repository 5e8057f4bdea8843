"""The metric table: every score mccb reports, as entries that carry what a table needs.

Like scikit-learn's ``metrics._scorer``: the metric *functions* live in
:mod:`mccb.metrics` (and :func:`mccb.baselines.constraint_error`); this module
wraps each in a :class:`Metric` with its label, the dimensions it applies to
(SEA is defined for 2-D curves only), its kind (kinematic, geometric, or a
constraint check), its units and how a table shows it. ``mccb evaluate``
builds its columns from :data:`METRICS`; a new metric is one function and one
:func:`register_metric` call.

>>> [m.name for m in metrics_for(2)]
['sse', 'dtwd', 'fd', 'sea', 'constraint_error']
>>> [m.name for m in metrics_for(3)]
['sse', 'dtwd', 'fd', 'constraint_error']
>>> METRICS["sea"].label, METRICS["sea"].dims
('SEA', (2,))
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from mccb import metrics as _m
from mccb.baselines import constraint_error
from mccb.exceptions import InvalidInputError

__all__ = ["Metric", "METRICS", "register_metric", "unregister_metric", "metrics_for", "KINDS"]

#: What a metric measures: time-aligned error, shape error, or how far the constraints are missed.
KINDS = ("kinematic", "geometric", "constraint")


@dataclass(frozen=True)
class Metric:
    """One entry of the metric table.

    Attributes:
        name: Column value in the result files.
        label: Column heading in tables and figures.
        func: ``func(X, reference)`` for kinematic and geometric metrics,
            ``func(X, start, goal, via)`` for constraint metrics; returns a float.
        kind: One of :data:`KINDS`.
        dims: Dimensions n it is defined for (None: any).
        squared: Its value is in squared units (SSE, SEA) rather than lengths.
        ranked: Tables mark the lowest mean in bold (not for a constraint check,
            which the constrained methods all meet to round-off).
        summary: ``"full"`` (mean ± std, median) or ``"mean"`` in Markdown tables.
    """

    name: str
    label: str
    func: Callable[..., float]
    kind: str = "geometric"
    dims: tuple[int, ...] | None = None
    squared: bool = False
    ranked: bool = True
    summary: str = "full"

    def applies_to(self, n_dims: int) -> bool:
        return self.dims is None or n_dims in self.dims

    def score(self, X: np.ndarray, reference: np.ndarray, start: Any, goal: Any, via: Any) -> float:
        """The metric of reproduction X, against ``reference`` or its constraints."""
        if self.kind == "constraint":
            return float(self.func(X, start, goal, via))
        return float(self.func(X, reference))


#: name -> :class:`Metric`, in the order of every result table.
METRICS: dict[str, Metric] = {}


def register_metric(metric: Metric) -> Metric:
    """Add ``metric`` to :data:`METRICS` (at the end).

    Raises:
        InvalidInputError: the name is taken, or the kind or summary is unknown.
    """
    if metric.name in METRICS:
        raise InvalidInputError(f"a metric named {metric.name!r} is already registered")
    if metric.kind not in KINDS:
        raise InvalidInputError(f"unknown metric kind {metric.kind!r}; choose from {', '.join(KINDS)}")
    if metric.summary not in ("full", "mean"):
        raise InvalidInputError(f"summary must be 'full' or 'mean', got {metric.summary!r}")
    METRICS[metric.name] = metric
    return metric


def unregister_metric(name: str) -> None:
    """Remove a metric (for tests that register a toy one)."""
    METRICS.pop(name, None)


def metrics_for(n_dims: int) -> tuple[Metric, ...]:
    """The registered metrics defined for n-dimensional trajectories, in table order."""
    return tuple(m for m in METRICS.values() if m.applies_to(n_dims))


def _constraint_error(X: Any, start: Any, goal: Any, via: Mapping[int, Any] | None) -> float:
    return constraint_error(X, start, goal, via)


register_metric(Metric("sse", "SSE", _m.sse, kind="kinematic", squared=True))
register_metric(Metric("dtwd", "DTWD", _m.dtwd, kind="geometric"))
register_metric(Metric("fd", "FD", _m.frechet, kind="geometric"))
register_metric(Metric("sea", "SEA", _m.sea, kind="kinematic", dims=(2,), squared=True))
register_metric(Metric("constraint_error", "constraint error", _constraint_error, kind="constraint",
                       ranked=False, summary="mean"))
