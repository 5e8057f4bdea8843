"""Build the tasks of an evaluation and run them, one process per skill.

Every :class:`~mccb.evaluation.protocol.SkillTask` is independent and
:func:`~mccb.evaluation.protocol.run_skill` is a pure function of it, so the
tasks go to :func:`mccb.parallel.run_ordered` (the same pool as the sim
benchmark's): results in task order, BLAS limited to one thread per task, so
one worker and two give bit-identical numbers.
"""

from __future__ import annotations

import os
from typing import Sequence

from mccb.datasets import lasa_names
from mccb.evaluation.protocol import DATASETS, METHODS, SkillResult, SkillTask, run_skill, skills_of
from mccb.exceptions import InvalidInputError
from mccb.parallel import default_workers, run_ordered
from mccb.progress import progress as progress_bar
from mccb.validation import check_positive_int

__all__ = ["default_workers", "build_tasks", "run_tasks"]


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


def run_tasks(tasks: Sequence[SkillTask], workers: int | None = None, progress: bool = True) -> list[SkillResult]:
    """Run the tasks, in ``workers`` processes (1: in this process); results in task order.

    The pool is :func:`mccb.parallel.run_ordered` (BLAS pinned to one thread per task).

    Args:
        tasks: From :func:`build_tasks`.
        workers: Processes (default :func:`default_workers`); never more than there are tasks.
        progress: Show progress on stderr (:func:`mccb.progress.progress`: a bar in a terminal, lines in a log).

    Raises:
        InvalidInputError: from any task (the first one to fail); the other
            tasks are cancelled.
    """
    workers = default_workers() if workers is None else check_positive_int(workers, "workers")
    bar = progress_bar(len(tasks), "mccb evaluate", "skill", enabled=progress)

    def done(i: int, _: SkillResult) -> None:
        bar.set_postfix_str(f"{tasks[i].dataset}/{tasks[i].skill}", refresh=False)
        bar.update()

    try:
        return run_ordered(run_skill, tasks, workers, on_done=done)
    finally:
        bar.close()
