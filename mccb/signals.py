"""Signals that end a command unwind it like Ctrl-C, so every clean-up runs.

Python's default for SIGTERM (``kill``, ``timeout``, a cancelled CI job) and SIGHUP (a
closed terminal) ends the process at once: no ``finally`` runs, the workers of a pool are
orphaned, the output folder's partial files and lock stay behind. Inside
:func:`unwinding` those signals raise :class:`~mccb.exceptions.Interrupted` (a
``KeyboardInterrupt``) in the main thread instead, SIGINT raises ``KeyboardInterrupt``
as usual, and every ``except BaseException`` / ``finally`` on the way out runs: the pool
stops its workers (:mod:`mccb.parallel`), the run folder removes what the run wrote and
releases its lock (:mod:`mccb.output`), temporary files are removed (:func:`mccb.output.atomic_path`).

Only the first signal raises: one arriving during the clean-up is noted and ignored, so the
clean-up is not cut short. SIGINT too raises :class:`~mccb.exceptions.Interrupted` (a
``KeyboardInterrupt``): Python takes a bare ``KeyboardInterrupt`` that passed through some of
its C paths for an unhandled one and ends the process by SIGINT after the clean-up, so the
exit code would not be the command's. Code that swallows the exception (a bare ``except:``
in a library being imported) does not lose the signal: :func:`check` raises it again. The command line (:func:`mccb.cli.main`) exits with
:func:`exit_code` of the first one: 130 for SIGINT, 128 + N otherwise.

>>> import signal
>>> exit_code(signal.SIGTERM), exit_code(signal.SIGHUP), exit_code(signal.SIGINT)
(143, 129, 130)
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator

from mccb.exceptions import Interrupted

__all__ = ["ENDING_SIGNALS", "unwinding", "received", "check", "exit_code", "signal_name"]

#: The signals that end a command: Ctrl-C, ``kill`` (and ``timeout``, CI), a closed terminal.
ENDING_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_received: list[int] = []  # the signals received inside the current unwinding() block, in order


def signal_name(signum: int) -> str:
    """``"SIGTERM"`` for 15."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _handler(signum: int, frame) -> None:
    _received.append(signum)
    if len(_received) > 1:
        return  # the clean-up of the first one is running: let it finish
    raise Interrupted(signum, signal_name(signum))


def check() -> None:
    """Raise the first signal received in the current :func:`unwinding` block again, if any (for a
    point after code that may have swallowed it)."""
    if _received:
        raise Interrupted(_received[0], signal_name(_received[0]))


def received() -> int | None:
    """The first signal received inside the current :func:`unwinding` block, or None."""
    return _received[0] if _received else None


def exit_code(signum: int) -> int:
    """The shell's convention: 128 + the signal's number (130 for SIGINT)."""
    return 128 + int(signum)


@contextlib.contextmanager
def unwinding(signals: tuple[int, ...] = ENDING_SIGNALS) -> Iterator[None]:
    """Within the block, ``signals`` raise in the main thread (see the module doc); the previous
    handlers come back afterwards. Outside the main thread it changes nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    _received.clear()
    try:
        for sig in signals:
            previous[sig] = signal.signal(sig, _handler)
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
