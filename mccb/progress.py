"""Progress on stderr: a live bar in a terminal, a line every few percent in a log file.

A tqdm bar redraws itself with carriage returns, which a terminal shows as one moving line
and a log file (a CI job's output, ``2> run.log``) keeps as hundreds. :func:`progress`
gives the bar when stderr is a terminal and a :class:`LineProgress` otherwise: one line at
each :data:`STEP_PERCENT` percent and at the end, with the elapsed time and an estimate of the
time left::

    benchmark: 12/48 methods (25%), 41 s, about 2 min left

Both have ``update(n)``, ``write(text)`` and ``close()`` and are context managers.

>>> import io
>>> out = io.StringIO()
>>> with LineProgress(4, "demo", "scene", file=out, clock=iter(range(0, 100, 10)).__next__) as bar:
...     for _ in range(4):
...         bar.update()
>>> print(out.getvalue().strip())
demo: 1/4 scenes (25%), 10 s, about 30 s left
demo: 2/4 scenes (50%), 20 s, about 20 s left
demo: 3/4 scenes (75%), 30 s, about 10 s left
demo: 4/4 scenes (100%), 40 s
"""

from __future__ import annotations

import sys
import time
from typing import Any, Callable, TextIO

__all__ = ["progress", "LineProgress", "STEP_PERCENT", "format_seconds"]

#: A log file gets a line each time this many more percent are done.
STEP_PERCENT = 10


def format_seconds(seconds: float) -> str:
    """``41 s``, ``3 min``, ``1.5 h``: a duration for a person."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


class LineProgress:
    """Progress as whole lines, for a stderr that is not a terminal (see the module doc).

    Args:
        total: the work's units; desc, unit: what the line calls the work and its units.
        file: where the lines go (default ``sys.stderr``).
        clock: seconds now (default :func:`time.monotonic`), for the elapsed time and the estimate.
    """

    def __init__(self, total: int, desc: str, unit: str = "it", file: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.total, self.desc, self.unit = max(int(total), 0), desc, unit
        self.file, self.clock = file if file is not None else sys.stderr, clock
        self.n, self._start, self._shown, self._postfix = 0, clock(), 0, ""

    def update(self, n: int = 1) -> None:
        self.n += n
        if self.total <= 0:
            return
        step = min(100, self.n * 100 // self.total) // STEP_PERCENT
        if step > self._shown:
            self._shown = step
            self._line()

    def _line(self) -> None:
        elapsed = self.clock() - self._start
        units = self.unit if self.unit.endswith("s") or self.total == 1 else f"{self.unit}s"
        text = f"{self.desc}: {self.n}/{self.total} {units} ({100 * self.n // self.total}%), {format_seconds(elapsed)}"
        if 0 < self.n < self.total:
            text += f", about {format_seconds(elapsed * (self.total - self.n) / self.n)} left"
        self.write(text + (f" ({self._postfix})" if self._postfix else ""))

    def set_postfix_str(self, text: str, refresh: bool = False) -> None:
        """What the next line names besides the count (e.g. the task just finished)."""
        self._postfix = text

    def write(self, text: str, file: TextIO | None = None) -> None:
        try:
            print(text, file=file if file is not None else self.file, flush=True)
        except (BrokenPipeError, ValueError):  # a closed stderr: progress is not worth an error
            pass

    def close(self) -> None:
        if self.total > 0 and self.n < self.total and self.n * 100 // self.total // STEP_PERCENT > self._shown:
            self._line()

    def __enter__(self) -> "LineProgress":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def progress(total: int, desc: str, unit: str = "it", file: TextIO | None = None, leave: bool = False,
             enabled: bool = True) -> Any:
    """A progress bar on ``file`` (default stderr): tqdm's in a terminal, :class:`LineProgress` elsewhere
    (nothing at all when not ``enabled``)."""
    stream = file if file is not None else sys.stderr
    if not enabled:
        return LineProgress(0, desc, unit, file=stream)  # a total of 0 never prints
    if getattr(stream, "isatty", lambda: False)():
        try:
            from tqdm import tqdm  # deferred: an optional extra, and only a terminal needs it
        except ImportError:
            pass
        else:
            return tqdm(total=total, desc=desc, unit=unit, file=stream, leave=leave, dynamic_ncols=True)
    return LineProgress(total, desc, unit, file=stream)
