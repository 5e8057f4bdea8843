"""Where tasks run: an ordered local process pool, or a Ray cluster, numerical threads pinned to one.

An :class:`Executor` maps a picklable, pure, module-level function over tasks and
returns the results **in task order** whatever the order in which they finish;
``on_done(i, result)`` is called as each task finishes. Two implementations:

* :class:`LocalExecutor` -- ``workers`` processes on this machine (1: in this
  process). The pool is kept for the executor's lifetime, so a worker process
  serves many tasks and what it caches (e.g. the sim's robot and tracker, see
  :mod:`sim.jobs.worker`) is built once per process.
* :class:`RayExecutor` -- the same tasks as Ray tasks (``pip install "mccb[ray]"``),
  on a local Ray instance or on the cluster at ``address``. Ray is imported only
  when this executor is made.

Every task runs under :func:`mccb.threads.single_threaded` (threadpoolctl: OpenBLAS, MKL, OpenMP)
wherever it runs, so that one worker, two workers and a Ray cluster give
bit-identical numbers and two workers do not oversubscribe two cores. The first
task to fail cancels those not yet started and its exception is raised (for Ray,
as the task's own exception type). Ctrl-C reaches only the calling process (local
workers ignore SIGINT), which stops the workers at once instead of letting them
finish their tasks; so does any exception that ends a map, such as the
:class:`~mccb.exceptions.Interrupted` that SIGTERM or SIGHUP raise in a command
(:mod:`mccb.signals`). Workers keep the default action of SIGTERM and SIGHUP (they
end), and a stopped pool's workers are reaped before the exception goes on: none
outlives the run. A pool never has more processes than the map has tasks.

>>> run_ordered(abs, [-3, 2, -1], workers=1)
[3, 2, 1]
>>> with make_executor("local", workers=1) as ex:
...     ex.map(abs, [-1, -2])
[1, 2]
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterable, Protocol, Sequence, TypeVar, runtime_checkable

from mccb.exceptions import ExecutorUnavailableError, InvalidInputError
from mccb.threads import single_threaded
from mccb.validation import check_positive_int

__all__ = ["run_ordered", "default_workers", "all_cores", "pinned", "Executor", "ExecutorSpec",
           "LocalExecutor", "RayExecutor", "make_executor", "check_executor", "EXECUTORS", "ExecutorUnavailableError"]

T = TypeVar("T")
R = TypeVar("R")

#: Executor names accepted by :func:`make_executor` (and the CLI's ``--executor``).
EXECUTORS = ("local", "ray")
RAY_HINT = 'pip install "mccb[ray]"'


def default_workers() -> int:
    """Two workers, or fewer if the machine has fewer cores."""
    return max(1, min(2, os.cpu_count() or 1))


def all_cores() -> int:
    """The cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class pinned:
    """``pinned(func)(task)`` is ``func(task)`` with numerical thread pools limited to one thread (picklable)."""

    def __init__(self, func: Callable[[T], R]) -> None:
        self.func = func

    def __call__(self, task: T) -> R:
        with single_threaded():
            return self.func(task)


@runtime_checkable
class Executor(Protocol):
    """Runs ``func`` over tasks somewhere; results in task order (see the module doc)."""

    #: ``"local"`` or ``"ray"``.
    name: str

    def map(self, func: Callable[[T], R], tasks: Sequence[T],
            on_done: Callable[[int, R], None] | None = None) -> list[R]:
        """``[func(t) for t in tasks]``, numerical libraries pinned to one thread per task."""
        ...

    def close(self) -> None:
        """Release the workers (a pool's processes, a Ray instance this executor started)."""
        ...


class _ContextExecutor:
    name = "?"

    def close(self) -> None:  # pragma: no cover - overridden
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: Seconds a stopped worker has to end after SIGTERM before it is killed.
TERMINATE_GRACE_S = 5.0


