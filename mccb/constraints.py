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
from mccb.validation import MAX_MAGNITUDE, as_real_array, check_magnitude, check_via_nodes

__all__ = ["PointConstraints", "Bounds", "ViaPoints", "batch_points"]

#: Via points: a mapping {node: point} or a sequence of (node, point) pairs.
ViaPoints = Union[Mapping[int, Sequence[float]], Sequence[tuple[int, Sequence[float]]], None]


def _point(value, n_dims: int, what: str) -> np.ndarray:
    try:
        p = as_real_array(value, what)
    except InvalidInputError as exc:
        raise InvalidInputError(f"{what} must be a point of {n_dims} real numbers, got {value!r} ({exc})") from None
    if p.shape != (n_dims,):
        raise InvalidInputError(f"{what} must be a point of dimension {n_dims}, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InvalidInputError(f"{what} must be finite, got {p}")
    return check_magnitude(p, what)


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


def batch_points(starts, goals, via, n_nodes: int, n_dims: int) -> tuple[np.ndarray, np.ndarray]:
    """Point constraints of a batch of B reproductions that share their nodes.

    Args:
        starts, goals: (B, n) positions of node 0 and node T-1.
        via: None, ``{node: points}`` with points of shape (B, n) (or (n,), the
            same for all), or a sequence of B mappings ``{node: point}`` with
            the same nodes.

    Returns:
        ``nodes`` (m,) sorted and ``values`` (B, m, n).

    Raises:
        InvalidInputError: wrong shapes, non-finite values, a node outside
            [0, T-1], mappings with different nodes, or two different points
            at one node.
    """
    S = _batch_array(starts, None, n_dims, "starts")
    B = S.shape[0]
    G = _batch_array(goals, B, n_dims, "goals")
    if via is None:
        via = {}
    if not isinstance(via, Mapping):
        rows = list(via)
        if len(rows) != B:
            raise InvalidInputError(f"via must hold one mapping per reproduction ({B}), got {len(rows)}")
        keys = [sorted(int(k) for k in r) for r in rows]
        if any(k != keys[0] for k in keys):
            raise InvalidInputError("every reproduction of a batch needs via points at the same nodes; "
                                    "group them by via nodes or call reproduce() for each")
        via = {k: np.stack([as_real_array(r[k], f"via point at node {k}") for r in rows]) for k in keys[0]} if B else {}
    items: dict[int, np.ndarray] = {}
    for node, points in via.items():
        if isinstance(node, (bool, np.bool_)) or int(node) != node:
            raise InvalidInputError(f"a via node must be an integer index, got {node!r}")
        node = int(node)
        if not 0 <= node <= n_nodes - 1:
            raise InvalidInputError(f"via node {node} is outside [0, {n_nodes - 1}]")
        items[node] = _batch_array(points, B, n_dims, f"via points at node {node}")
    for node, given, name in ((0, S, "starts"), (n_nodes - 1, G, "goals")):
        if node in items:
            bad = np.flatnonzero(np.any(np.abs(items[node] - given) > 1e-12, axis=1))
            if len(bad):
                raise InvalidInputError(f"node {node} is given two different points in reproduction {bad[0]}: "
                                        f"{name} and a via point")
        items[node] = given
    nodes = np.array(sorted(items), dtype=int)
    values = np.stack([items[k] for k in nodes], axis=1) if B else np.zeros((0, len(nodes), n_dims))
    return nodes, values


def _batch_array(value, B: int | None, n_dims: int, what: str) -> np.ndarray:
    try:
        a = as_real_array(value, what)
    except InvalidInputError as exc:
        raise InvalidInputError(f"{what} must be real numbers of shape (B, {n_dims}): {exc}") from None
    if B is not None and a.shape == (n_dims,):
        a = np.broadcast_to(a, (B, n_dims))
    if a.ndim != 2 or a.shape[1] != n_dims or (B is not None and a.shape[0] != B):
        want = f"({'B' if B is None else B}, {n_dims})"
        raise InvalidInputError(f"{what} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidInputError(f"{what} must be finite; row {np.argwhere(~np.isfinite(a))[0][0]} is not")
    return check_magnitude(a, what)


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
            max_step = float(as_real_array(max_step, "max_step"))
            if not np.isfinite(max_step) or max_step <= 0:
                raise InvalidInputError(f"max_step must be a positive finite number, got {max_step}")
            if max_step > MAX_MAGNITUDE:
                raise InvalidInputError(f"max_step {max_step:.3g} is larger than mccb computes with "
                                        f"({MAX_MAGNITUDE:.0e}); leave it out for no limit on the step")
        return cls(lower=lo, upper=hi, max_step=max_step)

    @staticmethod
    def _bound(value, fill: float, what: str, n_nodes: int, n_dims: int) -> np.ndarray:
        if value is None:
            return np.full((n_nodes, n_dims), fill)
        try:
            b = as_real_array(value, what)
        except InvalidInputError as exc:
            raise InvalidInputError(f"{what} must be real numbers of shape ({n_dims},) or ({n_nodes}, {n_dims}): "
                                    f"{exc}") from None
        if b.shape == (n_dims,):
            b = np.broadcast_to(b, (n_nodes, n_dims)).copy()
        if b.shape != (n_nodes, n_dims):
            raise InvalidInputError(f"{what} must have shape ({n_dims},) or ({n_nodes}, {n_dims}), got {b.shape}")
        if np.any(np.isnan(b)):
            raise InvalidInputError(f"{what} contains NaN; use -inf/inf for an unbounded axis")
        if fill < 0 and np.any(b == np.inf) or fill > 0 and np.any(b == -np.inf):
            raise InvalidInputError(f"{what} bound is infinite on the wrong side")
        finite = np.isfinite(b)
        if np.any(np.abs(b[finite]) > MAX_MAGNITUDE):
            raise InvalidInputError(f"{what} bound {float(np.max(np.abs(b[finite]))):.3g} is larger than mccb computes "
                                    f"with ({MAX_MAGNITUDE:.0e}); use {'-' if fill < 0 else ''}inf for an unbounded axis")
        return b

    def check_points(self, points: PointConstraints) -> None:
        """Raise :class:`InfeasibleProblemError` if a fixed point breaks the bounds.

        The message names the node and the axis, so the user can move the point.
        """
        low, high = self.lower[points.nodes], self.upper[points.nodes]
        bad = np.argwhere((points.values < low - 1e-12) | (points.values > high + 1e-12))
        if len(bad):
            i, d = bad[0]
            node, p = points.nodes[i], points.values[i]
            raise InfeasibleProblemError(
                f"the point at node {node} has axis {d} = {p[d]:.6g}, outside its bounds "
                f"[{low[i, d]:.6g}, {high[i, d]:.6g}]"
            )
        if self.max_step is not None and len(points.nodes) > 1:
            need = np.linalg.norm(np.diff(points.values, axis=0), axis=1)
            reach = np.diff(points.nodes) * self.max_step
            bad = np.flatnonzero(need > reach + 1e-12)
            if len(bad):
                k = bad[0]
                a, b = points.nodes[k], points.nodes[k + 1]
                raise InfeasibleProblemError(
                    f"nodes {a} and {b} are {need[k]:.6g} apart, but {b - a} steps of at most "
                    f"max_step={self.max_step:.6g} reach only {reach[k]:.6g}"
                )
