"""Exception types raised by :mod:`mccb`.

Every error raised on purpose -- by the core and by the simulator (``sim.exceptions``
derives from this tree) -- is a :class:`MCCBError`; the command line maps that tree to
exit code 2. Every error caused by the caller's input is a :class:`InvalidInputError`,
which is also a :class:`ValueError`, so ``except ValueError`` keeps working for users
who do not want to depend on the mccb types.
"""

from __future__ import annotations

import importlib


__all__ = ["MCCBError", "InvalidInputError", "NotFittedError", "InfeasibleProblemError", "ModelFileError",
           "SolverError", "OutputPathError", "OutputLockedError", "NoSpaceError", "Interrupted", "UsageError",
           "ExecutorUnavailableError", "MissingDependencyError", "require"]


class MCCBError(Exception):
    """Base class for every exception raised on purpose by mccb."""


class InvalidInputError(MCCBError, ValueError):
    """The caller passed data or parameters that cannot be used as given."""


class NotFittedError(MCCBError, ValueError, AttributeError):
    """A method that needs a fitted model was called before :meth:`MCCB.fit`."""


class InfeasibleProblemError(MCCBError, ValueError):
    """The reproduction problem has no solution under the given constraints."""


class ModelFileError(MCCBError, ValueError):
    """A saved model file is missing, corrupt, truncated or not an mccb model."""


class SolverError(MCCBError, RuntimeError):
    """A numerical solver stopped without reaching its stated tolerance."""


class OutputPathError(InvalidInputError):
    """An output file or folder cannot be used: missing or unwritable folder, a folder given as a file, ..."""


class OutputLockedError(OutputPathError):
    """Another mccb run holds the lock of the output folder."""


class NoSpaceError(MCCBError, OSError):
    """The disk (or the quota) filled up while mccb wrote a file; the message names the file."""

    def __str__(self) -> str:
        return self.strerror or super().__str__()


class Interrupted(KeyboardInterrupt):
    """A signal (SIGTERM, SIGHUP) ended a command: it unwinds like Ctrl-C, so every clean-up runs.

    Attributes:
        signum: The signal's number; the command line exits with 128 + signum.
    """

    def __init__(self, signum: int, name: str = "") -> None:
        super().__init__(name or f"signal {signum}")
        self.signum = signum
        self.name = name or f"signal {signum}"


class UsageError(MCCBError, ValueError):
    """A bad command line (raised by :class:`mccb.cli.Parser` instead of exiting); ``prog`` names the command."""

    def __init__(self, prog: str, message: str):
        super().__init__(message)
        self.prog = prog


class ExecutorUnavailableError(InvalidInputError, ImportError):
    """The executor asked for cannot run here (Ray not installed, or no cluster at the address)."""


class MissingDependencyError(MCCBError, ImportError):
    """An optional dependency is not installed; the message names the extra that brings it."""


def require(module: str, extra: str, purpose: str):
    """Import ``module``, or raise :class:`MissingDependencyError` naming ``pip install "mccb[extra]"``.

    >>> require("json", "eval", "tests").__name__
    'json'
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependencyError(
            f"{purpose} needs {module.split('.')[0]} ({exc}); install the extra: pip install \"mccb[{extra}]\""
        ) from None
