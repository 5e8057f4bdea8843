"""The main job: demonstrations -> learned skill -> reproductions in new scenes -> validation.

:func:`learn_skill` fits MCCB on a :class:`~sim.jobs.demonstrations.DemonstrationSet`;
:func:`reproduce_in_scene` turns a scene layout into the reproduction's
constraints (start, goal, via points from the props) and solves it, adding
the table as an inequality constraint only where the equality-constrained
reproduction would dip below it; :func:`run_skill` does the whole job and
writes ``report.json``, ``skill.npz``, a video, per-scene ``scene_XX.json`` and
``scene_XX_trace.npz`` and ``report.html`` (:mod:`sim.report.html`). The scenes are
reproduced in this process and tracked on an executor (a process pool on every core, or
Ray; :mod:`sim.jobs.worker`, :mod:`mccb.parallel`): ``report.json`` is the same, byte for byte
apart from ``timings_s``, for any executor and worker count.

``report.json`` (schema ``mccb.sim.run/1``):

==================  =============================================================
key                 meaning
==================  =============================================================
``skill``           the skill
``demonstrations``  source, count, duration (s), via nodes
``weights``         ``alpha``, ``beta``, ``w`` (cartesian, tangent, laplacian), ``balance``,
                    ``members`` (leave-one-out models averaged), ``n_components`` (the GMM
                    size) and ``component_search`` (sizes tried, their held-out SSE; null
                    for a fixed size)
``success_rate``    fraction of scenes whose verdict passed (every check)
``robot``           the robot adapter's name
``most_failed_check``  the check that failed in most scenes, or ``null``
``via_hit_rate``    fraction of via points hit over all scenes
``provenance``      seed, scene count, placement, limits, tracker, the robot (adapter and a SHA-256
                    of its model files) and the code (mccb's version and git commit, Python, the
                    versions of mujoco, mink, dm_control, numpy): :mod:`sim.jobs.provenance`
``scenes``          per scene: ``seed``, ``layout``, ``table_bound_used``, and the
                    sim report (``mccb.sim.report/2``, see :mod:`sim.verdict.rollout_report`)
``timings_s``       ``demonstrate``/``load``, ``learn``, ``reproduce``, ``simulate`` (wall time of
                    the tracking on the executor), ``total``
==================  =============================================================
"""

from __future__ import annotations

import json
import time
import warnings
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from mccb.methods import METHODS, N_COMPONENTS, make_method
from mccb.model import MCCB
from mccb.output import RunFolder
from mccb.parallel import Executor, ExecutorSpec
from mccb.threads import single_threaded
from sim.api import RolloutSettings, Video
from sim.jobs.budget import check_budget
from sim.jobs.config import RunConfig
from sim.jobs.demonstrations import (ENSEMBLE_DEMONSTRATIONS, N_NODES, DemonstrationSet, embedded_path,
                                     load_demonstrations)
from sim.jobs.planning import TABLE_CLEARANCE, plan_scenes, planned_tasks, reproduce_in_scene
from sim.jobs.provenance import demonstrations_data, job_provenance
from sim.jobs.worker import make_sim_executor, run_scenes
from sim.report import figures
from sim.report.files import RUN_SCHEMA, page_files, save_demonstrations, save_scene, scene_files, scene_record
from sim.report.html import MAX_SCENE_FIGURES, run_figures, write_run_report
from sim.skills.variations import Placement
from sim.verdict.checks import format_failed, most_failed

__all__ = ["learn_skill", "reproduce_in_scene", "run_skill", "RunResult", "RunConfig", "summary_table",
           "TABLE_CLEARANCE", "RUN_SCHEMA"]


def learn_skill(demos: DemonstrationSet, weights: str | Sequence[float] = "mccb", random_state: int = 0,
                executor: Executor | None = None):
    """Fit :class:`mccb.MCCB` on the preprocessed demonstrations with the skill's via nodes.

    A preset name is looked up in the method table (:data:`mccb.methods.METHODS`);
    explicit weights (or the alias ``"auto"``) build the estimator with the table's components.
    ``executor`` fits the default's leave-one-out models on its workers (:meth:`mccb.MCCB.fit`).
    """
    if isinstance(weights, str) and weights in METHODS and METHODS[weights].preset is not None:
        model = make_method(weights).set_params(random_state=random_state)
    else:
        model = MCCB(n_components=N_COMPONENTS, weights=weights, random_state=random_state)
    return model.fit(demos.D, via_nodes=demos.via_nodes, executor=executor)


