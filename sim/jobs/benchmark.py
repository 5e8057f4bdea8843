"""Success-rate benchmark: every method, every skill, K new scenes, in the sim.

For each skill the demonstrations (embedded, or the RAIL recordings) are
preprocessed once; each method learns from them, reproduces the task in the
same K randomised scenes (:func:`sim.skills.variations.random_layouts`, same seed for
every method) under the scene's start, goal and via points, and the arm
tracks each reproduction (:func:`sim.track`). Methods: the paper's five
weightings of MCCB (``cartesian``, ``tangent``, ``laplacian``, ``uniform``,
``mccb``), the ProMP conditioned on the same points, and the DMP
(goal-conditioned; via points not enforced, but scored).

Outputs ``benchmark.csv`` (``source,skill,method,scenes,success_rate,via_hit_rate,
mean_goal_error_m,mean_tracking_rmse_m,most_failed_check,most_failed_count``),
``benchmark.md`` (success rate, and which of the verdict's checks fails most per method) and
``benchmark.json`` (schema ``mccb.sim.benchmark/1``: ``source``, ``skills``, ``methods``,
``n_scenes``, ``seed``, the same ``rows``, the job's ``provenance`` -- seed, scenes, placement,
limits, robot and its model files' hash, the code's versions, :mod:`sim.jobs.provenance` -- and
``wall_time_s``), which ``mccb compare`` reads with the cells' scene reports.
Success is the verdict (:mod:`sim.verdict.checks`): every check passed. The fits (one task per
(skill, method)) and then the scenes (one task each) run on a local process pool or
on Ray (:mod:`mccb.parallel`); results do not depend on either, nor on the number
of workers.
"""

from __future__ import annotations

import dataclasses
import json
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from mccb.datasets import load_rail, rail_path
from mccb.methods import METHODS, fit_methods
from mccb.output import atomic_path
from mccb.parallel import Executor, ExecutorSpec
from mccb.tables import markdown_table as _markdown_table, write_csv
from sim.api import RolloutSettings, Video
from sim.jobs.budget import check_budget
from sim.jobs.config import BenchmarkConfig
from sim.jobs.demonstrations import embedded_path, load_demonstrations
from sim.jobs.planning import PlannedScene, plan_scenes, planned_tasks
from sim.jobs.provenance import demonstrations_data, job_provenance
from sim.jobs.worker import make_sim_executor, run_scenes
from sim.report.files import (BENCHMARK_JSON, BENCHMARK_SCHEMA, CELLS_DIR, save_demonstrations, save_scene,
                              scene_files, scene_record)
from sim.report.html import write_benchmark_report
from sim.report.junit import SceneCases
from sim.robot.adapters import resolve_robot
from sim.skills import layout_class
from sim.verdict.checks import most_failed

__all__ = ["METHODS", "benchmark", "validate", "estimate_seconds", "BenchmarkRow", "BenchmarkConfig", "BenchmarkRun",
           "write_tables", "markdown_table", "write_report", "write_json", "run", "COLUMNS"]

COLUMNS = ("source", "skill", "method", "scenes", "success_rate", "via_hit_rate", "mean_goal_error_m",
           "mean_tracking_rmse_m", "most_failed_check", "most_failed_count")


@dataclass(frozen=True)
class BenchmarkRow:
    source: str
    skill: str
    method: str
    scenes: int
    success_rate: float
    via_hit_rate: float | None
    mean_goal_error_m: float | None  # None when a scene diverged (no goal error)
    mean_tracking_rmse_m: float
    #: The verdict's check that failed in most scenes (sim.verdict.checks), and in how many.
    most_failed_check: str | None = None
    most_failed_count: int = 0


def _demos_path(skill: str, source: str, rail_dir: str | None) -> str | None:
    return None if source == "embedded" else str(rail_path(skill, rail_dir))


def _reproduce_task(task: tuple[str, str, BenchmarkConfig]) -> tuple[np.ndarray, list[PlannedScene]]:
    """Fit ``method`` on ``skill``'s demonstrations and reproduce it in the benchmark's K scenes.

    Returns the preprocessed demonstrations (for the report's figures) and the planned scenes
    (:func:`sim.jobs.planning.planned_tasks`: each with its task and whether the table bound was used).
    """
    skill, method, config = task
    data = load_demonstrations(skill, _demos_path(skill, config.source, config.rail_dir))
    reproducer = fit_methods(data.D, [method], data.via_nodes)[0][method]
    scenes = plan_scenes(data, config.n_scenes, config.seed, config.placement)
    return data.D, planned_tasks(reproducer, data, scenes, config.rollout)


