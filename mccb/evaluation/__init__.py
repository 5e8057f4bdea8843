"""Reproduce the evaluation of Sec. IV of the paper, and go past it.

``mccb evaluate DATASET --out DIR`` (see :mod:`mccb.commands.evaluate`) runs the
paper's five approaches (and a ProMP and a DMP baseline) on the LASA shapes and
the RAIL skills, under the paper's training protocol or leave-one-out, and
writes CSV and Markdown tables and figures.

Modules, one concept each:

* :mod:`~mccb.evaluation.protocol`: run every method on one skill and score it;
* :mod:`~mccb.evaluation.runner`: build the tasks, run them in processes;
* :mod:`~mccb.evaluation.report`: CSV files and Markdown tables;
* :mod:`~mccb.evaluation.plots`: box plots and qualitative figures;

>>> from mccb.evaluation import SkillTask, run_skill
>>> result = run_skill(SkillTask("lasa", "Sshape", "train", ("cartesian", "mccb")))
>>> result.demos.shape, sorted(result.reproductions)
((7, 100, 2), ['cartesian', 'mccb'])
>>> sorted({s.metric for s in result.scores})
['constraint_error', 'dtwd', 'fd', 'sea', 'sse']
"""

from __future__ import annotations

from mccb.evaluation.protocol import (
    BASELINE_METHODS,
    DATASET_CHOICES,
    DATASETS,
    METHODS,
    PRESET_METHODS,
    PROTOCOLS,
    Score,
    SkillResult,
    SkillTask,
    WeightRecord,
    metric_names,
    run_skill,
)
from mccb.evaluation.runner import build_tasks, run_tasks

__all__ = [
    "DATASETS",
    "DATASET_CHOICES",
    "METHODS",
    "PRESET_METHODS",
    "BASELINE_METHODS",
    "PROTOCOLS",
    "SkillTask",
    "SkillResult",
    "Score",
    "WeightRecord",
    "metric_names",
    "run_skill",
    "build_tasks",
    "run_tasks",
]
