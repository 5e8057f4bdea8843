"""``mccb stress SKILL``: how far a skill is from failing, and whether it copes with a prop that moves.

For each axis (:mod:`sim.jobs.axes`) and each of its levels, every method reproduces the skill in K
scenes (scene k of the seed, drawn as ``mccb run`` draws it, under the level's placement) and the
Panda tracks it in MuJoCo under the level's perception, mid-motion move, physics and control rate. A
scene succeeds when its verdict passes: every check of :data:`sim.verdict.checks.CHECKS`, read from
the report's ``success``, so a check registered later counts here too.

**Methods.** The method table's (:data:`mccb.methods.METHODS`) run *open loop*: planned once, from
what the robot perceives at the start. ``NAME-online`` (:func:`stress_methods`: every method
:mod:`mccb.replanning` can re-plan; ``mccb-online`` the default model's) closes the loop: it
perceives the props through the perception model while it moves and, whenever the perceived goal or
via points change, re-plans from the executed prefix and joins the new plan C2
(:mod:`sim.control.online`). ``dmp-online`` switches its DMP's goal, ``promp-online`` conditions its
ProMP again.

**stress.json** (schema ``mccb.sim.stress/1``)::

    {"schema", "skill", "demonstrations", "methods", "n_scenes", "seed", "margin_success": 0.95,
     "axes": {AXIS: {"unit", "meaning", "levels": [...], "conditions": [...],
                     "methods": {METHOD: {"success": [...], "passed": [...], "ci95": [[lo, hi], ...],
                                          "margin": LEVEL | null, "most_failed": [CHECK | null, ...]}},
                     "first_failure": {"method", "level", "scene", "check", "video"} | null}},
     "replan_ms": {"method", "median", "p99", "max", "n", "cpu_median", "cpu_p99", "cpu_max", "bounded",
                   "by_method": {...}},
     "settings": {...}, "versions": {...}, "run": {...}}

``success`` is the fraction of the K scenes passed at each level, ``ci95`` its Wilson score interval
(Wilson 1927: the interval :func:`wilson_interval` gives), ``margin`` the farthest level from nominal up
to which every level succeeded in at least :data:`MARGIN_SUCCESS` of the scenes (null when the nominal
level did not). ``replan_ms`` is the wall time of the core re-solves of the first closed-loop method
listed (and their threads' CPU time, ``cpu_*``, which the machine's other processes do not inflate;
``bounded``: how many had to impose the table bound). ``run`` (executor, workers, wall time, load average, rollouts that reused their path's IK
reference in their process) and ``replan_ms`` are the only parts that depend on the machine and the
scheduling: the rest is the same for any worker count and on Ray.

**Run folders.** ``axes/<axis>/<level>/<method>/scene_XX.json`` per scene (the reproduction, the move,
the re-plans and the sim report), the first failure of each axis filmed beside its JSON
(``scene_XX.mp4``), and ``stress.html`` with a figure per axis (:mod:`sim.report.stress`).

**Work.** One task per (method, scene, conditions but the physics): the scene's plan, and its
rollouts under each physics level of the sweep, which share the plan's IK reference
(:meth:`sim.api.Simulator._plan`); a rollout the sweep asks for twice (the nominal level of every axis;
an open-loop method at every latency) runs once. Each worker fits each method once and keeps it (a
fit is deterministic: every process has the same model) instead of receiving the fitted model with
every task (3.5 MB for the default ensemble).
"""

from __future__ import annotations