def _worker_signals() -> None:
    """A worker's signals: Ctrl-C is the parent's to handle; SIGTERM and SIGHUP end it (a forked
    worker would otherwise inherit the parent's handlers, which unwind instead of ending)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


def _in_process(func: Callable[[T], R], tasks: Sequence[T], on_done) -> list[R]:
    call, results = pinned(func), []
    for i, task in enumerate(tasks):
        results.append(call(task))
        if on_done is not None:
            on_done(i, results[-1])
    return results


class LocalExecutor(_ContextExecutor):
    """``workers`` processes on this machine (default: every core); 1 runs the tasks in this process.

    The process pool starts at the first :meth:`map` that needs it and lives until
    :meth:`close` (or the end of a ``with`` block), so consecutive maps reuse the
    same worker processes.
    """

    name = "local"

    def __init__(self, workers: int | None = None, start_method: str | None = None,
                 preload: Sequence[str] = ()) -> None:
        self.workers = all_cores() if workers is None else check_positive_int(workers, "workers")
        self.start_method, self.preload = start_method, tuple(preload)
        self._pool: ProcessPoolExecutor | None = None
        self._size = 0  # processes of the running pool

    def _start(self, size: int) -> ProcessPoolExecutor:
        """A pool of ``size`` processes; ``start_method`` ``"forkserver"`` forks workers from a clean
        server process that imported ``preload`` (for a parent whose state must not be forked, e.g. an
        OpenGL context)."""
        if self.start_method is None:
            return ProcessPoolExecutor(max_workers=size, initializer=_worker_signals)
        ctx = multiprocessing.get_context(self.start_method)
        if self.start_method == "forkserver" and self.preload:
            ctx.set_forkserver_preload(list(self.preload))
        return ProcessPoolExecutor(max_workers=size, mp_context=ctx, initializer=_worker_signals)

    def _pool_for(self, n_tasks: int) -> ProcessPoolExecutor:
        """The running pool, grown (restarted) if this map could use more of ``workers`` than it has;
        never more processes than tasks (``LocalExecutor(1000)`` on 7 tasks starts 7)."""
        size = min(self.workers, n_tasks)
        if self._pool is not None and self._size < size:
            self.close()
        if self._pool is None:
            self._pool, self._size = self._start(size), size
        return self._pool

    def map(self, func: Callable[[T], R], tasks: Sequence[T],
            on_done: Callable[[int, R], None] | None = None) -> list[R]:
        tasks = list(tasks)
        if self.workers == 1 or len(tasks) <= 1:
            return _in_process(func, tasks, on_done)
        pool = self._pool_for(len(tasks))
        call = pinned(func)
        out: list[Any] = [None] * len(tasks)
        try:
            futures: dict[Future, int] = {pool.submit(call, t): i for i, t in enumerate(tasks)}
            pending: Iterable[Future] = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=futures.__getitem__):
                    exc = fut.exception()
                    if exc is not None:
                        raise exc
                    i = futures[fut]
                    out[i] = fut.result()
                    if on_done is not None:
                        on_done(i, out[i])
        except BaseException:
            self._terminate()  # a failed task, Ctrl-C or a signal: stop the other workers now, not after their tasks
            raise
        return out

    def _terminate(self) -> None:
        """Stop every worker now (SIGTERM, then SIGKILL after :data:`TERMINATE_GRACE_S`) and reap them."""
        pool, self._pool, self._size = self._pool, None, 0
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.join(TERMINATE_GRACE_S)
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)
        pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        if self._pool is not None:
            pool, self._pool, self._size = self._pool, None, 0
            try:
                pool.shutdown(wait=True, cancel_futures=True)
            except BaseException:  # a signal while waiting for the workers: stop them instead
                self._pool = pool
                self._terminate()
                raise


def _ray_call(func: Callable[[T], R], task: T) -> R:
    """The body of every Ray task: ``func(task)`` pinned to one thread (module level, so Ray can import it)."""
    return pinned(func)(task)


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ExecutorUnavailableError(f"the ray executor needs Ray, which is not installed: {RAY_HINT}") from None
    return ray


class RayExecutor(_ContextExecutor):
    """The tasks as Ray tasks of one CPU each.

    Args:
        address: a running cluster (``"auto"``, ``"HOST:6379"`` or ``"ray://HOST:10001"``);
            ``None`` connects to the cluster in ``RAY_ADDRESS`` if set, else starts a
            local Ray instance for this executor (stopped by :meth:`close`).
        num_cpus: CPUs of a local instance (default: every core); ignored with an address.

    Every machine of the cluster needs the same Python environment (``mccb`` and its
    dependencies installed), since tasks are the module-level functions of mccb and sim.

    Raises:
        ExecutorUnavailableError: Ray is not installed, or nothing answers at ``address``.
    """

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        ray = _import_ray()
        self._ray = ray
        self._owns = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                      "configure_logging": False}
            if address is None and not os.environ.get("RAY_ADDRESS"):
                kwargs["num_cpus"] = all_cores() if num_cpus is None else check_positive_int(num_cpus, "num_cpus")
            try:
                ray.init(address=address, **kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = address or os.environ.get("RAY_ADDRESS")
                raise ExecutorUnavailableError(
                    f"cannot start or reach Ray{f' at {where!r}' if where else ''}: {str(exc).splitlines()[0]}"
                ) from None
            self._owns = True
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_ray_call)

    @property
    def workers(self) -> int:
        """The cluster's CPUs (tasks that can run at once)."""
        return int(self._ray.cluster_resources().get("CPU", 1))

    def map(self, func: Callable[[T], R], tasks: Sequence[T],
            on_done: Callable[[int, R], None] | None = None) -> list[R]:
        ray = self._ray
        fref = ray.put(func)
        refs = [self._remote.remote(fref, t) for t in tasks]
        index = {ref: i for i, ref in enumerate(refs)}
        out: list[Any] = [None] * len(refs)
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:
                        raise exc.as_instanceof_cause() from None
                    i = index[ref]
                    out[i] = result
                    if on_done is not None:
                        on_done(i, result)
        except BaseException:  # a failed task, Ctrl-C or a signal: the tasks not yet done are cancelled
            for other in pending:
                ray.cancel(other)
            raise
        return out

    def close(self) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns = False


