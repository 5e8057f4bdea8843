"""The control rate as a variation: how often the tracker's IK and the servo targets are updated.

The physics steps at ``1 / timestep`` (500 Hz in every scene); the tracker holds the servo targets
for a whole number of physics steps per control tick (:class:`~sim.control.tracker.Tracker`), so a
control rate must divide the physics rate: 500, 250, 166.7, 125, 100 (the default), 83.3, ... Hz.

>>> ControlRate(50).tracker_config().control_dt
0.02
>>> ControlRate(600)
Traceback (most recent call last):
...
sim.exceptions.SimInputError: a control rate of 600 Hz is above the physics rate (500 Hz); choose a rate that divides 500 Hz: 500, 250, 166.667, 125, 100, 83.3333, ..., 10, ... Hz (500 / n)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from sim.control.tracker import TrackerConfig
from sim.exceptions import SimInputError

__all__ = ["ControlRate", "PHYSICS_RATE", "DEFAULT_RATE"]

#: The physics rate of every scene (Hz): ``1 / timestep``, timestep 2 ms (:class:`sim.scene.scene.Scene`).
PHYSICS_RATE = 500.0
#: The tracker's default control rate (Hz): ``1 / TrackerConfig.control_dt``.
DEFAULT_RATE = 1.0 / TrackerConfig().control_dt


def _choices() -> str:
    shown = ", ".join(f"{PHYSICS_RATE / n:g}" for n in range(1, 7))
    return f"choose a rate that divides {PHYSICS_RATE:g} Hz: {shown}, ..., 10, ... Hz ({PHYSICS_RATE:g} / n)"


@dataclass(frozen=True)
class ControlRate:
    """The tracker's control rate ``hz`` (see the module doc)."""

    hz: float = DEFAULT_RATE

    def __post_init__(self) -> None:
        hz = self.hz
        if isinstance(hz, bool) or not isinstance(hz, (int, float)) or not math.isfinite(hz) or hz <= 0:
            raise SimInputError(f"the control rate must be a positive number of Hz, got {hz!r}")
        if hz > PHYSICS_RATE + 1e-9:
            raise SimInputError(f"a control rate of {hz:g} Hz is above the physics rate ({PHYSICS_RATE:g} Hz); "
                                + _choices())
        steps = PHYSICS_RATE / hz
        if abs(steps - round(steps)) > 1e-6:
            raise SimInputError(f"a control rate of {hz:g} Hz is not a whole number of physics steps "
                                f"({steps:.4g} at {PHYSICS_RATE:g} Hz); " + _choices())

    def tracker_config(self, base: TrackerConfig | None = None) -> TrackerConfig:
        """``base`` (default the tracker's defaults) ticking at this rate."""
        base = base if base is not None else TrackerConfig()
        steps = round(PHYSICS_RATE / self.hz)
        return replace(base, control_dt=steps / PHYSICS_RATE)
