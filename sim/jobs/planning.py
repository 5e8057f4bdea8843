"""A job's new scenes: drawn by seed around the demonstrations' scene, and what a reproduction must meet there.

One rule for every command that draws scenes -- ``mccb run``, ``mccb benchmark sim`` and
``mccb sim scene`` -- so scene K of seed S is the same scene in all three: :func:`plan_scene`
draws it around the nominal layout of a :class:`~sim.jobs.demonstrations.DemonstrationSet`
(:func:`sim.skills.variations.scene_layout`: ``numpy.random.default_rng([S, K])``) and reads
its targets: the start, the goal and the via points at the demonstrations' via nodes, from the
props, and the table bound ``z >= table + 2 cm`` (:data:`TABLE_CLEARANCE`). :func:`plan_scenes`
draws K of them; :func:`reproduce_in_scene` solves a reproduction for one, adding the table as
an inequality only where the equality-constrained reproduction would dip below it;
:func:`planned_tasks` does both for a job and turns each scene into the
:class:`~sim.jobs.worker.SceneTask` a worker tracks.

>>> from sim.jobs.demonstrations import load_demonstrations
>>> demos = load_demonstrations("pressing")
>>> [s.k for s in plan_scenes(demos, 3, seed=4)], plan_scene(demos, seed=4, k=2) == plan_scenes(demos, 3, seed=4)[2]
([0, 1, 2], True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from mccb.methods import Reproducer, enforces
from mccb.validation import check_positive_int
from sim.api import RolloutSettings
from sim.exceptions import SimInputError
from sim.jobs.demonstrations import DemonstrationSet
from sim.jobs.worker import SceneTask
from sim.skills import SkillLayout
from sim.skills.variations import DEFAULT_PLACEMENT, Placement, scene_layout

__all__ = ["SceneTargets", "PlannedScene", "plan_scene", "plan_scenes", "reproduce_in_scene", "reproduce_for",
           "planned_tasks", "TABLE_CLEARANCE"]

#: Lowest tool-centre height above the table a reproduction may plan (m).
TABLE_CLEARANCE = 0.02


@dataclass(frozen=True)
class SceneTargets:
    """Scene ``k`` of ``seed``: its layout, and what a reproduction must meet in it (skill frame).

    Attributes:
        k, seed: which scene of which seed.
        layout: the scene's props and start.
        via_nodes: the nodes the via points are met at.
        start, goal: (3,) points; ``via``: (n_via, 3), one per via node.
        lower: the bound ``[-inf, -inf, table + clearance]``.
    """

    k: int
    seed: int
    layout: SkillLayout
    via_nodes: tuple[int, ...]
    start: np.ndarray
    goal: np.ndarray
    via: np.ndarray
    lower: np.ndarray

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, SceneTargets) and (self.k, self.seed, self.layout, self.via_nodes)
                == (other.k, other.seed, other.layout, other.via_nodes))

    __hash__ = None  # type: ignore[assignment]

    @property
    def via_points(self) -> dict[int, np.ndarray]:
        """Via node -> point, as :meth:`mccb.MCCB.reproduce` takes them."""
        return {int(n): p for n, p in zip(self.via_nodes, self.via)}


@dataclass(frozen=True)
class PlannedScene:
    """A scene of a job, reproduced and ready to track: its targets, the reproduction ``X``
    (T, 3), whether the table bound had to be imposed, and the worker's task."""

    targets: SceneTargets
    X: np.ndarray
    table_bound_used: bool
    task: SceneTask


def plan_scene(demos: DemonstrationSet, seed: int, k: int, placement: Placement = DEFAULT_PLACEMENT,
               clearance: float = TABLE_CLEARANCE) -> SceneTargets:
    """Scene ``k`` of ``seed`` around the demonstrations' scene, and its targets (see the module doc)."""
    layout = scene_layout(demos.layout, seed, k, placement)
    t = layout.targets()
    if len(t["via"]) != len(demos.via_nodes):
        raise SimInputError(f"{layout.skill} scenes have {len(t['via'])} via point(s) but "
                            f"{len(demos.via_nodes)} via node(s) were given")
    lower = np.array([-np.inf, -np.inf, layout.table_z() + clearance])
    return SceneTargets(int(k), int(seed), layout, tuple(int(n) for n in demos.via_nodes),
                        np.asarray(t["start"], float), np.asarray(t["goal"], float),
                        np.asarray(t["via"], float).reshape(-1, 3), lower)


def plan_scenes(demos: DemonstrationSet, n_scenes: int, seed: int = 0,
                placement: Placement = DEFAULT_PLACEMENT) -> list[SceneTargets]:
    """Scenes 0 .. K-1 of ``seed`` (:func:`plan_scene`); scene k does not depend on K."""
    check_positive_int(n_scenes, "the number of scenes", error=SimInputError)
    return [plan_scene(demos, seed, k, placement) for k in range(int(n_scenes))]


def reproduce_in_scene(model: Reproducer, layout: SkillLayout, via_nodes: Sequence[int],
                       clearance: float = TABLE_CLEARANCE) -> tuple[np.ndarray, bool]:
    """The reproduction for a scene, and whether the table bound had to be imposed.

    Start, goal and via points come from the layout (:meth:`SkillLayout.targets`).
    An MCCB model that would dip below ``table + clearance`` is solved again with
    the lower bound ``z >= table + clearance``; other models (baselines, which do not
    enforce bounds, see :mod:`mccb.methods`) are returned as they are.
    """
    targets = layout.targets()
    if len(targets["via"]) != len(via_nodes):
        raise SimInputError(f"{layout.skill} scenes have {len(targets['via'])} via point(s) but "
                            f"{len(via_nodes)} via node(s) were given")
    via = {int(n): p for n, p in zip(via_nodes, targets["via"])}
    return reproduce_for(model, targets["start"], targets["goal"], via, layout.table_z() + clearance)


def reproduce_for(model: Reproducer, start: np.ndarray, goal: np.ndarray, via: dict[int, np.ndarray],
                  floor: float) -> tuple[np.ndarray, bool]:
    """The reproduction through these points, and whether the bound ``z >= floor`` had to be imposed
    (:func:`reproduce_in_scene`'s rule, for points that are not the layout's own: e.g. as perceived)."""
    X = model.reproduce(start, goal, via)
    if np.min(X[:, 2]) < floor - 1e-9 and "bounds" in enforces(model):
        lower = [-np.inf, -np.inf, floor]
        return model.reproduce(start, goal, via, lower=lower), True
    return X, False


def planned_tasks(model: Any, demos: DemonstrationSet, scenes: Sequence[SceneTargets],
                  settings: RolloutSettings) -> list[PlannedScene]:
    """Each scene reproduced by ``model`` and made the task a worker tracks with ``settings``."""
    out = []
    for scene in scenes:
        X, bounded = reproduce_in_scene(model, scene.layout, scene.via_nodes)
        task = SceneTask(X=X, layout=scene.layout, via_nodes=scene.via_nodes, duration=demos.duration,
                         settings=settings)
        out.append(PlannedScene(scene, X, bounded, task))
    return out
