"""What a worker process runs: scenes tracked by one tracker per process, on any executor.

``mccb run`` and ``mccb benchmark sim`` turn each scene into a :class:`SceneTask`
(the reproduction, the layout, the via nodes; plain picklable data) and map
:func:`track_scene` over them with an :class:`mccb.parallel.Executor` (a local
process pool or Ray). :func:`track_scene` is pure: the same task gives the same
:class:`SceneOutcome` in any process, so results do not depend on the executor
or the worker count.

Per process, the :class:`~sim.tracker.Tracker` -- the robot's kinematic IK model
(robot + table, parsed and compiled from the robot MJCF) with its mink tasks and
limits -- is built once per robot file and :meth:`~sim.tracker.Tracker.reset` onto
each scene, and the physics scene is built once per skill and robot and re-posed
for each task's layout (:class:`~sim.scene_cache.SceneCache`: the same model as a
scene built for the layout, at a third to a fifth of the cost).

A filmed scene renders into a temporary file in the worker and returns the MP4's
bytes, which the caller writes (so a Ray worker on another machine can film too).
:func:`run_scenes` submits filmed scenes first, so that on two or more workers the
slow rendering runs beside the other rollouts instead of after them.
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from mccb.parallel import Executor

__all__ = ["SceneTask", "SceneOutcome", "track_scene", "run_scenes", "process_tracker", "process_scenes",
           "make_sim_executor"]

#: Per-process trackers, by robot (``repr`` of sim.track's ``robot``; ``None``: the embedded Panda).
_TRACKERS: dict[str | None, Any] = {}
#: This process's compiled scenes (a :class:`sim.scene_cache.SceneCache`, made at the first task).
_SCENES: Any = None


@dataclass(frozen=True)
class SceneTask:
    """One scene to track: the reproduction ``X`` (T, 3), skill frame, in ``layout``'s scene.

    ``video`` is the MP4 file name to film the rollout into (written by the caller
    from :attr:`SceneOutcome.video_bytes`); ``video_path`` the path the report names.
    """

    X: np.ndarray
    layout: Any
    via_nodes: tuple[int, ...]
    duration: float
    video: str | None = None
    video_path: str | None = None
    camera: str | None = None  # None: the skill's default camera
    robot: Any = None  # sim.track's robot: a name, a path or a RobotAdapter (None: the embedded Panda)
    limits: Any = None  # the verdict's sim.limits.Limits (None: the documented defaults)
    caption: dict[str, Any] | None = None  # what the video's caption names (scene k of K, method)
    trace: bool = False  # record per-tick paths and contact forces (sim.traces)
    figures: bool = False  # draw the report's per-scene figures here (needs trace), see sim.html_report


@dataclass(frozen=True)
class SceneOutcome:
    """The sim report (``mccb.sim.report/2``) of a scene, its video bytes if filmed, the task's time,
    its per-tick trace when the task asked for one, and the report's per-scene figures (PNG bytes
    by :func:`sim.html_report.scene_files` key) when it asked for those."""

    report: dict[str, Any]
    video_bytes: bytes | None
    seconds: float
    trace: dict[str, Any] | None = None
    figures: dict[str, bytes] | None = None
    #: ``trace`` as its ``.npz`` file's bytes (:func:`sim.traces.encode_trace`), encoded here.
    trace_npz: bytes | None = None


def make_sim_executor(name: str = "local", workers: int | None = None, address: str | None = None) -> Executor:
    """:func:`mccb.parallel.make_executor` for sim tasks.

    A local pool forks its workers from this process -- fast, the imports are already
    done -- unless this process may hold an OpenGL context (it has rendered a video):
    a forked copy of an EGL/llvmpipe context hangs at its first frame, so the workers
    are then forked from a clean server process that imports the sim itself.
    """
    from mccb.parallel import make_executor

    render = sys.modules.get("sim.render")
    rendered = render is not None and getattr(render, "_BACKEND", None) is not None
    if name == "local" and not rendered:
        import sim.api  # noqa: F401  (imported once here, so forked workers start with MuJoCo loaded)
    return make_executor(name, workers, address, start_method="forkserver" if rendered else None,
                         preload=("sim.api", "sim.worker") if rendered else ())


def process_tracker(robot: Any = None):
    """This process's tracker for ``robot`` (sim.track's; built at the first call, then reused)."""
    key = None if robot is None else repr(robot)
    tracker = _TRACKERS.get(key)
    if tracker is None:
        from sim.scene import Scene
        from sim.tracker import Tracker

        tracker = _TRACKERS[key] = Tracker(Scene(None, robot=robot))
    return tracker


def process_scenes():
    """This process's :class:`~sim.scene_cache.SceneCache` (made at the first call, then reused)."""
    global _SCENES
    if _SCENES is None:
        from sim.scene_cache import SceneCache

        _SCENES = SceneCache()
    return _SCENES


def track_scene(task: SceneTask) -> SceneOutcome:
    """Track one scene with this process's tracker and scenes; see the module doc."""
    from sim.api import track
    from sim.traces import encode_trace

    t0 = time.perf_counter()
    tracker = process_tracker(task.robot)
    kwargs = dict(layout=task.layout, via_nodes=list(task.via_nodes), duration=task.duration, camera=task.camera,
                  robot=task.robot, limits=task.limits, caption=task.caption, trace=task.trace, tracker=tracker,
                  scenes=process_scenes())
    if task.video is None:
        result = track(task.X, **kwargs)
        report, data = result.report, None
    else:
        with tempfile.TemporaryDirectory(prefix="mccb-video-") as tmp:
            path = Path(tmp) / task.video
            result = track(task.X, video=path, **kwargs)
            data = path.read_bytes() if path.is_file() else None
        report = dict(result.report)
        report["video"] = task.video_path if task.video_path is not None else task.video
    seconds = time.perf_counter() - t0  # the tracking (and filming), not the files made from it below
    npz = None if result.trace is None else encode_trace(result.trace)
    return SceneOutcome(report, data, seconds, result.trace, _figures(task, result), npz)


def _figures(task: SceneTask, result: Any) -> dict[str, bytes] | None:
    """The report's per-scene figures of this rollout, drawn here beside the other rollouts."""
    if not task.figures or result.trace is None:
        return None
    from sim.html_report import scene_figures

    return scene_figures(result.trace, result.report)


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
        from sim.exceptions import InvalidInputError

        raise InvalidInputError(f"Ray workers cannot import the skill layout module(s) {', '.join(missing)}: "
                                "install the skill in a module on the workers' path")
    from mccb.parallel import LocalExecutor

    return LocalExecutor(1)
