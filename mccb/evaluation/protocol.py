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
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np
from numpy.typing import NDArray

from mccb import metrics
from mccb.baselines import DMPBaseline, ProMPBaseline, constraint_error
from mccb.datasets import RAIL_SKILLS, lasa_names, load_lasa, load_rail, rail_path
from mccb.exceptions import InvalidInputError
from mccb.model import MCCB
from mccb.preprocessing import preprocess

__all__ = [
    "DATASETS",
    "DATASET_CHOICES",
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
#: The paper's five approaches ("mccb" is the paper's balance, weights "paper")
#: and "mccb-auto", MCCB's default balance (weights "auto", issue 11).
PRESET_METHODS: tuple[str, ...] = ("cartesian", "tangent", "laplacian", "uniform", "mccb", "mccb-auto")
#: The baselines past the paper (movement_primitives).
BASELINE_METHODS: tuple[str, ...] = ("promp", "dmp")
METHODS: tuple[str, ...] = (*PRESET_METHODS, *BASELINE_METHODS)
PROTOCOLS: tuple[str, ...] = ("train", "loo")

N_NODES = 100
N_COMPONENTS = 5
#: Via nodes (0-based) of the picking skill: the two picking points.
PICKING_VIA_NODES: tuple[int, ...] = (31, 64)

#: Method name -> weights preset of :class:`mccb.MCCB`.
_PRESET_WEIGHTS: dict[str, str] = {
    "cartesian": "cartesian",
    "tangent": "tangent",
    "laplacian": "laplacian",
    "uniform": "uniform",
    "mccb": "paper",
    "mccb-auto": "auto",
}


def metric_names(dataset: str) -> tuple[str, ...]:
    """Metrics reported for a dataset: SSE, DTWD, FD (+ SEA in 2-D) and the constraint error."""
    paper = ("sse", "dtwd", "fd", "sea") if dataset == "lasa" else ("sse", "dtwd", "fd")
    return (*paper, "constraint_error")


_METRIC_FUNCTIONS: dict[str, Callable[[FloatArray, FloatArray], float]] = {
    "sse": metrics.sse,
    "dtwd": metrics.dtwd,
    "fd": metrics.frechet,
    "sea": metrics.sea,
}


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
    methods: tuple[str, ...] = METHODS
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


class _Reproducer(Protocol):
    def reproduce(self, start: FloatArray, goal: FloatArray, via: Mapping[int, FloatArray] | None) -> FloatArray: ...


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


def fit_methods(
    D: FloatArray, methods: Sequence[str], via_nodes: Sequence[int]
) -> tuple[dict[str, _Reproducer], MCCB | None, MCCB | None]:
    """Fit every method on the training demonstrations D.

    The MCCB presets share one encoding: one fit (with the paper's alpha search
    only when "mccb" is wanted), the fixed weightings through
    :meth:`MCCB.with_weights`; "mccb-auto" is a fit of its own (its balance
    needs the demonstrations). Returns the fitted methods, the paper's "mccb"
    model (None without "mccb") and the model that holds the shared encoding
    (None without any preset).
    """
    fitted: dict[str, _Reproducer] = {}
    auto: MCCB | None = None
    base: MCCB | None = None
    presets = [m for m in methods if m in _PRESET_WEIGHTS]
    if presets:
        first = "paper" if "mccb" in presets else _PRESET_WEIGHTS[presets[0]]
        base = MCCB(n_components=N_COMPONENTS, weights=first, random_state=0).fit(D, via_nodes=list(via_nodes))
        if "mccb" in presets:
            auto = base
        for m in presets:
            weights = _PRESET_WEIGHTS[m]
            if weights == first:
                fitted[m] = base
            elif weights == "auto":
                fitted[m] = MCCB(n_components=N_COMPONENTS, weights="auto", random_state=0).fit(
                    D, via_nodes=list(via_nodes))
            else:
                fitted[m] = base.with_weights(weights)
    if "promp" in methods:
        fitted["promp"] = ProMPBaseline().fit(D)
    if "dmp" in methods:
        fitted["dmp"] = DMPBaseline().fit(D)
    return fitted, auto, base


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


def _check_task(task: SkillTask) -> None:
    if task.dataset not in DATASETS:
        raise InvalidInputError(f"unknown dataset {task.dataset!r}; choose from {', '.join(DATASET_CHOICES)}")
    if task.protocol not in PROTOCOLS:
        raise InvalidInputError(f"unknown protocol {task.protocol!r}; choose from {', '.join(PROTOCOLS)}")
    unknown = [m for m in task.methods if m not in METHODS]
    if unknown or not task.methods:
        raise InvalidInputError(f"unknown method(s) {unknown}; choose from {', '.join(METHODS)}")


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
    methods = tuple(m for m in METHODS if m in task.methods)  # canonical order
    D = load_demonstrations(task.dataset, task.skill, task.rail_dir)
    N = D.shape[0]
    via_nodes = via_nodes_of(task.dataset)
    names = metric_names(task.dataset)

    reproductions = {m: np.empty_like(D) for m in methods}
    weights: list[WeightRecord] = []
    full: MCCB | None = None  # a model fitted on all N demonstrations
    if task.protocol == "train":
        fitted, auto, full = fit_methods(D, methods, via_nodes)
        if auto is not None:
            weights.append(_weight_record(task, auto, None))
        for j in range(N):
            start, goal, via = constraints_of(D[j], via_nodes)
            for m in methods:
                reproductions[m][j] = fitted[m].reproduce(start, goal, via)
    else:
        for j in range(N):
            train = np.delete(D, j, axis=0)
            fitted, auto, _ = fit_methods(train, methods, via_nodes)
            if auto is not None:
                weights.append(_weight_record(task, auto, j))
            start, goal, via = constraints_of(D[j], via_nodes)
            for m in methods:
                reproductions[m][j] = fitted[m].reproduce(start, goal, via)

    scores: list[Score] = []
    for j in range(N):
        start, goal, via = constraints_of(D[j], via_nodes)
        for m in methods:
            X = reproductions[m][j]
            for metric in names:
                if metric == "constraint_error":
                    value = constraint_error(X, start, goal, via)
                else:
                    value = _METRIC_FUNCTIONS[metric](X, D[j])
                scores.append(Score(task.dataset, task.skill, j, m, metric, float(value)))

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
