"""Run every method on one skill, under the training or the leave-one-out protocol.

The protocol is the paper's (Sec. IV) and the original implementation's:

* each raw demonstration is resampled to ``n_nodes = 100`` nodes, aligned by
  DTW to demonstration 0 and smoothed with a 5-point moving average, all
  demonstrations of a skill together (:func:`mccb.preprocess`);
* every method gets 5 Gaussian components per coordinate (the MCCB presets);
* demonstration j is reproduced under its own start (node 0) and goal
  (node T-1) and, for *picking*, its own points at the via nodes 31 and 64;
* the reproduction is scored against demonstration j with SSE, DTWD, FD
  (and SEA for the 2-D LASA shapes), and by how far it misses its constraints
  (:func:`mccb.baselines.constraint_error`).

``protocol="train"`` fits every method on all N demonstrations (the paper's
numbers); ``protocol="loo"`` fits on the N-1 others and reproduces the held-out
one. Beware the training protocol for the ProMP: conditioned on the very
demonstration it was trained on, it nearly reproduces it (its weight
covariance has rank at most N-1), so its training error measures memorisation.

:func:`run_skill` is a pure function of its :class:`SkillTask`, so running
tasks in any order, in any process, gives bit-identical results.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from mccb import methods as _methods
from mccb.datasets import RAIL_SKILLS, lasa_names, load_lasa, load_rail, rail_path
from mccb.exceptions import InvalidInputError
from mccb.methods import Reproducer, fit_methods
from mccb.model import MCCB
from mccb.preprocessing import preprocess
from mccb.scoring import METRICS, metrics_for

__all__ = [
    "DATASETS",
    "DATASET_CHOICES",
    "DATASET_DIMS",
    "PRESET_METHODS",
    "BASELINE_METHODS",
    "METHODS",
    "PROTOCOLS",
    "N_NODES",
    "N_COMPONENTS",
    "SkillTask",
    "Score",
    "WeightRecord",
    "SkillResult",
    "metric_names",
    "via_nodes_of",
    "skills_of",
    "load_demonstrations",
    "constraints_of",
    "fit_methods",
    "run_skill",
]

FloatArray = NDArray[np.float64]

#: The four experiments of Sec. IV, in the paper's order.
DATASETS: tuple[str, ...] = ("lasa", *RAIL_SKILLS)
#: What ``mccb evaluate`` accepts.
DATASET_CHOICES: tuple[str, ...] = (*DATASETS, "all")
#: Every method, in table order: the live table of :mod:`mccb.methods`.
METHODS = _methods.METHODS
#: The paper's five approaches (the MCCB weightings; "mccb" is w = alpha / beta).
PRESET_METHODS: tuple[str, ...] = tuple(m for m in METHODS if METHODS[m].preset is not None)
#: The baselines past the paper (movement_primitives).
BASELINE_METHODS: tuple[str, ...] = tuple(m for m in METHODS if METHODS[m].preset is None)
PROTOCOLS: tuple[str, ...] = ("train", "loo")

N_NODES = _methods.N_NODES
N_COMPONENTS = _methods.N_COMPONENTS
#: Via nodes (0-based) of the picking skill: the two picking points.
PICKING_VIA_NODES: tuple[int, ...] = (31, 64)
#: Dimension of each dataset's trajectories (which metrics apply, see :func:`mccb.scoring.metrics_for`).
DATASET_DIMS: dict[str, int] = {"lasa": 2, **{s: 3 for s in RAIL_SKILLS}}


def metric_names(dataset: str) -> tuple[str, ...]:
    """Metrics reported for a dataset: every registered metric that applies to its dimension.

    Built in: SSE, DTWD, FD (+ SEA in 2-D) and the constraint error.
    """
    return tuple(m.name for m in metrics_for(DATASET_DIMS[dataset]))


def via_nodes_of(dataset: str) -> tuple[int, ...]:
    """Via nodes constrained in a dataset besides start and goal (picking only)."""
    return PICKING_VIA_NODES if dataset == "picking" else ()


def skills_of(dataset: str) -> tuple[str, ...]:
    """The skills of a dataset: the 25 LASA shapes, or the one RAIL skill."""
    if dataset == "lasa":
        return tuple(lasa_names())
    if dataset in RAIL_SKILLS:
        return (dataset,)
    raise InvalidInputError(f"unknown dataset {dataset!r}; choose from {', '.join(DATASET_CHOICES)}")


@dataclass(frozen=True)
class SkillTask:
    """One unit of work: every method on one skill under one protocol.

    Attributes:
        dataset: One of :data:`DATASETS`.
        skill: A LASA shape name (dataset "lasa") or the RAIL skill itself.
        protocol: "train" or "loo".
        methods: Methods to run, a subset of :data:`METHODS`.
        rail_dir: Folder of the RAIL files (None: the default of :func:`mccb.datasets.rail_path`).
    """

    dataset: str
    skill: str
    protocol: str = "train"
    methods: tuple[str, ...] = tuple(METHODS)
    rail_dir: str | None = None


@dataclass(frozen=True)
class Score:
    """One score of one method's reproduction of one demonstration."""

    dataset: str
    skill: str
    demo: int
    method: str
    metric: str
    value: float


