"""Exception types raised by :mod:`sim`.

One tree with the core's: :class:`SimError` derives from :class:`mccb.MCCBError` and
:class:`InvalidInputError` from :class:`mccb.InvalidInputError`. Every error caused by
the caller's input (a trajectory, a via node, a skill or camera name, a robot model
file) subclasses :class:`ValueError`, so ``except ValueError`` works
for users who do not want to depend on these types, and the command line maps them to
exit code 2.
"""

from __future__ import annotations

from mccb.exceptions import InvalidInputError as _CoreInvalidInputError
from mccb.exceptions import MCCBError


class SimError(MCCBError):
    """Base class for every exception raised on purpose by :mod:`sim` (a :class:`mccb.MCCBError`)."""


class InvalidInputError(SimError, _CoreInvalidInputError):
    """The caller passed data or parameters that cannot be used as given."""


class InvalidTrajectoryError(InvalidInputError):
    """A trajectory is not a finite ``(T, 3)`` array with at least two nodes."""


class InvalidViaNodesError(InvalidInputError):
    """A via node index is out of range, repeated, or the wrong count for the skill."""


class UnknownSkillError(InvalidInputError):
    """The skill name is not one of :data:`sim.skills.SKILLS`."""


class UnknownCameraError(InvalidInputError):
    """The camera name is not one of the scene's named cameras."""


class InvalidLayoutError(InvalidInputError):
    """A scene layout has props that overlap, float, or sit outside the table."""


class RobotModelError(InvalidInputError):
    """A robot MJCF file is missing, does not parse, or lacks the joints mccb needs."""


class RenderingUnavailableError(SimError, RuntimeError):
    """No offscreen OpenGL backend (EGL or OSMesa) could be started."""