def _row(source: str, skill: str, method: str, reports: Sequence[dict]) -> BenchmarkRow:
    hits = [v["hit"] for r in reports for v in r["via_points"]]
    goals = [r["goal_error_m"] for r in reports]  # None when the rollout diverged
    worst, count = most_failed(reports)
    return BenchmarkRow(source, skill, method, len(reports), float(np.mean([r["success"] for r in reports])),
                        float(np.mean(hits)) if hits else None,
                        # a diverged scene has no goal error: the mean is then unknown, not 0.0 m (the best)
                        None if None in goals else float(np.mean(goals)),
                        float(np.mean([r["tracking_rmse_m"] for r in reports])), worst, count)


#: What one scene's rollout costs on one core (s): building or re-posing its scene, the IK reference
#: and the physics of an 8 s skill (measured on the 2-core development machine, 0.3 s), with headroom.
SCENE_SECONDS = 0.5
#: What one (skill, method) cell's fit and reproductions cost on one core (s): the default ensemble's
#: fit dominates (about 1 s; the baselines and fixed weightings less).
CELL_SECONDS = 1.5


def estimate_seconds(config: BenchmarkConfig, workers: int) -> float:
    """A rough wall time of ``config`` on ``workers`` processes (to say what a benchmark will take)."""
    return (len(config.pairs) * CELL_SECONDS + config.scenes() * SCENE_SECONDS) / max(1, workers)


def validate(config: BenchmarkConfig) -> None:
    """Raise :class:`~sim.exceptions.SimInputError` for a bad benchmark request, before anything runs.

    The config checked its own fields; here the executor (Ray importable), the RAIL folder
    (present, for ``source="rail"``) and the memory the benchmark's scenes need
    (:func:`sim.jobs.budget.check_budget`: every cell's scene reports are kept until the tables
    are written) are checked too.
    """
    config.executor.check()
    durations = []
    for s in config.skills:  # fail fast on a missing RAIL folder, before any process starts
        path = _demos_path(s, config.source, config.rail_dir)
        durations.append(layout_class(s).demo_duration if path is None else
                         max(float(t[-1] - t[0]) for t in load_rail(path, return_time=True)[1]))
    check_budget(max(durations), config.scenes(), what=f"--scenes {config.n_scenes} for {len(config.skills)} "
                 f"skill(s) x {len(config.methods)} method(s)")


def benchmark(config: BenchmarkConfig | None = None, *, executor: Executor | None = None,
              on_done: Callable[[BenchmarkRow], None] | None = None, out: str | Path | None = None,
              **deprecated: Any) -> list[BenchmarkRow]:
    """Run the benchmark; rows ordered by skill, then method, as given.

    Two rounds on the executor (``executor``, left open, or the one ``config.executor`` names,
    made and closed here: a local pool, default every core, or Ray; see :mod:`mccb.parallel`):
    one task per (skill, method) fits the method and reproduces it in the K scenes, then one
    task per scene tracks it (:func:`sim.jobs.worker.track_scene`). Every task is pure and pinned
    to one BLAS thread, so the rows do not depend on the executor or the worker count.

    With ``out`` (a plain folder: ``mccb benchmark sim`` gives its run folder's staging folder),
    every scene's report is written to ``out/cells/<skill>/<method>/scene_XX.json`` and the first
    failing scene of each (skill, method) is filmed there (``scene_XX.mp4``, with its trace), in
    a third round.

    ``benchmark(skills=..., methods=..., n_scenes=..., workers=..., robot=..., limits=...)``, the
    keyword form of earlier releases, still works for a release, with a ``DeprecationWarning``.
    """
    if config is None or deprecated:
        config, executor = _deprecated_config(config, executor, deprecated)
    return _benchmark(config, executor, on_done, out)[0]