import json
import math
import os
import platform
import tempfile
import time
from collections import OrderedDict, defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from mccb.methods import METHODS, fit_methods, make_method
from mccb.output import RunFolder
from mccb.parallel import Executor, ExecutorSpec
from mccb.provenance import distribution_versions
from mccb.replanning import can_replan, plans_as_reproduce, replanner
from mccb.threads import single_threaded
from mccb.validation import check_positive_int
from sim.api import RolloutSettings, Video
from sim.exceptions import SimInputError
from sim.jobs.axes import AXES, Axis, Conditions, axis_names, check_axes
from sim.jobs.budget import check_budget
from sim.jobs.demonstrations import DemonstrationSet, embedded_path, load_demonstrations
from sim.jobs.planning import plan_scene, reproduce_for
from sim.jobs.provenance import demonstrations_data, job_provenance
from sim.jobs.worker import make_sim_executor, process_simulator
from sim.report.files import scene_files
from sim.report.junit import SceneCases
from sim.report.stress import AXES_DIR, write_stress_page
from sim.report.traces import encode_trace
from sim.robot.adapters import resolve_robot
from sim.scene.physics import NOMINAL_PHYSICS, PhysicsScales
from sim.skills import layout_class
from sim.skills.perception import Perceiver
from sim.skills.world import ClosedLoop, World
from sim.verdict.checks import first_failed, most_failed

__all__ = ["StressConfig", "StressTask", "StressOutcome", "run_stress", "run_stress_task", "stress_methods",
           "base_method", "is_online", "wilson_interval", "margin_of", "STRESS_SCHEMA", "DEFAULT_METHODS",
           "MARGIN_SUCCESS", "VIDEO_CHOICES", "ONLINE", "level_name", "level_folder", "AXES_DIR"]

STRESS_SCHEMA = "mccb.sim.stress/1"
#: The suffix of a closed-loop method.
ONLINE = "-online"
#: The methods a sweep compares by default.
DEFAULT_METHODS = ("mccb-online", "mccb", "dmp-online", "promp-online")
#: The success rate a level must reach to lie within the margin.
MARGIN_SUCCESS = 0.95
#: ``--video``: film the first failure of each axis, or nothing.
VIDEO_CHOICES = ("first", "none")
#: A scene's mid-motion move is drawn from ``default_rng([seed, k, MOVE_STREAM])``: the same time and
#: direction at every distance and for every method.
MOVE_STREAM = 28


def stress_methods() -> tuple[str, ...]:
    """The methods a sweep can run: the method table's (open loop), then ``NAME-online`` for each one
    :mod:`mccb.replanning` can re-plan (closed loop)."""
    return tuple(METHODS) + tuple(f"{m}{ONLINE}" for m in METHODS if can_replan(make_method(m)))


def base_method(name: str) -> str:
    """The method table's entry a sweep's method is built from (``mccb-online`` -> ``mccb``)."""
    return name[: -len(ONLINE)] if name.endswith(ONLINE) else name


def is_online(name: str) -> bool:
    return name.endswith(ONLINE)


def level_name(level: float) -> str:
    """A level as its folder is named: ``0.05``, ``1``, ``100``."""
    return f"{level:g}"


def level_folder(axis: str, level: float, method: str) -> str:
    """The run folder of one method at one level of an axis, relative to the sweep's folder."""
    return f"{AXES_DIR}/{axis}/{level_name(level)}/{method}"


