"""One compiled scene per skill and robot, re-posed for each new layout instead of rebuilt.

Building a :class:`~sim.scene.scene.Scene` cost about 140 ms on a slow machine (44-56 ms on a
fast one), nearly all of it in Python: parsing the robot MJCF again (47 ms of the 140),
building the arena and the props with :mod:`dm_control.mjcf` (38 ms), writing the XML
(31 ms) and binding the physics (20 ms); MuJoCo compiles it in 4 ms. The scenes of a run
differ only in where the props stand, so a worker process keeps one scene per (layout
class, robot, timestep) and :meth:`SceneCache.scene` moves its props for the next layout:

1. the new layout's props are built (their own MJCF roots only, nothing attached);
2. their elements are compared with the cached scene's, attribute by attribute:
   they must have the same elements, and may differ only in numeric attributes
   (positions, sizes, ...) of named bodies, geoms, sites and joints, and in a free
   prop's pose;
3. those attributes are set on an :class:`mujoco.MjSpec` of the cached scene
   (parsed once from its XML) and on the cached ``dm_control`` elements, the spec is
   compiled, and the new model's arrays are copied into the cached
   :class:`mujoco.MjModel` in place, so the scene's ``physics.bind`` handles and
   ids stay valid; the data is reset.

The model is then the one MuJoCo compiles from the new layout's own MJCF, number for
number (``tests/test_scene_cache.py`` compares every array of the two), at a third to a
fifth of the cost (15-20 ms against 44-56 ms on the fast machine). Anything else --
another prop count or type, an element added or removed, a changed string or reference,
a skill whose ``connect`` may depend on the layout -- builds the scene anew
(:attr:`sim.skills.base.SkillLayout.reposable` says which skills may be re-posed; the
built-in ones).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from dm_control import mjcf

from sim.scene.scene import Scene

__all__ = ["SceneCache"]

#: MJCF element kinds whose numeric attributes may be moved (``MjSpec.body(name)``, ``.geom(name)``, ...).
_KINDS = frozenset({"body", "geom", "site", "joint"})
#: MjModel arrays the copy leaves alone (names and strings: the same for the same elements).
_SKIP = frozenset({"names", "paths", "text_data", "plugin_attr", "names_map"})


class _Mismatch(Exception):
    """The new layout's props differ from the cached scene's in more than numbers."""


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, mjcf.Element) or isinstance(b, mjcf.Element):  # a reference: by name
        return (getattr(a, "name", None) == getattr(b, "name", None)
                and getattr(a, "tag", None) == getattr(b, "tag", None))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and bool(np.array_equal(a, b))
    return a == b


def _numeric(v: Any) -> bool:
    return isinstance(v, (int, float, np.ndarray)) and not isinstance(v, bool) and (
        not isinstance(v, np.ndarray) or v.dtype.kind in "fi")


def _walk(old: mjcf.Element, new: mjcf.Element, changes: list[tuple[mjcf.Element, str, Any]]) -> None:
    """Pair ``old`` (attached, in the cached scene) with ``new`` (a fresh prop's) and collect
    the numeric attribute changes; raise :class:`_Mismatch` on anything else."""
    if old.tag != new.tag or getattr(old, "name", None) != getattr(new, "name", None):
        raise _Mismatch(f"{old.tag} {getattr(old, 'name', None)!r} against {new.tag} {getattr(new, 'name', None)!r}")
    a, b = old.get_attributes(), new.get_attributes()
    if set(a) != set(b):
        raise _Mismatch(f"{old.tag} {getattr(old, 'name', None)!r}: attributes {sorted(set(a) ^ set(b))} set on "
                        "one side only")
    for attr, value in b.items():
        if _same(a[attr], value):
            continue
        if old.tag not in _KINDS or not getattr(old, "name", None) or not _numeric(value):
            raise _Mismatch(f"{old.tag} {getattr(old, 'name', None)!r}: {attr} changed")
        changes.append((old, attr, value))
    kids_old, kids_new = old.all_children(), new.all_children()
    if len(kids_old) != len(kids_new):
        raise _Mismatch(f"{old.tag} {getattr(old, 'name', None)!r}: {len(kids_old)} against {len(kids_new)} children")
    for x, y in zip(kids_old, kids_new):
        _walk(x, y, changes)


#: The sections of a prop's MJCF that hold its elements (attaching sets the global ones,
#: ``compiler``, ``option``, ``size``, ``visual``, to the scene's).
_SECTIONS = ("default", "asset", "worldbody", "contact", "equality", "tendon", "actuator", "sensor")


def _sections(root: mjcf.RootElement) -> list[mjcf.Element]:
    return [getattr(root, name) for name in _SECTIONS]


def _spec_element(spec: mujoco.MjSpec, el: mjcf.Element):
    found = getattr(spec, el.tag)(el.full_identifier) if el.tag in _KINDS else None
    if found is None:
        raise _Mismatch(f"{el.tag} {el.full_identifier!r} is not in the compiled scene")
    return found


def _spec_value(current: Any, value: Any, attr: str) -> Any:
    """``value`` in the form of the MjSpec attribute now holding ``current``."""
    if isinstance(current, (int, float)):
        return type(current)(np.asarray(value).reshape(-1)[0])
    arr = np.array(current, dtype=float).reshape(-1)
    v = np.asarray(value, dtype=float).reshape(-1)
    if len(v) > len(arr):
        raise _Mismatch(f"{attr}: {len(v)} values for {len(arr)}")
    arr[: len(v)] = v  # as the XML parser reads fewer values than the field holds
    return arr


class _Entry:
    """A cached scene and the MjSpec its model is compiled from."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.spec = mujoco.MjSpec.from_string(scene.mjcf_model.to_xml_string(), assets=scene.mjcf_model.get_assets())
        self.fields = [f for f in dir(scene.model) if not f.startswith("_") and f not in _SKIP
                       and isinstance(getattr(scene.model, f), np.ndarray)]

    def repose(self, layout: Any) -> Scene:
        scene = self.scene
        new_props = list(layout.props())
        if len(new_props) != len(scene.props):
            raise _Mismatch(f"{len(new_props)} props against {len(scene.props)}")
        changes: list[tuple[mjcf.Element, str, Any]] = []
        for old, new in zip(scene.props, new_props):
            if type(old) is not type(new) or old.name != new.name or old.free != new.free:
                raise _Mismatch(f"prop {new.name!r} ({type(new).__name__}) against {old.name!r}")
            if not (_same(old._quat, new._quat) and (old._pos is None) == (new._pos is None)):
                raise _Mismatch(f"prop {new.name!r}: attachment frame changed")
            if new._pos is not None and not _same(np.asarray(old._pos, float), np.asarray(new._pos, float)):
                changes.append((old.frame, "pos", np.asarray(new._pos, float)))
            for a, b in zip(_sections(old.mjcf_model), _sections(new.mjcf_model)):
                _walk(a, b, changes)
        # every target found and every value checked before anything is changed
        planned = []
        for el, attr, value in changes:
            spec_el = _spec_element(self.spec, el)
            if not hasattr(spec_el, attr):  # an MJCF spelling MjSpec stores otherwise (euler, xyaxes, ...)
                raise _Mismatch(f"{el.tag} {el.full_identifier!r}: {attr} is not an MjSpec attribute")
            planned.append((spec_el, el, attr, value, _spec_value(getattr(spec_el, attr), value, attr)))
        for spec_el, el, attr, value, spec_value in planned:
            setattr(spec_el, attr, spec_value)
            setattr(el, attr, value)  # the scene's MJCF says where the props are now
        for prop, new in zip(scene.props, new_props):
            prop._pos = new._pos
        # compiled again even with nothing moved: a rollout may have changed the model (a monitor
        # switches a held magnet's contacts off)
        model = self.spec.compile()
        for f in self.fields:
            np.copyto(getattr(scene.model, f), getattr(model, f))
        for f in ("meaninertia", "meanmass", "meansize", "extent"):
            setattr(scene.model.stat, f, getattr(model.stat, f))
        np.copyto(scene.model.stat.center, model.stat.center)
        scene.layout = layout
        scene.reset()  # (mj_resetData, then the arm at home)
        return scene


class SceneCache:
    """Compiled scenes kept for re-use, one per (layout class, robot, timestep); see the module doc.

    The scene it returns is the cached one, re-posed: a caller uses it for one rollout
    before asking for the next.

    Attributes:
        n_built: Scenes built from scratch (a first layout, or one that could not be re-posed).
        n_reposed: Scenes re-posed from a cached one.
    """

    def __init__(self) -> None:
        self._entries: dict[tuple, _Entry] = {}
        self.n_built = 0
        self.n_reposed = 0

    def scene(self, layout: Any, robot: Any = None, timestep: float = 0.002) -> Scene:
        """The scene of ``layout`` (a skill layout) with ``robot`` (see :class:`~sim.scene.scene.Scene`)."""
        key = (type(layout), None if robot is None else repr(robot), float(timestep))
        entry = self._entries.get(key)
        if entry is not None and getattr(layout, "reposable", False):
            try:
                scene = entry.repose(layout)
                self.n_reposed += 1
                return scene
            except _Mismatch:
                pass
        scene = Scene(layout, robot=robot, timestep=timestep)
        self.n_built += 1
        if getattr(layout, "reposable", False):
            self._entries[key] = _Entry(scene)
        return scene
