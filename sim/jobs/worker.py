"""What a worker process runs: scenes tracked by one simulator per process, on any executor.

``mccb run`` and ``mccb benchmark sim`` turn each scene into a :class:`SceneTask` (the
reproduction, the layout, the via nodes and the job's :class:`~sim.api.RolloutSettings`;
plain picklable data) and map :func:`track_scene` over them with an
:class:`mccb.parallel.Executor` (a local process pool or Ray). :func:`track_scene` is pure:
the same task gives the same :class:`SceneOutcome` in any process, so results do not depend
on the executor or the worker count.

Per process, one :class:`~sim.api.Simulator` keeps the robot's tracker -- its kinematic IK
model (robot + table, parsed and compiled from the robot MJCF) with its mink tasks and limits
-- built once per robot and :meth:`~sim.control.tracker.Tracker.reset` onto each scene, and the
physics scene built once per skill and robot and re-posed for each task's layout
(:class:`~sim.scene.cache.SceneCache`: the same model as a scene built for the layout, at a
third to a fifth of the cost).

A filmed scene renders into a temporary file in the worker and returns the MP4's
bytes, which the caller writes (so a Ray worker on another machine can film too).
:func:`run_scenes` submits filmed scenes first, so that on two or more workers the
slow rendering runs beside the other rollouts instead of after them.
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from mccb.parallel import Executor, ExecutorSpec, LocalExecutor
from sim.api import RolloutSettings, Simulator, Video
from sim.exceptions import SimInputError
from sim.report.html import scene_figures
from sim.report.traces import encode_trace

__all__ = ["SceneTask", "SceneOutcome", "track_scene", "run_scenes", "process_simulator", "make_sim_executor"]

#: This process's simulator (made at the first task, then reused).
_SIMULATOR: Simulator | None = None


@dataclass(frozen=True)
class SceneTask:
    """One scene to track: the reproduction ``X`` (T, 3), skill frame, in ``layout``'s scene.

    ``video``, when given, films the rollout: its ``path`` is what the report names, and the
    MP4 comes back as :attr:`SceneOutcome.video_bytes` for the caller to write under that
    path's file name.
    """

    X: np.ndarray
    layout: Any
    via_nodes: tuple[int, ...]
    duration: float
    settings: RolloutSettings = field(default_factory=RolloutSettings)
    video: Video | None = None
    trace: bool = False  # record per-tick paths and contact forces (sim.report.traces)
    figures: bool = False  # draw the report's per-scene figures here (needs trace), see sim.report.html


@dataclass(frozen=True)
class SceneOutcome:
    """The sim report (``mccb.sim.report/2``) of a scene, its video bytes if filmed, the task's time,
    its per-tick trace when the task asked for one, and the report's per-scene figures (PNG bytes
    by :func:`sim.report.files.scene_files` key) when it asked for those."""

    report: dict[str, Any]
    video_bytes: bytes | None
    seconds: float
    trace: dict[str, Any] | None = None
    figures: dict[str, bytes] | None = None
    #: ``trace`` as its ``.npz`` file's bytes (:func:`sim.report.traces.encode_trace`), encoded here.
    trace_npz: bytes | None = None


def make_sim_executor(spec: ExecutorSpec) -> Executor:
    """The executor ``spec`` names, made for sim tasks.

    A local pool forks its workers from this process -- fast, the imports are already
    done -- unless this process may hold an OpenGL context (it has rendered a video):
    a forked copy of an EGL/llvmpipe context hangs at its first frame, so the workers
    are then forked from a clean server process that imports the sim itself.
    """
    render = sys.modules.get("sim.report.video")
    rendered = render is not None and getattr(render, "_BACKEND", None) is not None
    return spec.make(start_method="forkserver" if rendered else None,
                     preload=("sim.api", "sim.jobs.worker") if rendered else ())


def process_simulator() -> Simulator:
    """This process's :class:`~sim.api.Simulator` (made at the first call, then reused)."""
    global _SIMULATOR
    if _SIMULATOR is None:
        _SIMULATOR = Simulator()
    return _SIMULATOR


def track_scene(task: SceneTask) -> SceneOutcome:
    """Track one scene with this process's simulator; see the module doc."""
    t0 = time.perf_counter()
    simulator = process_simulator()
    kwargs = dict(layout=task.layout, duration=task.duration, settings=task.settings, trace=task.trace)
    if task.video is None:
        result = simulator.track(task.X, via_nodes=list(task.via_nodes), **kwargs)
        report, data = result.report, None
    else:
        with tempfile.TemporaryDirectory(prefix="mccb-video-") as tmp:
            path = Path(tmp) / Path(task.video.path).name
            film = Video(path, task.video.scene, task.video.n_scenes, task.video.method)
            result = simulator.track(task.X, via_nodes=list(task.via_nodes), video=film, **kwargs)
            data = path.read_bytes() if path.is_file() else None
        report = dict(result.report)
        report["video"] = str(task.video.path)
    seconds = time.perf_counter() - t0  # the tracking (and filming), not the files made from it below
    npz = None if result.trace is None else encode_trace(result.trace)
    figures = scene_figures(result.trace, result.report) if task.figures and result.trace is not None else None
    return SceneOutcome(report, data, seconds, result.trace, figures, npz)


def run_scenes(executor: Executor, tasks: Sequence[SceneTask],
               on_done: Callable[[int, SceneOutcome], None] | None = None) -> list[SceneOutcome]:
    """:func:`track_scene` over ``tasks`` on ``executor``, filmed scenes submitted first; results in task order."""
    executor = _able_to_import(executor, tasks)
    order = sorted(range(len(tasks)), key=lambda i: (tasks[i].video is None, i))
    done = None if on_done is None else (lambda j, outcome: on_done(order[j], outcome))
    results = executor.map(track_scene, [tasks[i] for i in order], done)
    out: list[SceneOutcome | None] = [None] * len(tasks)
    for j, i in enumerate(order):
        out[i] = results[j]
    return out  # type: ignore[return-value]


def _importable(module: str) -> bool:
    if module == "__main__":
        return False
    top = module.partition(".")[0]  # can a fresh interpreter find it? (find_spec would look in sys.modules)
    for finder in sys.meta_path:
        try:
            if getattr(finder, "find_spec", None) and finder.find_spec(top, None) is not None:
                return True
        except (ImportError, ValueError, TypeError):
            continue
    return False


def _able_to_import(executor: Executor, tasks: Sequence[SceneTask]) -> Executor:
    """``executor``, or this process when its workers start from a fresh interpreter (Ray, a
    forkserver) and could not import a layout's class: a skill registered from a module that
    is not on the path (a forked worker inherits it). Ray raises instead."""
    fresh = executor.name == "ray" or getattr(executor, "start_method", None) in ("forkserver", "spawn")
    missing = sorted({type(t.layout).__module__ for t in tasks} if fresh else set())
    missing = [m for m in missing if not _importable(m)]
    if not missing:
        return executor
    if executor.name == "ray":
        raise SimInputError(f"Ray workers cannot import the skill layout module(s) {', '.join(missing)}: "
                            "install the skill in a module on the workers' path")
    return LocalExecutor(1)