@dataclass
class RunResult:
    """What :func:`run_skill` produced."""

    report: dict[str, Any]
    out: Path
    #: The run's ``report.html`` (:mod:`sim.report.html`).
    html: Path | None = None
    #: Each scene's rollout time in its worker (s), for a JUnit report (:mod:`sim.report.junit`).
    scene_seconds: tuple[float, ...] = ()

    @property
    def success_rate(self) -> float:
        return float(self.report["success_rate"])


def run_skill(config: RunConfig | str, *, executor: Executor | None = None,
              progress: Callable[[str], None] | None = None, bar: Callable[[int], Any] | None = None,
              **deprecated: Any) -> RunResult:
    """Learn a skill from demonstrations and validate it in new scenes, as ``config`` says.

    Args:
        config: what to run (:class:`~sim.jobs.config.RunConfig`).
        executor: an open :class:`mccb.parallel.Executor` to fit and track on (left open);
            default the one ``config.executor`` names, made here and closed at the end.
        progress: called with status lines.
        bar: ``bar(total)`` returns a progress bar with ``update()``/``close()``.

    ``run_skill(skill, demos=..., n_scenes=..., ...)``, the keyword form of earlier releases,
    still works for a release, with a ``DeprecationWarning``.
    """
    if not isinstance(config, RunConfig):
        config, executor = _deprecated_config(config, executor, deprecated)
    elif deprecated:
        raise TypeError(f"run_skill() got unexpected keyword argument(s) {', '.join(sorted(deprecated))}")
    if executor is None:
        config.executor.check()
    say = progress or (lambda _msg: None)
    t_start = time.perf_counter()
    data = load_demonstrations(config.skill, config.demos)  # validates the skill and the file first
    check_budget(data.duration, config.n_scenes,
                 what="--scenes" if config.demos is None else f"--scenes with {config.demos}")
    # before the work starts: the robot's model files are found and hashed (a missing one fails here)
    provenance = job_provenance(seed=config.seed, n_scenes=config.n_scenes, placement=config.placement,
                                rollout=config.rollout, data=demonstrations_data(
                                    {config.skill: embedded_path(config.skill) if config.demos is None
                                     else config.demos}))
    # report.html, its figures, demonstrations.npy and the per-scene JSON and traces it reads
    planned = ["report.json", "skill.npz", *(scene_files(k)["video"] for k in config.filmed),
               *page_files(config.n_scenes)]
    # Output safety (issue 9): locked, an earlier run replaced only with force and only its files,
    # this run's files removed again if it fails or is interrupted; the report is written last.
    with RunFolder(config.out_dir, config.force, planned=planned, command="mccb run",
                   inputs=[] if config.demos is None else [config.demos]) as folder:
        own = make_sim_executor(config.executor) if executor is None else nullcontext(executor)
        with own as pool:  # our own pool is closed at the end, also on an error or Ctrl-C
            report, drawn, drawn_run, seconds = _run_in(folder, config, data, pool, say, bar, t_start, provenance)
        # after report.json: reads the scenes' files
        html = write_run_report(folder, report, drawn_figures=drawn, drawn_run=drawn_run)
    return RunResult(report=report, out=folder.out, html=html, scene_seconds=seconds)