def _benchmark(config: BenchmarkConfig, executor: Executor | None, on_done: Callable[[BenchmarkRow], None] | None,
               out: str | Path | None) -> tuple[list[BenchmarkRow], list[list[dict]], list[list[float]]]:
    """:func:`benchmark`'s rows, and every scene's report and rollout time by (skill, method)."""
    if executor is None:
        validate(config)
    else:
        for s in config.skills:
            _demos_path(s, config.source, config.rail_dir)
    if config.rollout.robot is not None:  # a bad robot fails here, before any process starts
        robot = resolve_robot(config.rollout.robot)
        robot.locate()
        config = replace(config, rollout=replace(config.rollout, robot=robot))
    n, pairs = config.n_scenes, config.pairs
    pool = make_sim_executor(config.executor) if executor is None else executor
    try:
        fitted = pool.map(_reproduce_task, [(s, m, config) for s, m in pairs])
        flat = [scene.task for _, scenes in fitted for scene in scenes]
        left = [n] * len(pairs)
        reports: list[list[dict | None]] = [[None] * n for _ in pairs]
        seconds: list[list[float]] = [[0.0] * n for _ in pairs]

        def done(i: int, outcome) -> None:
            p, k = divmod(i, n)
            reports[p][k], seconds[p][k] = outcome.report, outcome.seconds
            left[p] -= 1
            if left[p] == 0 and on_done is not None:
                on_done(_row(config.source, *pairs[p], reports[p]))

        run_scenes(pool, flat, on_done=done)
        if out is not None:
            _write_cells(Path(out), pool, config, fitted, reports)
    finally:
        if executor is None:
            pool.close()
    rows = [_row(config.source, s, m, r) for (s, m), r in zip(pairs, reports)]
    return rows, reports, seconds  # type: ignore[return-value]


def _write_cells(out: Path, pool: Executor, config: BenchmarkConfig, fitted, reports) -> None:
    """Every scene's report per (skill, method) cell, and the first failing scene of each filmed."""
    films = []
    for (skill, method), (D, scenes), reps in zip(config.pairs, fitted, reports):
        cell = out / CELLS_DIR / skill / method
        cell.mkdir(parents=True, exist_ok=True)
        save_demonstrations(cell, D)  # for the cell's report.html
        for k, (scene, rep) in enumerate(zip(scenes, reps)):
            save_scene(cell, scene_record(k, config.seed, scene.X, scene.table_bound_used, rep))
        failed = [k for k, rep in enumerate(reps) if not rep["success"]]
        if failed:  # the same rollout again, filmed (deterministic)
            k = failed[0]
            name = scene_files(k)["video"]
            films.append((cell, k, scenes[k], replace(scenes[k].task, video=Video(name, k, config.n_scenes, method),
                                                        trace=True)))
    outcomes = run_scenes(pool, [task for *_, task in films])
    for (cell, k, scene, task), outcome in zip(films, outcomes):
        if outcome.video_bytes is not None:
            with atomic_path(cell / Path(task.video.path).name) as tmp:
                tmp.write_bytes(outcome.video_bytes)
        save_scene(cell, scene_record(k, config.seed, scene.X, scene.table_bound_used, outcome.report),
                   outcome.trace, outcome.trace_npz)


#: ``benchmark``'s keyword arguments before :class:`~sim.jobs.config.BenchmarkConfig` (deprecated).
_DEPRECATED_BENCHMARK = ("skills", "methods", "n_scenes", "seed", "source", "rail_dir", "workers", "address",
                         "robot", "limits")


def _deprecated_config(config: Any, executor: Any, old: dict[str, Any]) -> tuple[BenchmarkConfig, Executor | None]:
    """The :class:`BenchmarkConfig` (and open executor) of the keyword form ``benchmark(skills=..., ...)``."""
    if config is not None:
        raise TypeError("benchmark() takes a BenchmarkConfig or the older keyword arguments, not both")
    unknown = sorted(set(old) - set(_DEPRECATED_BENCHMARK))
    if unknown:
        raise TypeError(f"benchmark() got unexpected keyword argument(s) {', '.join(unknown)}")
    if old:
        warnings.warn("benchmark(skills=..., methods=..., ...) is deprecated; pass a sim.jobs.BenchmarkConfig",
                      DeprecationWarning, stacklevel=3)
    kind = executor if isinstance(executor, str) else "local"
    rollout = RolloutSettings(robot=old.get("robot"), **({} if old.get("limits") is None else {"limits": old["limits"]}))
    fields = {k: old[k] for k in ("skills", "methods", "n_scenes", "seed", "source", "rail_dir") if k in old}
    config = BenchmarkConfig(**fields, rollout=rollout, executor=ExecutorSpec(kind, old.get("workers"), old.get("address")))
    return config, None if isinstance(executor, str) or executor is None else executor


def write_tables(rows: Sequence[BenchmarkRow], out: Path, wall_time_s: float | None = None) -> tuple[Path, Path]:
    """Write ``benchmark.csv`` and ``benchmark.md`` into ``out``."""
    out = Path(out)
    csv_path, md_path = out / "benchmark.csv", out / "benchmark.md"
    # 6 significant digits and the csv module's "\r\n" line ends, as this file has always had.
    write_csv(csv_path, COLUMNS, ([getattr(r, c) for c in COLUMNS] for r in rows),
              float_format=lambda x: f"{x:.6g}", lineterminator="\r\n")
    md_path.write_text(markdown_table(rows) + (f"\nWall time {wall_time_s:.1f} s.\n" if wall_time_s else ""))
    return csv_path, md_path


