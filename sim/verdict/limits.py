"""The limits of the verdict: what "safe to try on the real arm" means, in numbers.

:class:`Limits` is a small frozen dataclass; every field is one check's threshold (see
:mod:`sim.verdict.checks`, the registry that names which field each check reads). Change them
from Python (``sim.RolloutSettings(limits=Limits(max_contact_force_n=40))``, or
``DEFAULT_LIMITS.replace(max_contact_force_n=40)``) or from the command line (``--limits
FILE.json`` holding a JSON object of the fields to change, and ``--via-tolerance M``).

Why each default:

``via_tolerance_m = 0.01``
    A via point is a prop the tool must touch (a magnet, a peg, the lid's edge); 1 cm is
    about the tool's own half-width (the fingertip pads are 21 mm wide), beyond which the
    tool misses the prop on the real arm.
``goal_tolerance_m = 0.01``
    Same reason for the goal (the place pad, the second peg, the closed lid).
``max_unreachable_nodes = 0``
    A node the arm's kinematics cannot reach (the tool-down IK reference misses it by
    more than the tracker's ``reach_tolerance``, 1 cm) is a plan the arm cannot follow.
``max_tracking_error_m = 0.02``
    Largest distance between achieved and commanded tool position at the same instant.
    A follow-able plan is tracked within a few millimetres (the servos' lag, a peg's
    friction); 2 cm -- twice the via tolerance -- is far more than that and far less than
    the 0.1-2 m of a plan through the table or out of reach.
``max_contact_force_n = 20``
    Largest normal force of a single contact between the robot and a prop or the table.
    Pressing a peg or closing the lid takes under 1 N in the sim (the props' friction is
    a few newtons, spread over several contacts); 20 N is libfranka's default Cartesian
    collision threshold (``setCollisionBehavior`` in its examples), where the real arm
    stops with a reflex. A tool driven into the table or a prop reaches 50-500 N.
``joint_limit_tolerance_rad = 0.001``
    Largest excursion of an arm joint past its position range. MuJoCo's joint limits are
    soft: a joint resting against its limit sinks in by ~1e-5 rad; 1 mrad means the arm
    was driven into the stop, which the real arm refuses with a reflex error.
``max_velocity_ratio = 1.0``
    Largest arm joint speed as a fraction of Franka's datasheet limit (2.175 rad/s for
    joints 1-4, 2.61 rad/s for 5-7): above 1 the real controller aborts.
``end_stop_tolerance_m = 0.003``
    Largest excursion of a prop's joint (a peg's slide, the lid's slide) past its end stop.
    The props' stops are soft: a peg pressed fully home sinks up to ~1 mm into its stop as
    the tool arrives; 3 mm (a tenth of the default 30 mm peg travel) means it was rammed
    into the stop, which would break the real peg or its base.
``max_acceleration_ratio = 1.0``, ``max_jerk_ratio = 1.0``
    Largest commanded joint acceleration and jerk as fractions of the robot's limits (the Panda's
    16.5 to 22 rad/s^2 and 50,000 rad/s^3, the FR3's 10 rad/s^2 and 5,000 rad/s^3, or an
    adapter's own; :mod:`sim.robot.franka`): libfranka aborts a motion past them
    (frankaemika/docs ``control_parameters.rst``, "necessary conditions"); see
    :mod:`sim.verdict.motion` for how they are measured.
``max_rest_ratio = 0.05``
    The commanded joint velocity and acceleration when the plan ends, as fractions of the limits:
    libfranka wants a motion to end at rest. The plan holds its last node for the tracker's
    settle time, so a plan that converged ends below 1e-3; 5 % means the arm is still moving
    when the motion ends.
``max_self_penetration_m = 0.001``
    Deepest overlap of two robot geoms that are not parent and child
    (:mod:`sim.robot.collision`) over the rollout: the scene never lets the arm collide with
    itself, so a pose that puts the hand through the wrist is looked for apart. Faces that
    touch (a hand on its flange) overlap by a few tenths of a millimetre at most.
``max_physics_warnings = 0``
    Any MuJoCo warning (contact buffer full, bad acceleration, ...) or a diverged state
    means the numbers above cannot be trusted.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mccb.files import Fields, read_json
from sim.exceptions import InvalidLimitsError
from sim.robot.collision import PENETRATION_TOLERANCE

__all__ = ["Limits", "DEFAULT_LIMITS", "InvalidLimitsError"]


@dataclass(frozen=True)
class Limits:
    """Thresholds of the verdict's checks (SI units); see the module doc for why each default."""

    via_tolerance_m: float = 0.01
    goal_tolerance_m: float = 0.01
    max_unreachable_nodes: int = 0
    max_tracking_error_m: float = 0.02
    max_contact_force_n: float = 20.0
    joint_limit_tolerance_rad: float = 0.001
    max_velocity_ratio: float = 1.0
    end_stop_tolerance_m: float = 0.003
    max_physics_warnings: int = 0
    max_acceleration_ratio: float = 1.0
    max_jerk_ratio: float = 1.0
    max_rest_ratio: float = 0.05
    max_self_penetration_m: float = PENETRATION_TOLERANCE

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value < 0:
                raise InvalidLimitsError(f"limit {f.name} must be a finite number >= 0, got {value!r}")
            if f.type in ("int", int) and int(value) != value:
                raise InvalidLimitsError(f"limit {f.name} must be a whole number, got {value!r}")
        if self.via_tolerance_m <= 0 or self.goal_tolerance_m <= 0:
            raise InvalidLimitsError("via_tolerance_m and goal_tolerance_m must be positive distances")

    def replace(self, **changes: Any) -> "Limits":
        """A copy with ``changes``; unknown names raise :class:`InvalidLimitsError`."""
        known = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise InvalidLimitsError(f"unknown limit(s) {unknown}; known: {', '.join(sorted(known))}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, path: str | Path, base: "Limits | None" = None) -> "Limits":
        """``base`` (default :data:`DEFAULT_LIMITS`) with the fields of a JSON object file.

        The file is read by :func:`mccb.files.read_json` (its size and nesting bounded, UTF-8 or
        UTF-16) and checked field by field: each a known limit, a finite number >= 0 (a whole
        number where the limit counts), the message naming the file and the field.
        """
        data = read_json(path, "--limits", error=InvalidLimitsError)
        fields = Fields(data, f"--limits {path}", "a JSON object of limit names to numbers", error=InvalidLimitsError)
        known = {f.name: f for f in dataclasses.fields(cls)}
        fields.unknown(known)
        values = {name: fields.number(name, minimum=0.0, integer=known[name].type in ("int", int))
                  for name in data}
        return (base or DEFAULT_LIMITS).replace(**values)


DEFAULT_LIMITS = Limits()
