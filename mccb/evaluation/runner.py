"""Build the tasks of an evaluation and run them, one process per skill.

Every :class:`~mccb.evaluation.protocol.SkillTask` is independent and
:func:`~mccb.evaluation.protocol.run_skill` is a pure function of it, so the
tasks go to a :class:`concurrent.futures.ProcessPoolExecutor` and the results
come back in task order, whatever the order in which they finish. Each task
runs with BLAS limited to one thread (in the workers and in-process alike),
so that one worker and two give bit-identical numbers and two workers do not
oversubscribe two cores.
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Iterable, Sequence

from threadpoolctl import threadpool_limits

from mccb.datasets import lasa_names
from mccb.evaluation.protocol import DATASETS, METHODS, SkillResult, SkillTask, run_skill, skills_of
from mccb.exceptions import InvalidInputError

__all__ = ["default_workers", "build_tasks", "run_tasks"]


def default_workers() -> int:
    """Two workers, or fewer if the machine has fewer cores."""
    return max(1, min(2, os.cpu_count() or 1))


def build_tasks(
    datasets: Sequence[str],
    protocol: str = "train",
    methods: Sequence[str] = METHODS,
    rail_dir: str | os.PathLike[str] | None = None,
    shapes: Sequence[str] | None = None,
) -> list[SkillTask]:
    """One task per skill, datasets in the paper's order, LASA shapes by name.

    Args:
        datasets: Subset of :data:`~mccb.evaluation.protocol.DATASETS`.
        protocol: "train" or "loo".
        methods: Methods to run.
        rail_dir: Folder of the RAIL files.
        shapes: LASA shapes to evaluate (default: all 25).
    """
    unknown = [d for d in datasets if d not in DATASETS]
    if unknown:
        raise InvalidInputError(f"unknown dataset(s) {unknown}; choose from {', '.join(DATASETS)} or all")
    if shapes is not None:
        valid = lasa_names()
        bad = [s for s in shapes if s not in valid]
        if bad:
            raise InvalidInputError(f"unknown LASA shape(s) {', '.join(bad)}; valid shapes: {', '.join(valid)}")
        if not shapes:
            raise InvalidInputError("no LASA shape given")
    folder = None if rail_dir is None else os.fspath(rail_dir)
    tasks = []
    for dataset in DATASETS:
        if dataset not in datasets:
            continue
        skills = skills_of(dataset)
        if dataset == "lasa" and shapes is not None:
            skills = tuple(s for s in skills if s in shapes)
        for skill in skills:
            tasks.append(SkillTask(dataset, skill, protocol, tuple(methods), folder))
    return tasks


def _run_one(task: SkillTask) -> SkillResult:
    """Run one task with single-threaded BLAS (the same in every process)."""
    with threadpool_limits(limits=1):
        return run_skill(task)


def run_tasks(tasks: Sequence[SkillTask], workers: int | None = None, progress: bool = True) -> list[SkillResult]:
    """Run the tasks, in ``workers`` processes (1: in this process); results in task order.

    Args:
        tasks: From :func:`build_tasks`.
        workers: Processes (default :func:`default_workers`); never more than there are tasks.
        progress: Show a tqdm progress bar on stderr.

    Raises:
        InvalidInputError: from any task (the first one to fail); the other
            tasks are cancelled.
    """
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise InvalidInputError(f"workers must be at least 1, got {workers}")
    from mccb.exceptions import require

    tqdm = require("tqdm", "eval", "mccb evaluate's progress bar").tqdm
    bar = tqdm(total=len(tasks), desc="mccb evaluate", unit="skill", file=sys.stderr, disable=not progress,
               dynamic_ncols=True)
    try:
        if workers == 1 or len(tasks) <= 1:
            results = []
            for task in tasks:
                bar.set_postfix_str(f"{task.dataset}/{task.skill}", refresh=False)
                results.append(_run_one(task))
                bar.update()
            return results
        return _run_parallel(tasks, min(workers, len(tasks)), bar)
    finally:
        bar.close()


def _run_parallel(tasks: Sequence[SkillTask], workers: int, bar) -> list[SkillResult]:
    results: list[SkillResult | None] = [None] * len(tasks)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures: dict[Future[SkillResult], int] = {pool.submit(_run_one, t): i for i, t in enumerate(tasks)}
        pending: Iterable[Future[SkillResult]] = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                exc = fut.exception()
                if exc is not None:
                    for other in pending:
                        other.cancel()
                    raise exc
                i = futures[fut]
                results[i] = fut.result()
                bar.set_postfix_str(f"{tasks[i].dataset}/{tasks[i].skill}", refresh=False)
                bar.update()
    return [r for r in results if r is not None]
