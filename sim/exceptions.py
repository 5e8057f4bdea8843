"""Exception types raised by :mod:`sim`: every one of them, in one tree with the core's.

:class:`SimError` derives from :class:`mccb.MCCBError`, and :class:`SimInputError` from
:class:`mccb.InvalidInputError`: every error caused by the caller's input (a trajectory, a
via node, a skill or camera name, a robot model file, a limits file) is a
:class:`ValueError`, so ``except ValueError`` works for users who do not want to depend on
these types, and the command line maps them to exit code 2.

======================================  =====================================================
exception                               raised when
======================================  =====================================================
:class:`SimError`                       the base of every error :mod:`sim` raises on purpose
:class:`SimInputError`                  input that cannot be used as given (a ``ValueError``)
:class:`InvalidTrajectoryError`         a trajectory is not a finite ``(T, 3)`` array
:class:`InvalidViaNodesError`           a via node is out of range, repeated, or miscounted
:class:`UnknownSkillError`              a skill name is not registered
:class:`UnknownCameraError`             a camera name is not one of the scene's
:class:`InvalidLayoutError`             a scene's props overlap, float or leave the table
:class:`InvalidLimitsError`             a verdict limit or limits file is not valid
:class:`RobotModelError`                a robot model is missing, unreadable or lacks a part
:class:`RenderingUnavailableError`      no offscreen OpenGL (EGL, OSMesa) could start
:class:`ResultsFolderError`             a folder given as results (``mccb compare``, ``--baseline``) is no
                                        run or benchmark output, or a file in it is missing or malformed
:class:`NotComparableError`             two results are of other scenes, limits or robots (``mccb compare``)
======================================  =====================================================

``sim.exceptions.InvalidInputError``, the older name of :class:`SimInputError` (which shared its
name with :class:`mccb.InvalidInputError`), still works for a release, with a ``DeprecationWarning``.
"""

from __future__ import annotations

import warnings

from mccb.exceptions import InvalidInputError as _CoreInvalidInputError
from mccb.exceptions import MCCBError

__all__ = ["SimError", "SimInputError", "InvalidTrajectoryError", "InvalidViaNodesError", "UnknownSkillError",
           "UnknownCameraError", "InvalidLayoutError", "InvalidLimitsError", "RobotModelError",
           "RenderingUnavailableError", "ResultsFolderError", "NotComparableError"]


class SimError(MCCBError):
    """Base class for every exception raised on purpose by :mod:`sim` (a :class:`mccb.MCCBError`)."""


class SimInputError(SimError, _CoreInvalidInputError):
    """The caller passed data or parameters that cannot be used as given."""


class InvalidTrajectoryError(SimInputError):
    """A trajectory is not a finite ``(T, 3)`` array with at least two nodes."""


class InvalidViaNodesError(SimInputError):
    """A via node index is out of range, repeated, or the wrong count for the skill."""


class UnknownSkillError(SimInputError):
    """The skill name is not one of :data:`sim.skills.SKILLS`."""


class UnknownCameraError(SimInputError):
    """The camera name is not one of the scene's named cameras."""


class InvalidLayoutError(SimInputError):
    """A scene layout has props that overlap, float, or sit outside the table."""


class InvalidLimitsError(SimInputError):
    """A limits object or file has an unknown field or a value that is not a valid threshold."""


class RobotModelError(SimInputError):
    """A robot MJCF file is missing, does not parse, or lacks the joints mccb needs."""


class RenderingUnavailableError(SimError, RuntimeError):
    """No offscreen OpenGL backend (EGL or OSMesa) could be started."""


class ResultsFolderError(SimInputError):
    """A folder given as results is not a run or benchmark output, or a file in it is missing or malformed."""


class NotComparableError(SimInputError):
    """Two results ran other scenes (seed, scene count, placement), limits, robots, skills or methods."""


def __getattr__(name: str):
    if name == "InvalidInputError":  # renamed: one exception name each
        warnings.warn("sim.exceptions.InvalidInputError is deprecated; use sim.exceptions.SimInputError (or "
                      "mccb.InvalidInputError, its base)", DeprecationWarning, stacklevel=2)
        return SimInputError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