@dataclass(frozen=True)
class WeightRecord:
    """MCCB's learned weights on one training set.

    Attributes:
        dataset, skill: Where they were learned.
        held_out: Demonstration left out of the training set (None: trained on all).
        coordinates: Coordinate names, e.g. ("cartesian", "tangent", "laplacian").
        alpha, beta, w: The preferential weights, the scaling factors and
            w = alpha / beta (eqs. 17-21).
    """

    dataset: str
    skill: str
    held_out: int | None
    coordinates: tuple[str, ...]
    alpha: tuple[float, ...]
    beta: tuple[float, ...]
    w: tuple[float, ...]


@dataclass
class SkillResult:
    """What :func:`run_skill` returns.

    Attributes:
        task: The task that produced it.
        scores: Every score, ordered by demo, method, metric.
        weights: MCCB's weights (one record for "train", one per fold for
            "loo"; empty when "mccb" is not among the methods).
        demos: (N, T, n) preprocessed demonstrations.
        reproductions: method -> (N, T, n); row j reproduces demonstration j
            (for "loo": by the model that did not see it).
        gmr_mean: (T, n) Cartesian GMR mean of all N demonstrations.
        seconds: Time the task took (not part of the results proper).
    """

    task: SkillTask
    scores: list[Score]
    weights: list[WeightRecord]
    demos: FloatArray
    reproductions: dict[str, FloatArray]
    gmr_mean: FloatArray
    seconds: float = field(default=0.0, compare=False)


def load_demonstrations(dataset: str, skill: str, rail_dir: str | None = None) -> FloatArray:
    """Load and preprocess one skill's demonstrations: (N, 100, n).

    Resampled to :data:`N_NODES` nodes, DTW-aligned to demonstration 0 and
    smoothed with the 5-point moving average, all demonstrations together.
    """
    if dataset == "lasa":
        raw = load_lasa(skill)
    elif dataset in RAIL_SKILLS:
        if skill != dataset:
            raise InvalidInputError(f"the RAIL dataset {dataset!r} has the single skill {dataset!r}, not {skill!r}")
        raw = load_rail(rail_path(dataset, rail_dir))
    else:
        raise InvalidInputError(f"unknown dataset {dataset!r}; choose from {', '.join(DATASET_CHOICES)}")
    return preprocess(raw, n_nodes=N_NODES, align=True, smooth=True, reference=0)


def constraints_of(
    demo: FloatArray, via_nodes: Sequence[int]
) -> tuple[FloatArray, FloatArray, dict[int, FloatArray]]:
    """A demonstration's own start, goal and via points (copies)."""
    return demo[0].copy(), demo[-1].copy(), {int(k): demo[k].copy() for k in via_nodes}


def _weight_record(task: SkillTask, model: MCCB, held_out: int | None) -> WeightRecord:
    return WeightRecord(
        dataset=task.dataset,
        skill=task.skill,
        held_out=held_out,
        coordinates=tuple(model.encoding_.names),
        alpha=tuple(float(a) for a in model.alpha_),
        beta=tuple(float(b) for b in model.beta_),
        w=tuple(float(w) for w in model.weights_),
    )


