"""The axes of ``mccb stress``: what each varies, in what unit, over which levels, within which range.

A stress sweep varies one axis at a time from the nominal conditions -- the scenes ``mccb run``
validates in: props and start placed anew within 5 cm (:data:`~sim.skills.variations.DEFAULT_PLACEMENT`),
exact and immediate perception, props that stand still, nominal friction, masses and servo gains,
the tracker's 100 Hz. A level is not a number threaded down the calls: :meth:`Axis.conditions` turns it
into the variation object the scene or the physics is built with (:class:`Conditions`), in
dm_control's variation style.

=====================  ======  ================================================================
axis                   unit    the variation a level becomes
=====================  ======  ================================================================
``placement``          m       :class:`~sim.skills.variations.Placement` ``prop_range``: spread of
                               the props around the demonstrated layout
``start``              m       :class:`~sim.skills.variations.Placement` ``start_range``: spread
                               of the start (half of it in z)
``perception_noise``   m       :class:`~sim.skills.perception.Perception` ``noise_m``: standard
                               deviation of each coordinate of a perceived target
``latency``            s       :class:`~sim.skills.perception.Perception` ``latency_s``, with a
                               5 cm mid-motion move (a delay shows only when something moves)
``mid_move``           m       :class:`~sim.skills.variations.MidMove` ``distance``: the prop the
                               plan depends on moves this far while the arm moves
``friction``           x       :class:`~sim.scene.physics.PhysicsScales` ``friction`` (contacts and
                               the props' joints)
``mass``               x       :class:`~sim.scene.physics.PhysicsScales` ``mass`` (props)
``servo_gain``         x       :class:`~sim.scene.physics.PhysicsScales` ``servo_gain``
``control_rate``       Hz      :class:`~sim.control.rate.ControlRate`
=====================  ======  ================================================================

Each axis's default levels (:attr:`Axis.levels`) run from the nominal one outward, past where the
default method fails in the measurements of ``scripts/bench_stress.py`` (README, "Stress").

>>> AXES["friction"].conditions(0.5).physics.friction
0.5
>>> AXES["friction"].check([0.0])
Traceback (most recent call last):
...
sim.exceptions.SimInputError: friction level 0 is outside its range: friction must be > 0 (a scale on contact friction; 1 is nominal)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

from sim.control.rate import PHYSICS_RATE, ControlRate
from sim.exceptions import SimInputError
from sim.scene.physics import NOMINAL_PHYSICS, PhysicsScales
from sim.skills.perception import PERFECT, Perception
from sim.skills.variations import DEFAULT_PLACEMENT, MidMove, Placement

__all__ = ["Conditions", "Axis", "AXES", "NOMINAL", "LATENCY_MOVE_M", "axis_names", "check_axes"]

#: The mid-motion move (m) the latency axis is swept with.
LATENCY_MOVE_M = 0.05


@dataclass(frozen=True)
class Conditions:
    """The variations of one level of a sweep: where the props and start lie, how the robot perceives,
    whether a prop moves during the motion, the physics' scales and the control rate."""

    placement: Placement = DEFAULT_PLACEMENT
    perception: Perception = PERFECT
    move: MidMove = field(default_factory=MidMove)
    physics: PhysicsScales = NOMINAL_PHYSICS
    rate: ControlRate = field(default_factory=ControlRate)

    def for_open_loop(self) -> "Conditions":
        """These conditions as an open-loop method meets them: it plans once, at the start, before
        anything moves, so the perception's latency changes nothing it does."""
        return replace(self, perception=Perception(noise_m=self.perception.noise_m))

    def to_dict(self) -> dict:
        return {"prop_range_m": self.placement.prop_range, "start_range_m": self.placement.start_range,
                "perception_noise_m": self.perception.noise_m, "latency_s": self.perception.latency_s,
                "mid_move_m": self.move.distance, "friction": self.physics.friction, "mass": self.physics.mass,
                "servo_gain": self.physics.servo_gain, "control_rate_hz": self.rate.hz}


#: The conditions ``mccb run`` validates in.
NOMINAL = Conditions()


