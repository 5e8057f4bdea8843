"""Constraints on a reproduction: eq. (13), :math:`P_x X = X^*`, and inequalities.

The paper's linear constraints fix the positions of chosen nodes: the start
(node 0), the goal (node T-1) and any via points. :math:`P_x` is then a row
selection of the identity, which :class:`PointConstraints` stores as the node
indices and their (m, n) target positions :math:`X^*`.

On a real robot a user also needs inequalities, which :class:`Bounds` holds:
per-axis position bounds :math:`l \\le x(t) \\le u` (e.g. stay above the table)
and a bound on the step between consecutive nodes,
:math:`\\lVert x(t+1) - x(t) \\rVert_2 \\le s_{\\max}`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence, Union

import numpy as np

from mccb.exceptions import InfeasibleProblemError, InvalidInputError
from mccb.validation import check_via_nodes

__all__ = ["PointConstraints", "Bounds", "ViaPoints"]

#: Via points: a mapping {node: point} or a sequence of (node, point) pairs.
ViaPoints = Union[Mapping[int, Sequence[float]], Sequence[tuple[int, Sequence[float]]], None]


def _point(value, n_dims: int, what: str) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{what} must be a point of {n_dims} numbers, got {value!r}") from exc
    if p.shape != (n_dims,):
        raise InvalidInputError(f"{what} must be a point of dimension {n_dims}, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InvalidInputError(f"{what} must be finite, got {p}")
    return p


@dataclass(frozen=True)
class PointConstraints:
    """Fixed node positions: ``X[nodes[i]] == values[i]``.

    Attributes:
        nodes: (m,) sorted, distinct node indices.
        values: (m, n) target positions.
    """

    nodes: np.ndarray
    values: np.ndarray

    @classmethod
    def from_points(cls, start, goal, via: ViaPoints, n_nodes: int, n_dims: int) -> "PointConstraints":
        """Start at node 0, goal at node T-1, and via points at their nodes.

        Raises:
            InvalidInputError: a point of the wrong dimension or not finite, a
                via node outside [0, T-1], or two different points at one node.
        """
        pairs: list[tuple[int, np.ndarray, str]] = [
            (0, _point(start, n_dims, "start"), "start"),
            (n_nodes - 1, _point(goal, n_dims, "goal"), "goal"),
        ]
        if via is not None:
            items = via.items() if isinstance(via, Mapping) else via
            for item in items:
                try:
                    node, point = item
                except (TypeError, ValueError) as exc:
                    raise InvalidInputError(
                        f"via points must be a dict {{node: point}} or (node, point) pairs, got {item!r}"
                    ) from exc
                (node,) = check_via_nodes([node], n_nodes)
                pairs.append((node, _point(point, n_dims, f"via point at node {node}"), f"via node {node}"))
        chosen: dict[int, tuple[np.ndarray, str]] = {}
        for node, point, label in pairs:
            if node in chosen:
                other, other_label = chosen[node]
                if not np.allclose(other, point, rtol=0.0, atol=1e-12):
                    raise InvalidInputError(
                        f"node {node} is given two different points: {other_label} {other.tolist()} "
                        f"and {label} {point.tolist()}"
                    )
                continue
            chosen[node] = (point, label)
        nodes = np.array(sorted(chosen), dtype=int)
        values = np.array([chosen[k][0] for k in nodes]).reshape(len(nodes), n_dims)
        return cls(nodes=nodes, values=values)


@dataclass(frozen=True)
class Bounds:
    """Inequality constraints of a reproduction.

    Attributes:
        lower: (T, n) lower bounds, ``-inf`` where unbounded.
        upper: (T, n) upper bounds, ``+inf`` where unbounded.
        max_step: Largest Euclidean step between consecutive nodes, or None.
    """

    lower: np.ndarray
    upper: np.ndarray
    max_step: float | None

    @classmethod
    def from_user(cls, lower, upper, max_step, n_nodes: int, n_dims: int) -> "Bounds | None":
        """Bounds from ``lower``/``upper`` of shape (n,) or (T, n), or None if all are absent."""
        if lower is None and upper is None and max_step is None:
            return None
        lo = cls._bound(lower, -np.inf, "lower", n_nodes, n_dims)
        hi = cls._bound(upper, np.inf, "upper", n_nodes, n_dims)
        bad = np.argwhere(lo > hi)
        if len(bad):
            t, d = bad[0]
            raise InfeasibleProblemError(f"lower bound {lo[t, d]} exceeds upper bound {hi[t, d]} at node {t}, axis {d}")
        if max_step is not None:
            max_step = float(max_step)
            if not np.isfinite(max_step) or max_step <= 0:
                raise InvalidInputError(f"max_step must be a positive finite number, got {max_step}")
        return cls(lower=lo, upper=hi, max_step=max_step)

    @staticmethod
    def _bound(value, fill: float, what: str, n_nodes: int, n_dims: int) -> np.ndarray:
        if value is None:
            return np.full((n_nodes, n_dims), fill)
        try:
            b = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"{what} must be numbers of shape ({n_dims},) or ({n_nodes}, {n_dims})") from exc
        if b.shape == (n_dims,):
            b = np.broadcast_to(b, (n_nodes, n_dims)).copy()
        if b.shape != (n_nodes, n_dims):
            raise InvalidInputError(f"{what} must have shape ({n_dims},) or ({n_nodes}, {n_dims}), got {b.shape}")
        if np.any(np.isnan(b)):
            raise InvalidInputError(f"{what} contains NaN; use -inf/inf for an unbounded axis")
        if fill < 0 and np.any(b == np.inf) or fill > 0 and np.any(b == -np.inf):
            raise InvalidInputError(f"{what} bound is infinite on the wrong side")
        return b

    def check_points(self, points: PointConstraints) -> None:
        """Raise :class:`InfeasibleProblemError` if a fixed point breaks the bounds.

        The message names the node and the axis, so the user can move the point.
        """
        for node, p in zip(points.nodes, points.values):
            low, high = self.lower[node], self.upper[node]
            for d in range(len(p)):
                if p[d] < low[d] - 1e-12 or p[d] > high[d] + 1e-12:
                    raise InfeasibleProblemError(
                        f"the point at node {node} has axis {d} = {p[d]:.6g}, outside its bounds "
                        f"[{low[d]:.6g}, {high[d]:.6g}]"
                    )
        if self.max_step is not None:
            for (a, pa), (b, pb) in zip(zip(points.nodes, points.values), zip(points.nodes[1:], points.values[1:])):
                need = float(np.linalg.norm(pb - pa))
                reach = (b - a) * self.max_step
                if need > reach + 1e-12:
                    raise InfeasibleProblemError(
                        f"nodes {a} and {b} are {need:.6g} apart, but {b - a} steps of at most "
                        f"max_step={self.max_step:.6g} reach only {reach:.6g}"
                    )