def markdown_table(rows: Sequence[BenchmarkRow]) -> str:
    """Success rate (via-hit rate) per method and skill, one table per data source."""
    lines = []
    for source in dict.fromkeys(r.source for r in rows):
        sub = [r for r in rows if r.source == source]
        skills = list(dict.fromkeys(r.skill for r in sub))
        methods = list(dict.fromkeys(r.method for r in sub))
        n = sub[0].scenes
        table = []
        for m in methods:
            cells = []
            for s in skills:
                r = next(x for x in sub if x.skill == s and x.method == m)
                via = "" if r.via_hit_rate is None else f" ({r.via_hit_rate:.0%})"
                cells.append(f"{r.success_rate:.0%}{via}")
            table.append((m, *cells))
        lines += [f"**{source} demonstrations**, {n} new scenes per skill: verdict passed, every check (via points hit)", "",
                  _markdown_table(("method", *skills), table, align=("---",) + ("---:",) * len(skills)), ""]
        # The verdict's most frequent failure per method (sim.verdict.checks), "-" when every scene passed.
        failing = []
        for m in methods:
            cells = []
            for s in skills:
                r = next(x for x in sub if x.skill == s and x.method == m)
                cells.append("-" if r.most_failed_check is None else f"{r.most_failed_check} ({r.most_failed_count})")
            failing.append((m, *cells))
        lines += ["Check that fails most (scenes):", "",
                  _markdown_table(("method", *skills), failing, align=("---",) + ("---",) * len(skills)), ""]
    return "\n".join(lines)


def write_report(rows: Sequence[BenchmarkRow], out: Path, wall_time_s: float | None = None) -> Path:
    """Write ``out/report.html`` and each cell's page, from the cells :func:`benchmark` wrote into ``out``."""
    return write_benchmark_report(out, [{"skill": r.skill, "method": r.method, "source": r.source,
                                         "folder": f"{CELLS_DIR}/{r.skill}/{r.method}"} for r in rows], wall_time_s)


@dataclass(frozen=True)
class BenchmarkRun:
    """What :func:`run` did: the rows, every scene's report and rollout time, the wall time, the provenance.

    It unpacks as ``rows, wall_s`` (what :func:`run` returned before it returned this).
    """

    rows: list[BenchmarkRow]
    reports: list[list[dict[str, Any]]]
    seconds: list[list[float]]
    wall_s: float
    provenance: dict[str, Any]

    def __iter__(self):
        return iter((self.rows, self.wall_s))

    def cases(self) -> list[SceneCases]:
        """The scenes by (skill, method), for a JUnit report (:func:`sim.report.junit.write_junit`)."""
        return [SceneCases(r.skill, r.method, reps, secs) for r, reps, secs in zip(self.rows, self.reports,
                                                                                   self.seconds)]


def write_json(rows: Sequence[BenchmarkRow], out: Path, config: BenchmarkConfig, provenance: dict[str, Any],
               wall_time_s: float | None = None) -> Path:
    """Write ``out/benchmark.json`` (schema ``mccb.sim.benchmark/1``, see the module doc)."""
    data = {"schema": BENCHMARK_SCHEMA, "source": config.source, "skills": list(config.skills),
            "methods": list(config.methods), "n_scenes": config.n_scenes, "seed": config.seed,
            "rows": [dataclasses.asdict(r) for r in rows], "provenance": provenance,
            "wall_time_s": None if wall_time_s is None else round(wall_time_s, 3)}
    path = Path(out) / BENCHMARK_JSON
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=1) + "\n")
    return path


def run(out: Path, config: BenchmarkConfig, on_done: Callable[[BenchmarkRow], None] | None = None) -> BenchmarkRun:
    """Benchmark and write the tables, ``benchmark.json`` and report.html into the plain folder ``out``."""
    t0 = time.perf_counter()
    # the provenance first: its robot's files are hashed before the work starts (a missing one fails now)
    files = {s: _demos_path(s, config.source, config.rail_dir) or embedded_path(s) for s in config.skills}
    provenance = job_provenance(seed=config.seed, n_scenes=config.n_scenes, placement=config.placement,
                                rollout=config.rollout, data=demonstrations_data(files))
    rows, reports, seconds = _benchmark(config, None, on_done, out)
    wall = time.perf_counter() - t0
    write_tables(rows, out, wall)
    write_json(rows, out, config, provenance, wall)
    write_report(rows, out, wall)
    return BenchmarkRun(rows, reports, seconds, wall, provenance)