@dataclass(frozen=True)
class Axis:
    """One axis of a sweep (see the module doc).

    Attributes:
        name, unit, meaning: what it is called, its unit and one line on what it varies.
        levels: the default levels, the nominal one first.
        valid: one line on its range, for messages.
        apply: ``apply(base, level)`` -> the conditions of ``level`` (raises :class:`SimInputError`
            for a level outside the range).
        base: the conditions the axis varies from.
    """

    name: str
    unit: str
    meaning: str
    levels: tuple[float, ...]
    valid: str
    apply: Callable[[Conditions, float], Conditions]
    base: Conditions = NOMINAL

    def conditions(self, level: float) -> Conditions:
        """The conditions at ``level``."""
        return self.apply(self.base, float(level))

    def check(self, levels: Sequence[float]) -> tuple[float, ...]:
        """``levels`` as floats, each inside the axis's range.

        Raises:
            SimInputError: a level outside the range (naming it), or no levels.
        """
        if not levels:
            raise SimInputError(f"give at least one level of {self.name}")
        out = []
        for level in levels:
            value = float(level)
            try:
                if not math.isfinite(value):
                    raise SimInputError("not finite")
                self.conditions(value)
            except SimInputError:
                raise SimInputError(f"{self.name} level {level:g} is outside its range: {self.valid}") from None
            out.append(value)
        return tuple(out)


def _placement(base: Conditions, v: float) -> Conditions:
    return replace(base, placement=replace(base.placement, prop_range=v))


def _start(base: Conditions, v: float) -> Conditions:
    return replace(base, placement=replace(base.placement, start_range=v))


def _noise(base: Conditions, v: float) -> Conditions:
    return replace(base, perception=replace(base.perception, noise_m=v))


def _latency(base: Conditions, v: float) -> Conditions:
    return replace(base, perception=replace(base.perception, latency_s=v))


def _move(base: Conditions, v: float) -> Conditions:
    return replace(base, move=replace(base.move, distance=v))


def _physics(name: str) -> Callable[[Conditions, float], Conditions]:
    def apply(base: Conditions, v: float) -> Conditions:
        return replace(base, physics=replace(base.physics, **{name: v}))
    return apply


def _rate(base: Conditions, v: float) -> Conditions:
    return replace(base, rate=ControlRate(v))


_RATE_RANGE = (f"control_rate must be > 0 Hz and at most the physics rate ({PHYSICS_RATE:g} Hz), dividing it: "
               f"{PHYSICS_RATE:g} / n Hz (500, 250, 166.667, 125, 100, 83.3333, ..., 50, ..., 25, 20, ..., 10, ...)")

#: The axes, in the order of a sweep and its page.
AXES: dict[str, Axis] = {a.name: a for a in (
    Axis("placement", "m", "spread of the props around the demonstrated layout", (0.05, 0.1, 0.15, 0.2, 0.3),
         "placement must be >= 0 m (the largest prop offset per horizontal axis)", _placement),
    Axis("start", "m", "spread of the start (in x and y; half of it in z)", (0.05, 0.1, 0.2, 0.3, 0.4),
         "start must be >= 0 m (the largest start offset in x and y)", _start),
    Axis("perception_noise", "m", "standard deviation of each coordinate of the perceived targets",
         (0.0, 0.002, 0.005, 0.01, 0.02), "perception_noise must be >= 0 m (a standard deviation)", _noise),
    Axis("latency", "s", f"delay from perception to plan, with a {LATENCY_MOVE_M * 100:g} cm mid-motion move",
         (0.0, 0.25, 0.5, 1.0, 2.0), "latency must be >= 0 s", _latency,
         base=replace(NOMINAL, move=MidMove(LATENCY_MOVE_M))),
    Axis("mid_move", "m", "the prop the plan depends on moves this far during the motion",
         (0.0, 0.025, 0.05, 0.1, 0.2), "mid_move must be >= 0 m (a distance)", _move),
    Axis("friction", "x", "scale on contact friction and the props' joint friction", (1.0, 3.0, 10.0, 30.0, 100.0),
         "friction must be > 0 (a scale on contact friction; 1 is nominal)", _physics("friction")),
    Axis("mass", "x", "scale on the props' masses", (1.0, 10.0, 100.0, 300.0, 1000.0),
         "mass must be > 0 (a scale on the props' masses; 1 is nominal)", _physics("mass")),
    Axis("servo_gain", "x", "scale on the arm's servo gains (stiffness and damping)", (1.0, 0.1, 0.03, 0.01, 0.003),
         "servo_gain must be > 0 (a scale on the servo gains; 1 is nominal)", _physics("servo_gain")),
    Axis("control_rate", "Hz", "the tracker's control rate", (100.0, 50.0, 20.0, 5.0, 2.0), _RATE_RANGE, _rate),
)}


def axis_names() -> tuple[str, ...]:
    return tuple(AXES)


def check_axes(names: Sequence[str]) -> tuple[str, ...]:
    """The axes named, in table order.

    Raises:
        SimInputError: an unknown axis (naming the axes), or none.
    """
    unknown = [n for n in names if n not in AXES]
    if unknown or not names:
        raise SimInputError(f"unknown axis {unknown[0]!r}; choose from {', '.join(AXES)}" if unknown
                            else f"give at least one axis; choose from {', '.join(AXES)}")
    return tuple(a for a in AXES if a in names)
