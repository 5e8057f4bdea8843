"""What the robot perceives of the props: their targets, late and with noise.

A plan takes its goal and via points from the props (:meth:`~sim.skills.base.SkillLayout.targets`);
on a real arm they come from a perception system, which sees the props late and not exactly.
:class:`Perception` models both:

* **latency**: at time t the robot sees the world as it was at :math:`t - \\ell` (before the
  rollout, as at its start: the world stands still until it begins);
* **noise**: each perceived target point (the goal, each via point) is off by
  :math:`\\epsilon \\sim \\mathcal{N}(0, \\sigma^2 I_3)`, drawn anew each time the point's true
  position changes and held while it stays (a perception error of where a prop stands, not
  frame-to-frame jitter: jitter a filter would average away, this error it cannot), from
  ``numpy.random.default_rng([*seed, j, version])`` for point j, so a scene's draws are the same
  in any process.

:class:`Perceiver` applies a perception to a world's history: the layouts it had and since when
(:class:`sim.skills.world.WorldTimeline`).

>>> from sim.skills import PushingLayout
>>> seen = Perceiver(Perception(noise_m=0.002), lambda: [(float("-inf"), PushingLayout())], seed=(0, 3))
>>> goal, via = seen.targets(0.0)
>>> bool(0 < abs(goal - PushingLayout().goal).max() < 0.01), via.shape
(True, (1, 3))
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from sim.exceptions import SimInputError
from sim.skills.base import SkillLayout

__all__ = ["Perception", "Perceiver", "PERFECT"]


@dataclass(frozen=True)
class Perception:
    """How the robot perceives the props' targets: ``noise_m``, the standard deviation of each
    coordinate of a perceived point (m), and ``latency_s``, the delay from the world to the plan (s)."""

    noise_m: float = 0.0
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        for name, what in (("noise_m", "the perception noise (a standard deviation, m)"),
                           ("latency_s", "the perception latency (s)")):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value < 0:
                raise SimInputError(f"{what} must be a finite number >= 0, got {value!r}")


#: Exact and immediate.
PERFECT = Perception()


class Perceiver:
    """A :class:`Perception` of a world's history (see the module doc).

    Args:
        perception: noise and latency.
        history: returns the world's layouts so far, ``[(since, layout), ...]`` in time order, the first
            since ``-inf``.
        seed: the scene's seed (e.g. ``(seed, k)``), for the noise draws.
    """

    def __init__(self, perception: Perception, history: Callable[[], Sequence[tuple[float, SkillLayout]]],
                 seed: Sequence[int]):
        self.perception, self.history, self.seed = perception, history, tuple(int(s) for s in seed)
        self._versions: list[np.ndarray] = []
        self._points: list[np.ndarray] = []
        self._noise: dict[tuple[int, int], np.ndarray] = {}

    def _update(self, layouts: Sequence[tuple[float, SkillLayout]]) -> None:
        """Per layout of the history, its target points and how often each has changed."""
        for _, layout in layouts[len(self._points):]:
            t = layout.targets()
            points = np.concatenate([t["goal"][None, :], t["via"].reshape(-1, 3)])
            if self._points:
                changed = np.any(points != self._points[-1], axis=1)
                self._versions.append(self._versions[-1] + changed)
            else:
                self._versions.append(np.zeros(len(points), dtype=int))
            self._points.append(points)

    def _error(self, j: int, version: int) -> np.ndarray:
        key = (j, version)
        if key not in self._noise:
            rng = np.random.default_rng([*self.seed, j, version])
            self._noise[key] = rng.normal(0.0, self.perception.noise_m, 3)
        return self._noise[key]

    def targets(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The goal (3,) and via points (n_via, 3) the robot perceives at time ``t`` (skill frame)."""
        layouts = self.history()
        self._update(layouts)
        seen = t - self.perception.latency_s
        i = max(i for i, (since, _) in enumerate(layouts) if since <= seen or i == 0)
        points = self._points[i]
        if self.perception.noise_m > 0:
            points = points + np.stack([self._error(j, int(v)) for j, v in enumerate(self._versions[i])])
        return points[0], points[1:]