def _balanced(fitted: dict[str, Reproducer], auto: MCCB | None) -> MCCB | None:
    """The model whose learned weights ``weights.csv`` records: the paper's balance when it ran
    (K = 5, comparable with the paper), else the default's (the paper's balance at its own K)."""
    paper = fitted.get("mccb-paper")
    return paper if isinstance(paper, MCCB) else auto


def _check_task(task: SkillTask) -> None:
    if task.dataset not in DATASETS:
        raise InvalidInputError(f"unknown dataset {task.dataset!r}; choose from {', '.join(DATASET_CHOICES)}")
    if task.protocol not in PROTOCOLS:
        raise InvalidInputError(f"unknown protocol {task.protocol!r}; choose from {', '.join(PROTOCOLS)}")
    _methods.check_methods(task.methods)


def run_skill(task: SkillTask) -> SkillResult:
    """Run every method of ``task`` on its skill and score every reproduction.

    Training protocol: fit on all N demonstrations, reproduce each one under
    its own constraints. Leave-one-out: for each j, fit on the other N-1
    (preprocessed together with j, then held out) and reproduce j.

    Raises:
        InvalidInputError: unknown dataset, skill, protocol or method; missing data.
    """
    t0 = time.perf_counter()
    _check_task(task)
    methods = _methods.check_methods(task.methods)  # table order
    D = load_demonstrations(task.dataset, task.skill, task.rail_dir)
    N = D.shape[0]
    via_nodes = via_nodes_of(task.dataset)
    names = metric_names(task.dataset)
    if D.shape[2] != DATASET_DIMS[task.dataset]:  # pragma: no cover - the datasets are fixed
        raise InvalidInputError(f"{task.dataset} trajectories are {D.shape[2]}-D, expected {DATASET_DIMS[task.dataset]}")

    least = 2 if task.protocol == "train" else 3  # loo: each model fits N-1, and a fit needs two
    if N < least:
        source = "the LASA data" if task.dataset == "lasa" else rail_path(task.dataset, task.rail_dir)
        raise InvalidInputError(
            f"{task.dataset}/{task.skill}: {source} holds {N} demonstration{'s' if N != 1 else ''}; the {task.protocol} "
            f"protocol needs at least {least} ({'every model is fitted on all but one, and a fit needs two' if least == 3 else 'a fit needs two'})")

    reproductions = {m: np.empty_like(D) for m in methods}
    weights: list[WeightRecord] = []
    full: MCCB | None = None  # a model fitted on all N demonstrations
    if task.protocol == "train":
        fitted, auto, full = fit_methods(D, methods, via_nodes)
        balanced = _balanced(fitted, auto)
        if balanced is not None:
            weights.append(_weight_record(task, balanced, None))
        for m in methods:
            if isinstance(fitted[m], MCCB):  # every demonstration under its own points, one factorisation
                reproductions[m][:] = fitted[m].reproduce_batch(D[:, 0], D[:, -1], {k: D[:, k] for k in via_nodes})
                continue
            for j in range(N):
                start, goal, via = constraints_of(D[j], via_nodes)
                reproductions[m][j] = fitted[m].reproduce(start, goal, via)
    else:
        for j in range(N):
            train = np.delete(D, j, axis=0)
            fitted, auto, _ = fit_methods(train, methods, via_nodes)
            balanced = _balanced(fitted, auto)
            if balanced is not None:
                weights.append(_weight_record(task, balanced, j))
            start, goal, via = constraints_of(D[j], via_nodes)
            for m in methods:
                reproductions[m][j] = fitted[m].reproduce(start, goal, via)

    scores: list[Score] = []
    for j in range(N):
        start, goal, via = constraints_of(D[j], via_nodes)
        for m in methods:
            X = reproductions[m][j]
            for metric in names:
                value = METRICS[metric].score(X, D[j], start, goal, via)
                scores.append(Score(task.dataset, task.skill, j, m, metric, value))

    # The GMR mean of all N demonstrations, for the figures. The encoding is
    # the same for every weights preset, so a fixed preset skips the alpha search.
    if full is None:
        full = MCCB(n_components=N_COMPONENTS, weights="cartesian", random_state=0).fit(D)
    gmr_mean = full.mean_.copy()
    return SkillResult(
        task=task,
        scores=scores,
        weights=weights,
        demos=D,
        reproductions=reproductions,
        gmr_mean=gmr_mean,
        seconds=time.perf_counter() - t0,
    )