def _run_in(folder: RunFolder, config: RunConfig, data: DemonstrationSet, pool: Executor,
            say: Callable[[str], None], bar: Callable[[int], Any] | None, t_start: float,
            provenance: dict[str, Any]):
    t_loaded = time.perf_counter()
    say(f"{config.skill}: {len(data.raw)} demonstrations from {data.source}; learning MCCB "
        f"(via nodes {data.via_nodes})")
    if len(data.raw) < ENSEMBLE_DEMONSTRATIONS:
        say(f"warning: {len(data.raw)} demonstrations: the default method's leave-one-out ensemble needs "
            f"{ENSEMBLE_DEMONSTRATIONS}, so this is the paper's single model, which passes fewer new scenes "
            "(with 4 demonstrations 75-100 % of them, with 3 50-75 %)")
    figures.preload()  # matplotlib imported once here: forked workers draw their scenes' figures without importing it
    with single_threaded():  # one BLAS thread, as in the workers: the same numbers on any machine load
        model = learn_skill(data, executor=pool)  # the leave-one-out models on the pool's workers
    with folder.file("skill.npz") as tmp:
        model.save(tmp)
    t_learned = time.perf_counter()
    save_demonstrations(folder, data.D)  # for report.html's figures

    # -- scenes: reproduced here, tracked on the executor (see sim.jobs.worker) ---------------
    with single_threaded():
        plans = planned_tasks(model, data, plan_scenes(data, config.n_scenes, config.seed, config.placement),
                              config.rollout)
    t_reproduced = time.perf_counter()
    names = [scene_files(k)["video"] if k in config.filmed else None for k in range(config.n_scenes)]
    tasks = [replace(p.task, trace=True, figures=k < MAX_SCENE_FIGURES,  # the report shows these unless others fail
                     video=None if names[k] is None else Video(str(folder.out / names[k]), k, config.n_scenes, "mccb"))
             for k, p in enumerate(plans)]
    pbar = bar(config.n_scenes) if bar is not None else None
    scenes = [scene_record(k, config.seed, p.X, p.table_bound_used, None) for k, p in enumerate(plans)]
    videos: list[str] = []

    def done(k: int, outcome) -> None:
        # scene_XX.json and scene_XX_trace.npz (for report.html) written as each scene comes back,
        # while the pool tracks the others; the worker has compressed the trace
        scenes[k]["report"] = outcome.report
        save_scene(folder, scenes[k], outcome.trace, trace_npz=outcome.trace_npz)
        if names[k] is not None and outcome.video_bytes is not None:
            with folder.file(names[k]) as tmp:
                tmp.write_bytes(outcome.video_bytes)
            videos.append(names[k])
        if pbar is not None:
            pbar.update(1)

    try:
        outcomes = run_scenes(pool, tasks, on_done=done)
    finally:  # also on an error or Ctrl-C, so the error line starts on a clean line
        if pbar is not None:
            pbar.close()
    t_reproduce, t_sim = t_reproduced - t_learned, time.perf_counter() - t_reproduced
    report = _report(config, data, model, scenes, videos, {
        "load": round(t_loaded - t_start, 3), "learn": round(t_learned - t_loaded, 3),
        "reproduce": round(t_reproduce, 3), "simulate": round(t_sim, 3),
        "total": round(time.perf_counter() - t_start, 3)}, provenance)
    folder.write_text("report.json", json.dumps(report, indent=1) + "\n")
    # report.html's run-wide figures, drawn side by side on the pool (the same bytes as drawn here)
    drawn_run = run_figures(report, np.asarray(data.D, float), pool)
    figures_of = {k: o.figures for k, o in enumerate(outcomes) if o.figures is not None}
    return report, figures_of, drawn_run, tuple(o.seconds for o in outcomes)


def _report(config: RunConfig, data: DemonstrationSet, model: Any, scenes: list[dict[str, Any]],
            videos: list[str], timings: dict[str, float], provenance: dict[str, Any]) -> dict[str, Any]:
    """``report.json`` (schema ``mccb.sim.run/1``, see the module doc)."""
    vias = [v["hit"] for s in scenes for v in s["report"]["via_points"]]
    return {
        "schema": RUN_SCHEMA,
        "skill": config.skill,
        "demonstrations": {"source": data.source, "count": len(data.raw), "duration_s": round(data.duration, 4),
                           "via_nodes": data.via_nodes, "n_nodes": N_NODES},
        # the balance's alpha, beta, w; for the ensemble (mccb.ensemble) the paper's balance on all the
        # demonstrations, the reproductions being the mean of its leave-one-out members
        "weights": {"alpha": model.alpha_.tolist(), "beta": model.beta_.tolist(), "w": model.weights_.tolist(),
                    "balance": model.balance_, "members": len(model.members_),
                    # the GMM size, and the held-out error of each size tried when it was chosen (mccb.components)
                    "n_components": model.n_components_,
                    "component_search": None if model.component_search_ is None else {
                        "candidates": list(model.component_search_.candidates),
                        "held_out_sse": [float(e) for e in model.component_search_.errors]}},
        "n_scenes": config.n_scenes,
        "seed": config.seed,
        "prop_range_m": config.placement.prop_range,
        "start_range_m": config.placement.start_range,
        "success_rate": float(np.mean([s["report"]["success"] for s in scenes])),
        "robot": scenes[0]["report"]["robot"],  # mccb.sim.report/2: the verdict's checks
        "most_failed_check": most_failed([s["report"] for s in scenes])[0],
        "via_hit_rate": float(np.mean(vias)) if vias else None,
        "provenance": provenance,
        "scenes": scenes,
        "videos": sorted(videos),
        "timings_s": timings,
    }