def wilson_interval(passed: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of ``passed`` successes in ``n`` trials (95 % for the default z):

    .. math:: \\frac{\\hat p + \\frac{z^2}{2n} \\pm z \\sqrt{\\frac{\\hat p (1 - \\hat p)}{n} + \\frac{z^2}{4n^2}}}
              {1 + \\frac{z^2}{n}}

    (Wilson, JASA 22, 1927; Brown, Cai and DasGupta, Stat. Sci. 16, 2001, recommend it for small n).

    >>> [round(v, 3) for v in wilson_interval(10, 10)]
    [0.722, 1.0]
    """
    if n <= 0:
        return (0.0, 1.0)
    p = passed / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # at 0 and n successes the interval ends at exactly 0 and 1 (the formula's, without the rounding)
    return (0.0 if passed == 0 else max(0.0, centre - half), 1.0 if passed == n else min(1.0, centre + half))


def margin_of(levels: Sequence[float], success: Sequence[float], threshold: float = MARGIN_SUCCESS) -> float | None:
    """The farthest level from nominal (the first) up to which every level reached ``threshold``.

    >>> margin_of([0.0, 0.05, 0.1], [1.0, 1.0, 0.4]), margin_of([1.0, 0.5], [0.9, 1.0])
    (0.05, None)
    """
    margin = None
    for level, rate in zip(levels, success):
        if rate < threshold - 1e-12:
            break
        margin = level
    return margin


def _check_methods(names: Sequence[str]) -> tuple[str, ...]:
    allowed = stress_methods()
    bad = [n for n in names if n not in allowed]
    if bad or not names:
        raise SimInputError(f"unknown method {bad[0]!r}; choose from {', '.join(allowed)}" if bad
                            else "give at least one method")
    return tuple(dict.fromkeys(names))


@dataclass(frozen=True)
class StressConfig:
    """``mccb stress``: sweep ``axes`` of ``skill`` in ``n_scenes`` scenes with ``methods``.

    Attributes:
        skill: a registered skill.
        demos: a demonstrations file (RAIL ``.mat`` or ``.npz``); ``None``: the embedded ones.
        axes: the axes to sweep (:data:`sim.jobs.axes.AXES`), in table order.
        levels: levels replacing an axis's defaults, ``{axis: (v1, v2, ...)}`` (checked in range).
        n_scenes, seed: scenes 0 .. K-1 of the seed at every level.
        methods: open-loop names of :data:`mccb.methods.METHODS` and their ``-online`` variants.
        out: output folder (default ``runs/<skill>-stress``); ``force`` replaces an earlier run's files.
        video: ``"first"``: film the first failure of each axis; ``"none"``.
        rollout: robot, limits, tracker, camera and video format of every rollout (the control rate
            comes from the level).
        executor: where the rollouts run (the results do not depend on it).
    """

    skill: str
    demos: str | Path | None = None
    axes: tuple[str, ...] = field(default_factory=axis_names)
    levels: Mapping[str, Sequence[float]] = field(default_factory=dict)
    n_scenes: int = 10
    methods: tuple[str, ...] = DEFAULT_METHODS
    seed: int = 0
    out: str | Path | None = None
    video: str = "first"
    force: bool = False
    rollout: RolloutSettings = field(default_factory=RolloutSettings)
    executor: ExecutorSpec = field(default_factory=ExecutorSpec)

    def __post_init__(self) -> None:
        layout_class(self.skill)  # an unknown skill names the registered ones
        object.__setattr__(self, "axes", check_axes(list(self.axes)))
        levels = {}
        for name, values in dict(self.levels).items():
            check_axes([name])
            if name not in self.axes:
                raise SimInputError(f"levels are given for {name}, which is not among the axes swept "
                                    f"({', '.join(self.axes)})")
            levels[name] = AXES[name].check(list(values))
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "methods", _check_methods(list(self.methods)))
        check_positive_int(self.n_scenes, "the number of scenes", error=SimInputError)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SimInputError(f"the seed must be a whole number >= 0, got {self.seed!r}")
        if self.video not in VIDEO_CHOICES:
            raise SimInputError(f"video must be 'first' or 'none', got {self.video!r}")

    @property
    def out_dir(self) -> Path:
        return Path(self.out) if self.out is not None else Path("runs") / f"{self.skill}-stress"

    def sweep(self) -> list[tuple[Axis, tuple[float, ...]]]:
        """Each axis swept and its levels."""
        return [(AXES[a], tuple(self.levels.get(a, AXES[a].levels))) for a in self.axes]


@dataclass(frozen=True)
class StressTask:
    """One scene of one method under one level's conditions, tracked under each of ``physics`` (which
    share its plan and the plan's IK reference); ``video`` films it (one physics level only)."""

    demos: DemonstrationSet
    method: str
    k: int
    seed: int
    conditions: Conditions
    physics: tuple[PhysicsScales, ...]
    settings: RolloutSettings
    video: Video | None = None
    trace: bool = False


@dataclass(frozen=True)
class StressOutcome:
    """One rollout of a sweep: its sim report, the plan, whether the table bound was imposed on it, the
    move and the re-plans (deterministic), the re-plans' solve times (ms, the machine's), and the
    video's and trace's bytes when filmed."""

    report: dict[str, Any]
    X: np.ndarray
    table_bound_used: bool
    move: dict[str, Any] | None
    replans: list[dict[str, Any]]
    replan_ms: list[float]
    replan_cpu_ms: list[float] = field(default_factory=list)
    video_bytes: bytes | None = None
    trace_npz: bytes | None = None
    #: Whether the rollout reused its path's IK reference from an earlier rollout in its process.
    ik_reused: bool = False


#: This process's fitted methods and re-planners, by (demonstrations, method): fitted at the first task.
_FITTED: "OrderedDict[tuple, tuple[Any, Any]]" = OrderedDict()


def _fitted(demos: DemonstrationSet, method: str) -> tuple[Any, Any]:
    """``method`` fitted on ``demos`` in this process (and its re-planner when it has one), kept."""
    key = (demos.skill, demos.D.tobytes(), tuple(demos.via_nodes), method)
    entry = _FITTED.get(key)
    if entry is None:
        with single_threaded():
            model = fit_methods(demos.D, [method], demos.via_nodes)[0][method]
        entry = _FITTED[key] = (model, replanner(model) if can_replan(model) else None)
        while len(_FITTED) > 8:
            _FITTED.popitem(last=False)
    return entry


def run_stress_task(task: StressTask) -> list[StressOutcome]:
    """Plan ``task``'s scene as its method does and track it under each of its physics levels (pure:
    the same task gives the same outcomes in any process)."""
    online = is_online(task.method)
    model, planner = _fitted(task.demos, base_method(task.method))
    c = task.conditions
    scene = plan_scene(task.demos, task.seed, task.k, c.placement)
    seed = (task.seed, task.k)
    goal, via_points = Perceiver(c.perception, lambda: [(-math.inf, scene.layout)], seed).targets(0.0)
    via = {int(n): p for n, p in zip(scene.via_nodes, via_points)}
    with single_threaded():
        if online:
            X = planner.plan(scene.start, goal, via, lower=scene.lower)
            bounded = bool(getattr(planner, "last_bounded", False))
        else:
            X, bounded = reproduce_for(model, scene.start, goal, via, float(scene.lower[2]))
    move = c.move.draw(scene.layout, task.demos.duration, np.random.default_rng([task.seed, task.k, MOVE_STREAM]))
    settings = replace(task.settings, tracker=c.rate.tracker_config(task.settings.tracker))
    loop = ClosedLoop(planner, c.perception, seed, lower=tuple(float(v) for v in scene.lower)) if online else None
    simulator = process_simulator()
    out = []
    for physics in task.physics:
        world = World(physics, () if move is None else (move,), loop)
        kwargs = dict(layout=scene.layout, via_nodes=list(scene.via_nodes), duration=task.demos.duration,
                      settings=settings, world=world, trace=task.trace)
        video_bytes, reused = None, simulator.n_plans_reused
        with single_threaded():
            if task.video is None:
                result = simulator.track(X, **kwargs)
            else:
                with tempfile.TemporaryDirectory(prefix="mccb-stress-") as tmp:
                    path = Path(tmp) / Path(task.video.path).name
                    result = simulator.track(X, video=replace(task.video, path=path), **kwargs)
                    video_bytes = path.read_bytes() if path.is_file() else None
        report = dict(result.report)
        if task.video is not None:
            report["video"] = str(task.video.path)
        out.append(StressOutcome(report, np.asarray(X), bounded, None if move is None else move.to_dict(),
                                 [r.to_dict() for r in result.replans], [r.solve_ms for r in result.replans],
                                 [r.cpu_ms for r in result.replans], video_bytes,
                                 None if result.trace is None else encode_trace(result.trace),
                                 simulator.n_plans_reused > reused))
    return out


@dataclass
class _Sweep:
    """A sweep's rollouts: each cell's (axis, level index, method) scenes as keys of the unique rollouts."""

    cells: dict[tuple[str, int, str], list[tuple]] = field(default_factory=dict)
    rollouts: "OrderedDict[tuple, int]" = field(default_factory=OrderedDict)
    paths: dict[int, list[str]] = field(default_factory=lambda: defaultdict(list))


def _rollout_key(method: str, conditions: Conditions) -> tuple[str, Conditions]:
    """The method and conditions a rollout really runs with: an open-loop method ignores latency, and a
    closed-loop one in a world that never changes what it perceives (no prop moves; the noise is held)
    never re-plans, so it runs its open-loop method's rollout when its first plan is that method's
    (:func:`mccb.replanning.plans_as_reproduce`; ``tests/test_closed_loop.py`` holds the equality)."""
    if is_online(method) and conditions.move.distance == 0 and plans_as_reproduce(make_method(base_method(method))):
        return base_method(method), conditions.for_open_loop()
    return method, conditions if is_online(method) else conditions.for_open_loop()


def _plan_sweep(config: StressConfig) -> _Sweep:
    sweep = _Sweep()
    for axis, levels in config.sweep():
        for i, level in enumerate(levels):
            conditions = axis.conditions(level)
            for method in config.methods:
                runs_as, effective = _rollout_key(method, conditions)
                keys = []
                for k in range(config.n_scenes):
                    key = (runs_as, k, effective)
                    index = sweep.rollouts.setdefault(key, len(sweep.rollouts))
                    sweep.paths[index].append(level_folder(axis.name, level, method))
                    keys.append(key)
                sweep.cells[(axis.name, i, method)] = keys
    return sweep


def _tasks(config: StressConfig, demos: DemonstrationSet, sweep: _Sweep) -> list[tuple[StressTask, list[int]]]:
    """The sweep's tasks (rollouts sharing a plan grouped), each with the unique rollouts it runs."""
    groups: "OrderedDict[tuple, list[tuple[PhysicsScales, int]]]" = OrderedDict()
    for (method, k, conditions), index in sweep.rollouts.items():
        groups.setdefault((method, k, replace(conditions, physics=NOMINAL_PHYSICS)), []).append(
            (conditions.physics, index))
    light = replace(demos, raw=[], extra={})  # what a worker needs: D, the via nodes, the duration, the layout
    return [(StressTask(light, method, k, config.seed, conditions, tuple(p for p, _ in members), config.rollout),
             [i for _, i in members]) for (method, k, conditions), members in groups.items()]


def _versions() -> dict[str, str | None]:
    """The versions of what the results depend on (the provenance recorded with them)."""
    return {"python": platform.python_version(), **distribution_versions(
        ("mccb", "numpy", "scipy", "scikit-learn", "mujoco", "mink", "dm_control", "daqp", "movement_primitives"))}


@dataclass
class StressResult:
    """What :func:`run_stress` produced: ``stress.json`` as a dict, the folder, the page."""

    summary: dict[str, Any]
    out: Path
    html: Path | None = None
    #: Per axis, level and method, its scenes' verdicts (for :func:`sim.report.junit.write_junit`).
    cases: list[SceneCases] = field(default_factory=list)


def run_stress(config: StressConfig, *, executor: Executor | None = None, bar: Callable[[int], Any] | None = None,
               progress: Callable[[str], None] | None = None) -> StressResult:
    """Run the sweep ``config`` asks for and write its folder (see the module doc).

    Args:
        config: the sweep.
        executor: an open executor to run on (left open); default the one ``config.executor`` names.
        bar: ``bar(total)`` -> a progress bar with ``update(n)``/``close()``, counting rollouts.
        progress: called with status lines.

    Raises:
        SimInputError: a bad robot, demonstrations file or executor, or a sweep that does not fit in
            memory (before anything runs).
    """
    say = progress or (lambda _msg: None)
    t_start = time.perf_counter()
    load_start = os.getloadavg()
    if executor is None:
        config.executor.check()
    if config.rollout.robot is not None:  # a bad robot fails here, before any process starts
        robot = resolve_robot(config.rollout.robot)
        robot.locate()
        config = replace(config, rollout=replace(config.rollout, robot=robot))
    demos = load_demonstrations(config.skill, config.demos)
    # before the work starts: the robot's model files are found and hashed (a missing one fails here)
    provenance = job_provenance(seed=config.seed, n_scenes=config.n_scenes, rollout=config.rollout,
                                data=demonstrations_data({config.skill: embedded_path(config.skill)
                                                          if config.demos is None else config.demos}))
    # refused before anything is planned or runs: at most every (level, method, scene) is a rollout
    most = config.n_scenes * len(config.methods) * sum(len(levels) for _, levels in config.sweep())
    check_budget(demos.duration, most, what="the sweep (--scenes x levels x methods)")
    sweep = _plan_sweep(config)
    tasks = _tasks(config, demos, sweep)
    say(f"{config.skill}: {len(sweep.rollouts)} rollouts ({len(config.axes)} axes, {config.n_scenes} scenes, "
        f"{len(config.methods)} methods) in {len(tasks)} tasks")
    planned = ["stress.json", "stress.html", *(f"fig_{a}.png" for a in config.axes)]
    with RunFolder(config.out_dir, config.force, planned=planned, patterns=(f"{AXES_DIR}/*/*/*/scene_*",),
                   command="mccb stress", inputs=[] if config.demos is None else [config.demos]) as folder:
        own = make_sim_executor(config.executor) if executor is None else None
        pool = own if own is not None else executor
        try:
            with folder.staging() as staging:
                results = _run(pool, tasks, sweep, config, staging, bar)
                films = _film_first_failures(pool, config, demos, sweep, results, staging)
        finally:
            if own is not None:
                own.close()
        summary = _summary(config, demos, sweep, results, films)
        summary["provenance"] = provenance
        summary["run"] = {"executor": config.executor.kind, "workers": getattr(pool, "workers", None),
                          "rollouts": len(sweep.rollouts), "tasks": len(tasks),
                          "ik_references_reused": sum(r["ik_reused"] for r in results.values()),
                          "wall_s": round(time.perf_counter() - t_start, 3),
                          "load_average": [round(load_start[0], 2), round(os.getloadavg()[0], 2)]}
        folder.write_text("stress.json", json.dumps(summary, indent=1) + "\n")
        html = write_stress_page(folder, summary)
    return StressResult(summary=summary, out=folder.out, html=html, cases=_cases(config, sweep, results))


def _cases(config: StressConfig, sweep: _Sweep, results: dict[int, dict]) -> list[SceneCases]:
    """Each (axis, level, method)'s scenes, named ``scene_XX[AXIS=LEVEL]``."""
    return [SceneCases(config.skill, method, [results[sweep.rollouts[key]]["report"]
                                              for key in sweep.cells[(axis.name, i, method)]],
                       variant=f"{axis.name}={level_name(level)}")
            for axis, levels in config.sweep() for i, level in enumerate(levels) for method in config.methods]


def _scene_json(k: int, seed: int, outcome: StressOutcome, conditions: Conditions) -> str:
    record = {"scene": k, "seed": [seed, k], "conditions": conditions.to_dict(), "move": outcome.move,
              "replans": outcome.replans, "table_bound_used": outcome.table_bound_used,
              "reproduction": np.asarray(outcome.X).tolist(), "report": outcome.report}
    return json.dumps(record, indent=1) + "\n"


def _run(pool: Executor, tasks, sweep: _Sweep, config: StressConfig, staging: Path, bar) -> dict[int, dict]:
    """Run the tasks; write each rollout's scene files as it comes back; keep what the summary reads."""
    keys = list(sweep.rollouts)
    results: dict[int, dict] = {}
    pbar = bar(len(keys)) if bar is not None else None

    def done(i: int, outcomes: list[StressOutcome]) -> None:
        for index, outcome in zip(tasks[i][1], outcomes):
            method, k, conditions = keys[index]
            text = _scene_json(k, config.seed, outcome, conditions)
            for path in sweep.paths[index]:
                target = staging / path / scene_files(k)["json"]
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_text(text)
            failed = first_failed(outcome.report)
            results[index] = {"success": bool(outcome.report["success"]), "report": _slim(outcome.report),
                              "first_failed": None if failed is None else failed["name"],
                              "replan_ms": outcome.replan_ms, "replan_cpu_ms": outcome.replan_cpu_ms,
                              "bounded": sum(r["bounded"] for r in outcome.replans),
                              "ik_reused": outcome.ik_reused}
        if pbar is not None:
            pbar.update(len(outcomes))

    try:
        pool.map(run_stress_task, [t for t, _ in tasks], on_done=done)
    finally:
        if pbar is not None:
            pbar.close()
    return results


def _slim(report: dict[str, Any]) -> dict[str, Any]:
    """What the summary reads of a report (its checks), not its figures."""
    return {"success": report["success"], "checks": report.get("checks", []), "robot": report.get("robot")}


def _first_failure(config: StressConfig, sweep: _Sweep, results: dict[int, dict], axis: str,
                   levels: Sequence[float]) -> tuple[str, int, int, tuple] | None:
    """The first failing scene of an axis: of the first method that fails on it, at its lowest failing level."""
    for method in config.methods:
        for i, _ in enumerate(levels):
            for k, key in enumerate(sweep.cells[(axis, i, method)]):
                if not results[sweep.rollouts[key]]["success"]:
                    return method, i, k, key
    return None


def _film_first_failures(pool: Executor, config: StressConfig, demos: DemonstrationSet, sweep: _Sweep,
                         results: dict[int, dict], staging: Path) -> dict[str, dict]:
    """Film the first failure of each axis again (the same rollout: deterministic) beside its JSON."""
    found = {}
    for axis, levels in config.sweep():
        first = _first_failure(config, sweep, results, axis.name, levels)
        if first is not None:
            found[axis.name] = (first, levels)
    films: dict[str, dict] = {}
    if config.video == "none" or not found:
        for name, ((method, i, k, key), levels) in found.items():
            films[name] = _failure_entry(method, levels[i], k, results[sweep.rollouts[key]], None)
        return films
    by_key: "OrderedDict[tuple, list[str]]" = OrderedDict()
    for name, ((method, i, k, key), levels) in found.items():
        by_key.setdefault((method, key), []).append(name)  # the cell's method names the video's caption
    light = replace(demos, raw=[], extra={})
    tasks = []
    for (method, key), names in by_key.items():
        runs_as, k, conditions = key
        video = Video(scene_files(k)["video"], k, config.n_scenes, method)
        tasks.append(StressTask(light, runs_as, k, config.seed, replace(conditions, physics=NOMINAL_PHYSICS),
                                (conditions.physics,), config.rollout, video=video, trace=False))
    outcomes = pool.map(run_stress_task, tasks)
    for ((method, key), names), (outcome,) in zip(by_key.items(), outcomes):
        k = key[1]
        for name in names:
            (m, i, _, _), levels = found[name]
            folder = staging / level_folder(name, levels[i], method)
            rel = f"{level_folder(name, levels[i], method)}/{scene_files(k)['video']}"
            if outcome.video_bytes is not None:
                folder.mkdir(parents=True, exist_ok=True)
                (staging / rel).write_bytes(outcome.video_bytes)
                # the same rollout, filmed: its report names the video and its frames
                (folder / scene_files(k)["json"]).write_text(_scene_json(k, config.seed, outcome, key[2]))
            films[name] = _failure_entry(method, levels[i], k, results[sweep.rollouts[key]],
                                         rel if outcome.video_bytes is not None else None)
    return films


def _failure_entry(method: str, level: float, k: int, result: dict, video: str | None) -> dict[str, Any]:
    return {"method": method, "level": level, "scene": k, "check": result["first_failed"], "video": video}


def _summary(config: StressConfig, demos: DemonstrationSet, sweep: _Sweep, results: dict[int, dict],
             films: dict[str, dict]) -> dict[str, Any]:
    """``stress.json`` (see the module doc), without its ``run`` part."""
    axes = {}
    for axis, levels in config.sweep():
        methods = {}
        for method in config.methods:
            cell = [[results[sweep.rollouts[key]] for key in sweep.cells[(axis.name, i, method)]]
                    for i in range(len(levels))]
            passed = [sum(r["success"] for r in scenes) for scenes in cell]
            success = [p / config.n_scenes for p in passed]
            methods[method] = {
                "success": success, "passed": passed,
                "ci95": [[round(lo, 4), round(hi, 4)] for lo, hi in (wilson_interval(p, config.n_scenes) for p in passed)],
                "margin": margin_of(levels, success),
                "most_failed": [most_failed([r["report"] for r in scenes])[0] for scenes in cell]}
        axes[axis.name] = {"unit": axis.unit, "meaning": axis.meaning, "levels": list(levels),
                           "conditions": [axis.conditions(v).to_dict() for v in levels], "methods": methods,
                           "first_failure": films.get(axis.name)}
    by_method = {}
    for method in config.methods:
        if not is_online(method):
            continue
        runs = [results[index] for key, index in sweep.rollouts.items() if key[0] == method]
        # (a rollout run as its open-loop method never re-planned: nothing is missing from these)
        cpu = _replan_stats([t for r in runs for t in r["replan_cpu_ms"]])
        by_method[method] = _replan_stats([t for r in runs for t in r["replan_ms"]]) | {
            "cpu_median": cpu["median"], "cpu_p99": cpu["p99"], "cpu_max": cpu["max"],
            "bounded": sum(r["bounded"] for r in runs)}
    first = next(iter(by_method), None)
    replan = {"method": first, **({k: v for k, v in by_method[first].items()} if first else _replan_stats([])),
              "by_method": by_method}
    rollout = config.rollout
    return {
        "schema": STRESS_SCHEMA,
        "skill": config.skill,
        "demonstrations": {"source": demos.source, "count": len(demos.raw), "duration_s": round(demos.duration, 4),
                           "via_nodes": list(demos.via_nodes)},
        "methods": list(config.methods),
        "n_scenes": config.n_scenes,
        "seed": config.seed,
        "margin_success": MARGIN_SUCCESS,
        "axes": axes,
        "replan_ms": replan,
        "settings": {"robot": "embedded" if rollout.robot is None else getattr(rollout.robot, "name", str(rollout.robot)),
                     "limits": rollout.limits.to_dict(),
                     "tracker": {k: v for k, v in vars(rollout.tracker).items()},
                     "video": config.video},
        "versions": _versions(),
    }


def _replan_stats(times: Sequence[float]) -> dict[str, Any]:
    if not times:
        return {"n": 0, "median": None, "p99": None, "max": None}
    a = np.asarray(times, float)
    return {"n": int(len(a)), "median": round(float(np.median(a)), 4), "p99": round(float(np.percentile(a, 99)), 4),
            "max": round(float(np.max(a)), 4)}
