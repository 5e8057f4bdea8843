"""Success-rate benchmark: every method, every skill, K new scenes, in the sim.

For each skill the demonstrations (embedded, or the RAIL recordings) are
preprocessed once; each method learns from them, reproduces the task in the
same K randomised scenes (:func:`sim.randomize.random_layouts`, same seed for
every method) under the scene's start, goal and via points, and the arm
tracks each reproduction (:func:`sim.track`). Methods: the paper's five
weightings of MCCB (``cartesian``, ``tangent``, ``laplacian``, ``uniform``,
``mccb``), the ProMP conditioned on the same points, and the DMP
(goal-conditioned; via points not enforced, but scored).

Outputs ``benchmark.csv`` (``source,skill,method,scenes,success_rate,via_hit_rate,
mean_goal_error_m,mean_tracking_rmse_m,most_failed_check,most_failed_count``) and
``benchmark.md`` (success rate, and which of the verdict's checks fails most per method).
Success is the verdict (:mod:`sim.verdict`): every check passed. The fits (one task per
(skill, method)) and then the scenes (one task each) run on a local process pool or
on Ray (:mod:`mccb.parallel`); results do not depend on either, nor on the number
of workers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from mccb.methods import METHODS
from mccb.tables import markdown_table as _markdown_table, write_csv
from mccb.validation import check_positive_int
from sim.exceptions import InvalidInputError
from sim.skills import SKILLS
from sim.verdict import most_failed

if TYPE_CHECKING:
    from mccb.parallel import Executor

__all__ = ["METHODS", "benchmark", "validate", "BenchmarkRow", "write_tables", "markdown_table", "run"]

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
    #: The verdict's check that failed in most scenes (sim.verdict), and in how many.
    most_failed_check: str | None = None
    most_failed_count: int = 0


def _demos_path(skill: str, source: str, rail_dir: str | None) -> str | None:
    if source == "embedded":
        return None
    from mccb.datasets import rail_path

    return str(rail_path(skill, rail_dir))


def _reproduce_task(task: tuple) -> tuple[np.ndarray, list]:
    """Fit ``method`` on ``skill``'s demonstrations and reproduce it in the K scenes.

    Returns the preprocessed demonstrations (for the report's figures) and, per scene,
    its :class:`~sim.worker.SceneTask` and whether the table bound was used.
    """
    skill, method, source, rail_dir, n_scenes, seed, robot, limits = task

    from mccb.methods import fit_methods
    from sim.pipeline import reproduce_in_scene
    from sim.randomize import random_layouts
    from sim.skill_data import load_demonstrations
    from sim.worker import SceneTask

    data = load_demonstrations(skill, _demos_path(skill, source, rail_dir))
    reproducer = fit_methods(data.D, [method], data.via_nodes)[0][method]
    scenes = []
    for layout in random_layouts(data.layout, n_scenes, seed):
        X, bounded = reproduce_in_scene(reproducer, layout, data.via_nodes)
        scenes.append((SceneTask(X=X, layout=layout, via_nodes=tuple(data.via_nodes), duration=data.duration,
                                 robot=robot, limits=limits), bounded))
    return data.D, scenes


def _row(source: str, skill: str, method: str, reports: Sequence[dict]) -> BenchmarkRow:
    hits = [v["hit"] for r in reports for v in r["via_points"]]
    goals = [r["goal_error_m"] for r in reports]  # None when the rollout diverged
    worst, count = most_failed(reports)
    return BenchmarkRow(source, skill, method, len(reports), float(np.mean([r["success"] for r in reports])),
                        float(np.mean(hits)) if hits else None,
                        # a diverged scene has no goal error: the mean is then unknown, not 0.0 m (the best)
                        None if None in goals else float(np.mean(goals)),
                        float(np.mean([r["tracking_rmse_m"] for r in reports])), worst, count)


def _save_cell_scene(cell: Path, k: int, seed: int, X, bounded: bool, report: dict, trace=None,
                     trace_npz: bytes | None = None) -> None:
    from sim.html_report import save_scene

    save_scene(cell, {"scene": k, "seed": [seed, k], "table_bound_used": bounded,
                      "reproduction": np.asarray(X).tolist(), "report": report}, trace, trace_npz)


def validate(skills: Sequence[str], methods: Sequence[str], n_scenes: int, source: str,
             rail_dir: str | None, workers: int | None, executor: str = "local", address: str | None = None) -> None:
    """Raise :class:`InvalidInputError` for a bad benchmark request, before anything runs."""
    from mccb.parallel import check_executor

    if isinstance(executor, str):
        check_executor(executor, workers, address)
    if not skills or not methods:
        raise InvalidInputError("give at least one skill and one method")
    for s in skills:
        if s not in SKILLS:
            raise InvalidInputError(f"unknown skill {s!r}; choose from {', '.join(SKILLS)}")
    for m in methods:
        if m not in METHODS:
            raise InvalidInputError(f"unknown method {m!r}; choose from {', '.join(METHODS)}")
    if source not in ("embedded", "rail"):
        raise InvalidInputError(f"source must be 'embedded' or 'rail', got {source!r}")
    check_positive_int(n_scenes, "the number of scenes", error=InvalidInputError)
    if workers is not None:
        check_positive_int(workers, "workers", error=InvalidInputError)
    for s in skills:  # fail fast on a missing RAIL folder, before any process starts
        _demos_path(s, source, rail_dir)


def benchmark(skills: Sequence[str] = tuple(SKILLS), methods: Sequence[str] = METHODS, n_scenes: int = 10,
              seed: int = 0, source: str = "embedded", rail_dir: str | None = None, workers: int | None = None,
              on_done: Callable[[BenchmarkRow], None] | None = None, executor: "str | Executor" = "local",
              address: str | None = None, robot=None, limits=None,
              out: str | Path | None = None) -> list[BenchmarkRow]:
    """Run the benchmark; rows ordered by skill, then method, as given.

    Two rounds on the executor (a local pool of ``workers`` processes, default every
    core, or ``executor="ray"`` at ``address``; see :mod:`mccb.parallel`): one task per
    (skill, method) fits the method and reproduces it in the K scenes, then one task
    per scene tracks it (:func:`sim.worker.track_scene`). Every task is pure and pinned
    to one BLAS thread, so the rows do not depend on the executor or the worker count.

    ``robot`` and ``limits`` are :func:`sim.track`'s (default the embedded Panda and the
    documented limits). With ``out`` (a plain folder: ``mccb benchmark sim`` gives its
    run folder's staging folder), every scene's report is written to
    ``out/cells/<skill>/<method>/scene_XX.json`` and the first failing scene of each
    (skill, method) is filmed there (``scene_XX.mp4``, with its trace), in a third round.
    """
    from sim.worker import make_sim_executor, run_scenes

    validate(skills, methods, n_scenes, source, rail_dir, workers, executor, address)
    if robot is not None:  # a bad robot fails here, before any process starts
        from sim.robots import resolve_robot

        robot = resolve_robot(robot)
        robot.locate()
    n = int(n_scenes)
    pairs = [(s, m) for s in skills for m in methods]
    fit_tasks = [(s, m, source, rail_dir, n, seed, robot, limits) for s, m in pairs]
    own = isinstance(executor, str)
    pool = make_sim_executor(executor, workers, address) if own else executor
    try:
        fitted = pool.map(_reproduce_task, fit_tasks)
        flat = [task for _, scenes in fitted for task, _ in scenes]
        left = [n] * len(pairs)
        reports: list[list[dict | None]] = [[None] * n for _ in pairs]

        def done(i: int, outcome) -> None:
            p, k = divmod(i, n)
            reports[p][k] = outcome.report
            left[p] -= 1
            if left[p] == 0 and on_done is not None:
                on_done(_row(source, *pairs[p], reports[p]))

        run_scenes(pool, flat, on_done=done)
        if out is not None:
            _write_cells(Path(out), pool, pairs, fitted, reports, seed, n)
    finally:
        if own:
            pool.close()
    return [_row(source, s, m, r) for (s, m), r in zip(pairs, reports)]


def _write_cells(out: Path, pool, pairs, fitted, reports, seed: int, n: int) -> None:
    """Every scene's report per (skill, method) cell, and the first failing scene of each filmed."""
    from dataclasses import replace

    from sim.html_report import CELLS_DIR, save_demonstrations, scene_files
    from sim.worker import run_scenes

    films = []
    for (skill, method), (D, scenes), reps in zip(pairs, fitted, reports):
        cell = out / CELLS_DIR / skill / method
        cell.mkdir(parents=True, exist_ok=True)
        save_demonstrations(cell, D)  # for the cell's report.html
        for k, ((task, bounded), rep) in enumerate(zip(scenes, reps)):
            _save_cell_scene(cell, k, seed, task.X, bounded, rep)
        failed = [k for k, rep in enumerate(reps) if not rep["success"]]
        if failed:  # the same rollout again, filmed (deterministic)
            k = failed[0]
            name = scene_files(k)["video"]
            films.append((cell, k, scenes[k][1], replace(
                scenes[k][0], video=name, video_path=name, trace=True,
                caption={"scene": k, "n_scenes": n, "method": method})))
    outcomes = run_scenes(pool, [task for *_, task in films])
    from mccb.output import atomic_path

    for (cell, k, bounded, task), outcome in zip(films, outcomes):
        if outcome.video_bytes is not None:
            with atomic_path(cell / task.video) as tmp:
                tmp.write_bytes(outcome.video_bytes)
        _save_cell_scene(cell, k, seed, task.X, bounded, outcome.report, outcome.trace, outcome.trace_npz)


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
        # The verdict's most frequent failure per method (sim.verdict), "-" when every scene passed.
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
    from sim.html_report import CELLS_DIR, write_benchmark_report

    return write_benchmark_report(out, [{"skill": r.skill, "method": r.method, "source": r.source,
                                         "folder": f"{CELLS_DIR}/{r.skill}/{r.method}"} for r in rows], wall_time_s)


def run(out: Path, **kwargs) -> tuple[list[BenchmarkRow], float]:
    """Benchmark and write the tables and report.html into the plain folder ``out``; returns rows and wall time."""
    t0 = time.perf_counter()
    rows = benchmark(out=out, **kwargs)
    wall = time.perf_counter() - t0
    write_tables(rows, out, wall)
    write_report(rows, out, wall)
    return rows, wall