def check_executor(name: str = "local", workers: int | None = None, address: str | None = None) -> None:
    """Raise what :func:`make_executor` would for these arguments, without starting anything
    (Ray is imported but not started), so a command fails before its long steps."""
    if name not in EXECUTORS:
        raise InvalidInputError(f"unknown executor {name!r}; choose from {', '.join(EXECUTORS)}")
    if workers is not None:
        check_positive_int(workers, "workers")
    if name == "local" and address is not None:
        raise InvalidInputError("an address is only for the ray executor (--executor ray --address ADDR)")
    if name == "ray":
        _import_ray()


def make_executor(name: str = "local", workers: int | None = None, address: str | None = None,
                  start_method: str | None = None, preload: Sequence[str] = ()) -> Executor:
    """The executor called ``name`` (:data:`EXECUTORS`).

    Args:
        name: ``"local"`` (a process pool) or ``"ray"``.
        workers: processes of the local pool (default every core); with ``"ray"``, the
            CPUs of a local Ray instance it starts (ignored with an ``address``).
        address: the Ray cluster to use (``"ray"`` only).
        start_method, preload: how the local pool starts its processes (see :class:`LocalExecutor`).

    Raises:
        InvalidInputError: an unknown name, ``workers`` not a positive integer, or an
            address given to the local executor.
        ExecutorUnavailableError: Ray is not installed or not reachable.
    """
    check_executor(name, workers, address)
    if name == "local":
        return LocalExecutor(workers, start_method, preload)
    return RayExecutor(address=address, num_cpus=workers)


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
    with LocalExecutor(max(1, min(workers, len(tasks)))) as executor:
        return executor.map(func, tasks, on_done)


@dataclass(frozen=True)
class ExecutorSpec:
    """Where a job's tasks run, as one setting: ``kind`` (:data:`EXECUTORS`), ``workers``, Ray's ``address``.

    What the command line's ``--executor``, ``--workers`` and ``--address`` say, carried as one object
    down to the code that makes the executor. :meth:`check` raises what :meth:`make` would, before a
    job's long steps start.

    >>> ExecutorSpec("local", workers=1000).capped(3).workers
    3
    """

    kind: str = "local"
    workers: int | None = None
    address: str | None = None

    def check(self) -> "ExecutorSpec":
        """Raise :class:`InvalidInputError` (or :class:`ExecutorUnavailableError`) for a bad spec; return it."""
        check_executor(self.kind, self.workers, self.address)
        return self

    def capped(self, n_tasks: int) -> "ExecutorSpec":
        """This spec with at most ``n_tasks`` workers (and at least 1), when it names a count."""
        if self.workers is None:
            return self
        return replace(self, workers=max(1, min(int(self.workers), int(n_tasks))))

    def make(self, start_method: str | None = None, preload: Sequence[str] = ()) -> Executor:
        """The executor (:func:`make_executor`); the caller closes it (it is a context manager)."""
        return make_executor(self.kind, self.workers, self.address, start_method, preload)
