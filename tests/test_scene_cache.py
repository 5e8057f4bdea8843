"""A re-posed scene (sim.scene.cache) is the scene MuJoCo compiles for the new layout, array for array."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import mujoco
import numpy as np
import pytest

from sim.skills.variations import random_layouts
from sim.scene.scene import Scene
from sim.scene.cache import SceneCache
from sim.skills import PickingLayout, PressingLayout, PushingLayout
from sim.control.tracker import Tracker
from sim.control.trajectory import TimedTrajectory


def model_differences(a: mujoco.MjModel, b: mujoco.MjModel) -> list[str]:
    """Names of the MjModel arrays (and statistics) that differ in any bit."""
    bad = [f for f in dir(b) if not f.startswith("_") and isinstance(getattr(b, f), np.ndarray)
           and not np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True)]
    return bad + [f"stat.{f}" for f in ("meaninertia", "meanmass", "meansize", "extent", "center")
                  if not np.array_equal(getattr(a.stat, f), getattr(b.stat, f))]


@pytest.mark.parametrize("cls", [PickingLayout, PressingLayout, PushingLayout])
def test_reposed_scenes_equal_scenes_built_for_the_layout(cls):
    cache = SceneCache()
    layouts = random_layouts(cls(), 5, seed=7)
    for layout in layouts:
        cached = cache.scene(layout)
        fresh = Scene(layout)
        assert model_differences(cached.model, fresh.model) == []
        np.testing.assert_array_equal(cached.data.qpos, fresh.data.qpos)
        assert cached.layout is layout
    assert (cache.n_built, cache.n_reposed) == (1, 4)
    # the cached scene's MJCF says where the props are now
    assert cached.mjcf_model.to_xml_string() == fresh.mjcf_model.to_xml_string()


def test_a_rollout_in_a_reposed_scene_is_the_rollout_in_a_new_scene():
    """Picking's monitor switches a captured magnet's contacts off in the model: the cache must
    undo that for the next scene, and track the same numbers as a scene built for it."""
    cache = SceneCache()
    layouts = random_layouts(PickingLayout(), 3, seed=1)
    tracker = None
    for layout in layouts:
        runs = []
        for scene in (cache.scene(layout), Scene(layout)):
            tracker = Tracker(scene) if tracker is None else tracker.reset(scene)
            X, _ = layout.scripted_path(60)
            monitor = layout.monitor(scene)
            rollout = tracker.rollout(TimedTrajectory(layout.frame.to_base(X), 3.0), monitor=monitor)
            runs.append((rollout.achieved.copy(), monitor.result()))
        np.testing.assert_array_equal(runs[0][0], runs[1][0])
        assert runs[0][1] == runs[1][1]
    assert cache.n_reposed == 2


def test_a_changed_size_is_reposed_exactly():
    cache = SceneCache()
    base = PickingLayout()
    cache.scene(base)
    wider = replace(base, magnet_radius=base.magnet_radius * 1.5)  # a size: still only numbers
    assert model_differences(cache.scene(wider).model, Scene(wider).model) == []
    assert cache.n_reposed == 1


@dataclass(frozen=True)
class _Unmarked(PickingLayout):
    reposable: ClassVar[bool] = False  # e.g. a user's skill whose connect() depends on the layout


def test_skills_not_marked_reposable_are_always_built():
    cache = SceneCache()
    for layout in random_layouts(_Unmarked(), 3, seed=0):
        cache.scene(layout)
    assert (cache.n_built, cache.n_reposed) == (3, 0)


@dataclass(frozen=True)
class _WithSpareBlock(PickingLayout):
    spare: bool = False

    def props(self):
        props = super().props()
        if self.spare:  # one prop more: not the cached scene's elements
            from sim.skills.picking import Block

            props.append(Block("spare", top=(0.3, 0.4, 0.05), table=self.table_z()))
        return props


def test_a_layout_with_other_props_gets_its_own_scene():
    cache = SceneCache()
    cache.scene(_WithSpareBlock())
    spare = _WithSpareBlock(spare=True)
    scene = cache.scene(spare)
    assert (cache.n_built, cache.n_reposed) == (2, 0)
    assert model_differences(scene.model, Scene(spare).model) == []
    assert scene.model.ngeom == Scene(PickingLayout()).model.ngeom + 1
