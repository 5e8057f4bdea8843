"""Switching to a new plan mid-rollout: a commanded path that stays C2, and the controller that re-plans.

**Joining two plans.** At time :math:`t_s` the commanded path :math:`p_{old}` (a
:class:`~sim.control.trajectory.TimedTrajectory`, C2) is joined to a new one :math:`p_{new}` over a
blend of :math:`\\tau` seconds,

.. math:: p(t) = p_{old}(t) + s\\!\\left(\\tfrac{t - t_s}{\\tau}\\right) \\bigl(p_{new}(t) - p_{old}(t)\\bigr),
          \\qquad s(\\sigma) = 10\\sigma^3 - 15\\sigma^4 + 6\\sigma^5 \\text{ on } [0, 1],

:math:`s = 0` before and 1 after: the quintic smoothstep, whose first and second derivatives vanish
at both ends (the minimum-jerk profile, Flash and Hogan 1985), so :math:`p`, :math:`\\dot p` and
:math:`\\ddot p` are continuous at :math:`t_s` and :math:`t_s + \\tau` (:math:`p` equals
:math:`p_{old}` to second order at the start and :math:`p_{new}` from the end on). A switch during
a blend blends from the blended path, so any number of switches keeps the path C2. Joint limits
and speeds stay the tracker's IK's business: it follows :math:`p` under its configuration and
velocity limits at the control rate (:mod:`sim.control.tracker`).

**Re-planning.** :class:`ReplanningController` is called at every control tick with the time; it
asks what the robot perceives (``perceive(t)``: the goal and via points, skill frame) and, when
that changed, re-plans from the executed prefix with a core re-planner (:mod:`mccb.replanning`):
the nodes up to the one the path is heading to are kept, the new plan is timed as the first one
(node n at :math:`n D / (T - 1)`) and joined to the commanded path as above.

>>> import numpy as np
>>> from sim.control.trajectory import TimedTrajectory
>>> X = np.stack([np.linspace(0.4, 0.6, 20), np.zeros(20), np.full(20, 0.3)], axis=1)
>>> path = SwitchedPath(TimedTrajectory(X, 2.0), blend_s=0.2)
>>> path.switch(1.0, TimedTrajectory(X + [0.0, 0.05, 0.0], 2.0))
>>> bool(np.allclose(path.position(1.0), X[0] + (X[-1] - X[0]) / 2)), round(float(path.position(1.5)[1]), 3)
(True, 0.05)
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Mapping

import numpy as np

from sim.control.trajectory import TimedTrajectory
from sim.exceptions import SimInputError

__all__ = ["smoothstep", "SwitchedPath", "ReplanningController", "Replan", "DEFAULT_BLEND_S"]

#: Seconds over which a new plan is joined. Measured with a 5 cm mid-motion move in 20 scenes per skill
#: (``scripts/bench_stress.py --goal``): over 0.2 s, 7 of 20 pushing re-plans asked up to 2.2x Franka's
#: joint acceleration; over 0.5 s the largest of the 60 is 0.93x, and every scene still passes.
DEFAULT_BLEND_S = 0.5


def smoothstep(sigma: np.ndarray | float) -> np.ndarray | float:
    """:math:`10\\sigma^3 - 15\\sigma^4 + 6\\sigma^5` on [0, 1], 0 before, 1 after (C2)."""
    s = np.clip(sigma, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


class SwitchedPath:
    """The commanded path: a first plan, and the plans switched to since, each joined C2 (module doc).

    Args:
        first: the first plan (base frame).
        blend_s: seconds over which each new plan is joined.
    """

    def __init__(self, first: TimedTrajectory, blend_s: float = DEFAULT_BLEND_S):
        if isinstance(blend_s, bool) or not isinstance(blend_s, (int, float)) or not math.isfinite(blend_s) \
                or blend_s <= 0:
            raise SimInputError(f"the blend must be a positive number of seconds, got {blend_s!r}")
        self.blend_s = float(blend_s)
        self.duration = first.duration
        #: (time the switch starts, plan): the first plan's time is -inf (in force from the start)
        self.layers: list[tuple[float, TimedTrajectory]] = [(-math.inf, first)]

    @property
    def current(self) -> TimedTrajectory:
        """The plan switched to last."""
        return self.layers[-1][1]

    def switch(self, t: float, new: TimedTrajectory) -> None:
        """Join ``new`` to the path from time ``t`` on (over the blend)."""
        # layers whose blend ended by t are fully in force: everything before the last of them is gone
        done = [i for i, (ts, _) in enumerate(self.layers) if ts + self.blend_s <= t]
        if done:
            self.layers = [(-math.inf, self.layers[done[-1]][1])] + self.layers[done[-1] + 1:]
        self.layers.append((float(t), new))

    def position(self, t: float | np.ndarray) -> np.ndarray:
        """The commanded position at time(s) ``t`` (each plan clamped to its duration)."""
        p = self.layers[0][1].position(t)
        for ts, plan in self.layers[1:]:
            s = smoothstep((np.asarray(t, float) - ts) / self.blend_s)
            p = p + np.asarray(s)[..., None] * (plan.position(t) - p)
        return p


@dataclass(frozen=True)
class Replan:
    """One re-plan: when (s), the last node kept, the core re-solve's wall time and its thread's CPU time
    (ms; the CPU time leaves out what the scheduler gave other processes) and whether it had to impose
    the lower bound."""

    time_s: float
    node: int
    solve_ms: float
    bounded: bool
    cpu_ms: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"time_s": round(self.time_s, 6), "node": self.node, "bounded": self.bounded}


@dataclass
class ReplanningController:
    """Re-plans when the perceived goal or via points change (see the module doc).

    Attributes:
        replanner: a core re-planner (:func:`mccb.replanning.replanner`).
        perceive: ``perceive(t)`` -> ``(goal (3,), via (n_via, 3))`` as perceived at time t, skill frame.
        to_base: maps skill-frame points (k, 3) to the Panda base frame.
        plan: the plan now commanded, (T, 3), skill frame.
        via_nodes: the nodes of the via points.
        path: the commanded path (base frame) the tracker follows.
        lower: a lower bound (3,) the re-plans keep (skill frame; the table), or None.
        replans: what each re-plan did.
        on_switch: called with the new plan (skill frame) after each switch (e.g. to redraw a video's path).
    """

    replanner: Any
    perceive: Callable[[float], tuple[np.ndarray, np.ndarray]]
    to_base: Callable[[np.ndarray], np.ndarray]
    plan: np.ndarray
    via_nodes: tuple[int, ...]
    path: SwitchedPath
    lower: np.ndarray | None = None
    replans: list[Replan] = field(default_factory=list)
    on_switch: Callable[[np.ndarray], None] | None = None
    _seen: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._seen = self.perceive(0.0)

    def node_at(self, t: float) -> int:
        """The last node kept when re-planning at time ``t``: the one the path is heading to."""
        T = len(self.plan)
        spacing = self.path.duration / (T - 1)
        return int(min(T - 2, max(0, math.ceil(t / spacing - 1e-9))))

    def __call__(self, k: int, t: float) -> bool:
        """Perceive at time ``t`` (tick ``k``); re-plan and switch the path if what is seen changed."""
        goal, via = self.perceive(t)
        if np.array_equal(goal, self._seen[0]) and np.array_equal(via, self._seen[1]):
            return False
        self._seen = (goal, via)
        node = self.node_at(t)
        if node >= len(self.plan) - 2 and t >= self.path.duration:
            return False  # the motion is over: nothing left to re-plan
        with _collector_held():
            c0, t0 = time.thread_time(), time.perf_counter()
            new = self.replanner.replan(self.plan, node, goal, _via(self.via_nodes, via), lower=self.lower)
            solve_ms, cpu_ms = (time.perf_counter() - t0) * 1e3, (time.thread_time() - c0) * 1e3
        self.replans.append(Replan(float(t), node, solve_ms, bool(getattr(self.replanner, "last_bounded", False)),
                                   cpu_ms))
        self.plan = new
        self.path.switch(t, TimedTrajectory(self.to_base(new), self.path.duration))
        if self.on_switch is not None:
            self.on_switch(new)
        return True


@contextlib.contextmanager
def _collector_held() -> Iterator[None]:
    """Python's garbage collector held off during a re-solve, as a control loop holds it off during its
    time-critical step: a full collection of a process that built MuJoCo scenes took 55-120 ms, and one
    that started inside a re-plan was that re-plan's time (8.8 ms against 0.5 ms measured). It runs
    after the re-solve instead, when it is due."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _via(nodes: tuple[int, ...], points: np.ndarray) -> Mapping[int, np.ndarray]:
    return {int(n): p for n, p in zip(nodes, np.asarray(points).reshape(-1, 3))}
