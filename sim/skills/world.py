"""What happens around a rollout, and how the robot answers: the physics, props moved, the closed loop.

A :class:`World` is handed to :meth:`sim.api.Simulator.track` with a trajectory:

* ``physics``: scales on friction, prop masses and servo gains (:class:`sim.scene.physics.PhysicsScales`);
* ``moves``: props moved during the motion (:class:`sim.skills.variations.PropMove`, drawn by
  :class:`~sim.skills.variations.MidMove`), applied to the compiled scene at the first control tick
  at or after their time (:class:`WorldTimeline`, :func:`sim.scene.live.move_props`);
* ``loop``: the robot's closed loop (:class:`ClosedLoop`): it perceives the props through a
  :class:`~sim.skills.perception.Perception` and re-plans from the executed prefix whenever what it
  perceives changes (:class:`sim.control.online.ReplanningController`); without it the trajectory
  is tracked open loop, whatever the world does.

The verdict is the moved world's: the goal and the task predicate are the props' where they ended
up, and each via point is where its prop was when the tool was due there (its node's time): a via
point passed before its prop moved was passed where the prop then stood (pressing's first peg,
pressed before the base moved, stays pressed), one due after the move must be met where the prop went.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from sim.control.online import DEFAULT_BLEND_S
from sim.scene.live import move_props
from sim.scene.physics import NOMINAL_PHYSICS, PhysicsScales
from sim.scene.scene import Scene
from sim.skills.base import SkillLayout
from sim.skills.perception import PERFECT, Perception
from sim.skills.variations import PropMove

__all__ = ["World", "ClosedLoop", "WorldTimeline"]


@dataclass(frozen=True)
class ClosedLoop:
    """The robot re-plans as it perceives (see the module doc).

    Attributes:
        replanner: a core re-planner for the reproduction being tracked (:func:`mccb.replanning.replanner`).
        perception: how it perceives the props.
        seed: the scene's seed for the perception's noise (the same as the first plan's perception used).
        blend_s: seconds over which a new plan is joined to the commanded path.
        lower: a lower bound (3,) the re-plans keep, skill frame (the table), or None.
    """

    replanner: Any
    perception: Perception = PERFECT
    seed: tuple[int, ...] = (0,)
    blend_s: float = DEFAULT_BLEND_S
    lower: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class World:
    """The physics, the props moved and the robot's closed loop of one rollout (see the module doc)."""

    physics: PhysicsScales = NOMINAL_PHYSICS
    moves: tuple[PropMove, ...] = field(default_factory=tuple)
    loop: ClosedLoop | None = None


class WorldTimeline:
    """The layouts a rollout's world goes through: the first, then each move as the rollout applies it.

    :meth:`on_tick` (an ``on_tick`` listener of :meth:`sim.control.tracker.Tracker.rollout`) moves the
    scene's props at the first tick at or after a move's time; :attr:`history` is what a
    :class:`~sim.skills.perception.Perceiver` reads.
    """

    def __init__(self, scene: Scene, layout: SkillLayout, moves: tuple[PropMove, ...] = ()):
        self.scene = scene
        self.history: list[tuple[float, SkillLayout]] = [(-math.inf, layout)]
        self.pending = sorted(moves, key=lambda m: m.time_s)
        self.applied: list[tuple[float, PropMove]] = []

    @property
    def current(self) -> SkillLayout:
        """The layout the world has now."""
        return self.history[-1][1]

    def at(self, t: float) -> SkillLayout:
        """The layout the world had at time ``t`` (the first before any move)."""
        return [layout for since, layout in self.history if since <= t or since == -math.inf][-1]

    def on_tick(self, k: int, t: float, rollout: Any = None) -> None:
        while self.pending and t >= self.pending[0].time_s - 1e-12:
            move = self.pending.pop(0)
            move_props(self.scene, move.layout)
            self.history.append((float(t), move.layout))
            self.applied.append((float(t), move))
