"""One ordered process-pool runner, with BLAS and OpenMP pinned to one thread per worker.

:func:`run_ordered` calls ``func`` on every task, in ``workers`` processes
(1: in this process), and returns the results in task order whatever the order
in which they finish. Each call runs under ``threadpool_limits(1)``
(threadpoolctl), in the workers and in-process alike, so that one worker and
two give bit-identical numbers and two workers do not oversubscribe two cores.
The first task to fail cancels the others and its exception is raised. Ctrl-C
reaches only the calling process (the workers ignore SIGINT), which stops the
workers at once instead of letting them finish their tasks.

>>> run_ordered(abs, [-3, 2, -1], workers=1)
[3, 2, 1]
"""

from __future__ import annotations

import os
import signal
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Callable, Iterable, Sequence, TypeVar

from threadpoolctl import threadpool_limits

from mccb.validation import check_positive_int

__all__ = ["run_ordered", "default_workers", "pinned"]

T = TypeVar("T")
R = TypeVar("R")


def default_workers() -> int:
    """Two workers, or fewer if the machine has fewer cores."""
    return max(1, min(2, os.cpu_count() or 1))


class pinned:
    """``pinned(func)(task)`` is ``func(task)`` with numerical thread pools limited to one thread (picklable)."""

    def __init__(self, func: Callable[[T], R]) -> None:
        self.func = func

    def __call__(self, task: T) -> R:
        with threadpool_limits(limits=1):
            return self.func(task)


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_ordered(
    func: Callable[[T], R],
    tasks: Sequence[T],
    workers: int | None = None,
    on_done: Callable[[int, R], None] | None = None,
) -> list[R]:
    """``[func(t) for t in tasks]`` in ``workers`` processes, BLAS pinned to one thread.

    Args:
        func: A picklable (module-level) function of one task.
        tasks: The tasks.
        workers: Processes (default :func:`default_workers`); never more than
            there are tasks; 1 runs in this process.
        on_done: Called as ``on_done(i, result)`` when task i finishes (in
            completion order; the returned list is in task order).

    Raises:
        InvalidInputError: ``workers`` is not a positive integer.
        Exception: the first exception a task raised; the others are cancelled.
    """
    workers = default_workers() if workers is None else check_positive_int(workers, "workers")
    call = pinned(func)
    if workers == 1 or len(tasks) <= 1:
        results = []
        for i, task in enumerate(tasks):
            results.append(call(task))
            if on_done is not None:
                on_done(i, results[-1])
        return results
    out: list[R | None] = [None] * len(tasks)
    pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), initializer=_ignore_sigint)
    try:
        futures: dict[Future[R], int] = {pool.submit(call, t): i for i, t in enumerate(tasks)}
        pending: Iterable[Future[R]] = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                exc = fut.exception()
                if exc is not None:
                    raise exc
                i = futures[fut]
                out[i] = fut.result()
                if on_done is not None:
                    on_done(i, out[i])  # type: ignore[arg-type]
    except BaseException:
        # A failed task or Ctrl-C: stop the other workers now, not after their tasks.
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return out  # type: ignore[return-value]