#: ``run_skill``'s keyword arguments before :class:`~sim.jobs.config.RunConfig` (deprecated).
_DEPRECATED_RUN = ("demos", "n_scenes", "seed", "out", "video", "force", "camera", "prop_range", "start_range",
                   "robot", "limits", "workers", "address")


def _deprecated_config(skill: str, executor: Any, old: dict[str, Any]) -> tuple[RunConfig, Executor | None]:
    """The :class:`RunConfig` (and open executor) of the keyword form ``run_skill(skill, ...)``."""
    unknown = sorted(set(old) - set(_DEPRECATED_RUN))
    if unknown:
        raise TypeError(f"run_skill() got unexpected keyword argument(s) {', '.join(unknown)}")
    warnings.warn("run_skill(skill, n_scenes=..., ...) is deprecated; pass a sim.jobs.RunConfig",
                  DeprecationWarning, stacklevel=3)
    kind = executor if isinstance(executor, str) else "local"
    rollout = RolloutSettings(robot=old.get("robot"), camera=old.get("camera"),
                              **({} if old.get("limits") is None else {"limits": old["limits"]}))
    placement = Placement(**{k: old[k] for k in ("prop_range", "start_range") if k in old})
    config = RunConfig(skill, **{k: old[k] for k in ("demos", "n_scenes", "seed", "out", "video", "force") if k in old},
                       placement=placement, rollout=rollout,
                       executor=ExecutorSpec(kind, old.get("workers"), old.get("address")))
    return config, None if isinstance(executor, str) or executor is None else executor


def summary_table(report: dict[str, Any]) -> str:
    """A console table of a run: one row per scene, and the totals."""
    rows = ["scene     success  via hits  goal err (mm)  tracking RMSE / largest (mm)  table bound"]
    for s in report["scenes"]:
        r = s["report"]
        hits = sum(v["hit"] for v in r["via_points"])
        goal = r["goal_error_m"]
        worst = r.get("max_tracking_error_m")
        tracking = f"{r['tracking_rmse_m'] * 1e3:.1f} / {'n/a' if worst is None else f'{worst * 1e3:.1f}'}"
        rows.append(f"scene_{s['scene']:02d}  {'yes' if r['success'] else 'NO':>7}  {hits:>4}/{len(r['via_points']):<3}  "
                    f"{'n/a' if goal is None else f'{goal * 1e3:.1f}':>13}  {tracking:>28}  "
                    f"{'yes' if s['table_bound_used'] else 'no':>11}")
        if not r["success"]:  # the failed checks, one per line (sim.verdict.checks)
            rows.append(format_failed(r, indent="       failed "))
    w = report["weights"]
    rows.append(f"success rate {report['success_rate']:.0%} over {report['n_scenes']} new scenes; "
                f"alpha = {np.round(w['alpha'], 3).tolist()}, w = {np.round(w['w'], 3).tolist()}"
                + (f" (the mean of {w['members']} leave-one-out models)" if w.get("members") else "")
                + (f", K = {w['n_components']} Gaussians" + (" by cross-validation" if w.get("component_search") else ""))
                + "; "
                f"{report['timings_s']['total']:.1f} s")
    return "\n".join(rows)
