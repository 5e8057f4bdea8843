"""Success-rate benchmark: every method, every skill, K new scenes, in the sim.

For each skill the demonstrations (embedded, or the RAIL recordings) are
preprocessed once; each method learns from them, reproduces the task in the
same K randomised scenes (:func:`sim.randomize.random_layouts`, same seed for
every method) under the scene's start, goal and via points, and the arm
tracks each reproduction (:func:`sim.track`). Methods: the paper's five
weightings of MCCB (``cartesian``, ``tangent``, ``laplacian``, ``uniform``,
``mccb``), the ProMP conditioned on the same points, and the DMP
(goal-conditioned; via points not enforced, but scored).

Outputs ``report.html`` (:mod:`sim.html_report`: the matrix method x skill; per-scene
reports in ``cells/<skill>/<method>/scene_XX.json``, the first failing scene of each cell
filmed beside them), ``benchmark.csv`` (``source,skill,method,scenes,success_rate,via_hit_rate,
mean_goal_error_m,mean_tracking_rmse_m``) and ``benchmark.md``. One task per
(skill, method) runs in a process pool; results do not depend on the number
of workers.
"""

from __future__ import annotations

import csv
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from mccb.evaluation.protocol import METHODS
from sim.exceptions import InvalidInputError
from sim.skills import SKILLS

__all__ = ["METHODS", "benchmark", "validate", "BenchmarkRow", "write_tables", "markdown_table", "run"]

COLUMNS = ("source", "skill", "method", "scenes", "success_rate", "via_hit_rate", "mean_goal_error_m",
           "mean_tracking_rmse_m")


@dataclass(frozen=True)
class BenchmarkRow:
    source: str
    skill: str
    method: str
    scenes: int
    success_rate: float
    via_hit_rate: float | None
    mean_goal_error_m: float
    mean_tracking_rmse_m: float


def _demos_path(skill: str, source: str, rail_dir: str | None) -> str | None:
    if source == "embedded":
        return None
    from mccb.datasets import rail_path

    return str(rail_path(skill, rail_dir))


def _run_task(task: tuple) -> BenchmarkRow:
    skill, method, source, rail_dir, n_scenes, seed = task[:6]
    cell = Path(task[6]) / f"{skill}" / f"{method}" if len(task) > 6 and task[6] else None  # per-scene files
    from sim.api import track
    from mccb.evaluation.protocol import fit_methods
    from sim.pipeline import reproduce_in_scene
    from sim.randomize import random_layouts
    from sim.skill_data import load_demonstrations

    data = load_demonstrations(skill, _demos_path(skill, source, rail_dir))
    reproducer = fit_methods(data.D, [method], data.via_nodes)[0][method]
    successes, hits, goal_errors, rmses = [], [], [], []
    first_failed = None
    if cell is not None:  # an earlier benchmark's files of this cell
        for pattern in ("scene_*", "fig_*.png"):
            for old in cell.glob(pattern):
                old.unlink()
        cell.mkdir(parents=True, exist_ok=True)
        np.save(cell / "demonstrations.npy", np.asarray(data.D, float))  # for the cell's report.html
    for k, layout in enumerate(random_layouts(data.layout, n_scenes, seed)):
        X, bounded = reproduce_in_scene(reproducer, layout, data.via_nodes)
        report = track(X, layout=layout, via_nodes=data.via_nodes, duration=data.duration).report
        if cell is not None:
            _save_cell_scene(cell, k, seed, X, bounded, report)
            if first_failed is None and not report["success"]:
                first_failed = (k, layout, X, bounded)
        successes.append(report["success"])
        hits.extend(v["hit"] for v in report["via_points"])
        goal_errors.append(report["goal_error_m"] or 0.0)
        rmses.append(report["tracking_rmse_m"])
    if first_failed is not None:  # film the first failing scene (the same rollout again, deterministic)
        k, layout, X, bounded = first_failed
        from sim.html_report import scene_files

        res = track(X, layout=layout, via_nodes=data.via_nodes, duration=data.duration,
                    video=cell / scene_files(k)["video"], trace=True,
                    caption={"scene": k, "n_scenes": n_scenes, "method": method})
        _save_cell_scene(cell, k, seed, X, bounded, res.report, res.trace)
    return BenchmarkRow(source, skill, method, n_scenes, float(np.mean(successes)),
                        float(np.mean(hits)) if hits else None, float(np.mean(goal_errors)), float(np.mean(rmses)))


