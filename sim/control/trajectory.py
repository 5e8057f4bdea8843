"""Time parametrisation of a Cartesian trajectory.

A reproduction is a sequence of ``T`` nodes :math:`x_0, \\dots, x_{T-1} \\in \\mathbb{R}^3`
without timing. :class:`TimedTrajectory` spreads the nodes uniformly over a duration
``D`` (node ``n`` at :math:`t_n = n D / (T-1)`, the same uniform-in-time resampling the
demonstrations went through) and interpolates them with a cubic spline that starts and
ends at rest (:math:`\\dot x(0) = \\dot x(D) = 0`), so the commanded tool path is
:math:`C^2` and can be sampled at any control rate.

Example::

    >>> import numpy as np
    >>> X = np.stack([np.linspace(0.4, 0.6, 20), np.zeros(20), np.full(20, 0.3)], axis=1)
    >>> traj = TimedTrajectory(X, duration=2.0)
    >>> traj.position(1.0).round(3).tolist()
    [0.5, 0.0, 0.3]
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline

from sim.exceptions import SimInputError, InvalidTrajectoryError

__all__ = ["TimedTrajectory", "validate_trajectory", "default_duration", "DEFAULT_SPEED", "MIN_DURATION"]

#: Tool speed (m/s) used to pick a duration when the caller gives none.
DEFAULT_SPEED = 0.12
#: Shortest duration (s) chosen by :func:`default_duration`.
MIN_DURATION = 2.0


def validate_trajectory(X: npt.ArrayLike, name: str = "trajectory") -> np.ndarray:
    """Return ``X`` as a float ``(T, 3)`` array or raise :class:`InvalidTrajectoryError`."""
    try:
        arr = np.asarray(X, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidTrajectoryError(f"{name} is not numeric: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidTrajectoryError(f"{name} must have shape (T, 3), got {arr.shape}")
    if arr.shape[0] < 2:
        raise InvalidTrajectoryError(f"{name} needs at least 2 nodes, got {arr.shape[0]}")
    bad = ~np.isfinite(arr)
    if bad.any():
        rows = sorted(set(np.nonzero(bad)[0].tolist()))
        raise InvalidTrajectoryError(
            f"{name} has NaN or infinite values at node(s) {rows[:10]}{'...' if len(rows) > 10 else ''}"
        )
    return arr


def default_duration(X: np.ndarray, speed: float = DEFAULT_SPEED) -> float:
    """Duration (s) that moves along the polyline ``X`` at ``speed`` m/s, at least 2 s."""
    length = float(np.linalg.norm(np.diff(X, axis=0), axis=1).sum())
    return max(MIN_DURATION, length / speed)


class TimedTrajectory:
    """A ``(T, 3)`` trajectory spread uniformly over ``duration`` seconds (see module doc)."""

    def __init__(self, X: npt.ArrayLike, duration: float | None = None):
        self.nodes = validate_trajectory(X)
        if duration is None:
            duration = default_duration(self.nodes)
        duration = float(duration)
        if not np.isfinite(duration) or duration <= 0.0:
            raise SimInputError(f"duration must be a positive number of seconds, got {duration}")
        self.duration = duration
        self.node_times = np.linspace(0.0, duration, len(self.nodes))
        self._spline = CubicSpline(self.node_times, self.nodes, axis=0, bc_type="clamped")
        self._velocity = self._spline.derivative()

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    def node_time(self, node: int) -> float:
        """Time (s) at which node ``node`` is commanded."""
        return float(self.node_times[node])

    def position(self, t: npt.ArrayLike) -> np.ndarray:
        """Commanded tool position at time(s) ``t``, clamped to ``[0, duration]``."""
        return self._spline(np.clip(t, 0.0, self.duration))

    def velocity(self, t: npt.ArrayLike) -> np.ndarray:
        """Commanded tool velocity at time(s) ``t`` (zero outside ``[0, duration]``)."""
        t = np.asarray(t, dtype=float)
        v = self._velocity(np.clip(t, 0.0, self.duration))
        outside = (t < 0.0) | (t > self.duration)
        return np.where(np.asarray(outside)[..., None], 0.0, v) if np.ndim(t) else (0.0 * v if outside else v)