def _save_cell_scene(cell: Path, k: int, seed: int, X, bounded: bool, report: dict, trace=None) -> None:
    from sim.html_report import save_scene

    cell.mkdir(parents=True, exist_ok=True)
    save_scene(cell, {"scene": k, "seed": [seed, k], "table_bound_used": bounded,
                      "reproduction": np.asarray(X).tolist(), "report": report}, trace)


def validate(skills: Sequence[str], methods: Sequence[str], n_scenes: int, source: str,
             rail_dir: str | None, workers: int) -> None:
    """Raise :class:`InvalidInputError` for a bad benchmark request, before anything runs."""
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
    if isinstance(n_scenes, bool) or int(n_scenes) != n_scenes or n_scenes < 1:
        raise InvalidInputError(f"the number of scenes must be at least 1, got {n_scenes}")
    if int(workers) != workers or workers < 1:
        raise InvalidInputError(f"workers must be a positive integer, got {workers}")
    for s in skills:  # fail fast on a missing RAIL folder, before any process starts
        _demos_path(s, source, rail_dir)


def benchmark(skills: Sequence[str] = tuple(SKILLS), methods: Sequence[str] = METHODS, n_scenes: int = 10,
              seed: int = 0, source: str = "embedded", rail_dir: str | None = None, workers: int = 2,
              on_done: Callable[[BenchmarkRow], None] | None = None,
              out: str | Path | None = None) -> list[BenchmarkRow]:
    """Run the benchmark; rows ordered by skill, then method, as given.

    With ``out``, every scene's report is written to ``out/cells/<skill>/<method>/scene_XX.json``
    and the first failing scene of each (skill, method) is filmed there (``scene_XX.mp4``).
    """
    validate(skills, methods, n_scenes, source, rail_dir, workers)
    cells = None if out is None else str(Path(out) / "cells")
    tasks = [(s, m, source, rail_dir, int(n_scenes), seed, cells) for s in skills for m in methods]
    rows: dict[tuple[str, str], BenchmarkRow] = {}
    if workers == 1:
        for t in tasks:
            rows[t[:2]] = row = _run_task(t)
            if on_done:
                on_done(row)
    else:
        with ProcessPoolExecutor(max_workers=int(workers)) as pool:
            for t, row in zip(tasks, pool.map(_run_task, tasks)):
                rows[t[:2]] = row
                if on_done:
                    on_done(row)
    return [rows[t[:2]] for t in tasks]


def write_tables(rows: Sequence[BenchmarkRow], out: Path, wall_time_s: float | None = None) -> tuple[Path, Path]:
    """Write ``benchmark.csv`` and ``benchmark.md`` into ``out``."""
    out = Path(out)
    csv_path, md_path = out / "benchmark.csv", out / "benchmark.md"
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([getattr(r, c) if not isinstance(getattr(r, c), float) else f"{getattr(r, c):.6g}"
                        for c in COLUMNS])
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
        lines += [f"**{source} demonstrations**, {n} new scenes per skill: task success (via points hit)", "",
                  "| method | " + " | ".join(skills) + " |", "|---|" + "---:|" * len(skills)]
        for m in methods:
            cells = []
            for s in skills:
                r = next(x for x in sub if x.skill == s and x.method == m)
                via = "" if r.via_hit_rate is None else f" ({r.via_hit_rate:.0%})"
                cells.append(f"{r.success_rate:.0%}{via}")
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def run(out: Path, **kwargs) -> tuple[list[BenchmarkRow], float]:
    """Benchmark and write the tables; returns the rows and the wall time."""
    from sim.html_report import CELLS_DIR, write_benchmark_report

    t0 = time.perf_counter()
    rows = benchmark(out=out, **kwargs)
    wall = time.perf_counter() - t0
    write_tables(rows, out, wall)
    write_benchmark_report(out, [{"skill": r.skill, "method": r.method, "source": r.source,
                                  "folder": f"{CELLS_DIR}/{r.skill}/{r.method}"} for r in rows], wall)
    return rows, wall
