"""The module paths of earlier releases, kept importable for one release with a ``DeprecationWarning``.

``sim/`` was split into rooms (robot, scene, control, skills, verdict, report, jobs, commands);
code that imports a module by its old name (``from sim.limits import Limits``, ``import
sim.tracker``) still runs: :data:`MOVED` maps each old name to its new one, and a finder on
``sys.meta_path`` (installed by :mod:`sim`) answers an import of an old name with a module
that forwards every attribute to the new one (so classes keep their real ``__module__``) and
warns once. ``sim.robot``, ``sim.scene``, ``sim.report`` and ``sim.verdict`` were modules and are
now rooms of the same names: their old contents are found in their rooms' modules.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings

__all__ = ["MOVED", "install"]

#: Old module name -> its new name.
MOVED = {
    "sim.robots": "sim.robot.adapters", "sim.resources": "sim.robot.assets",
    "sim.scene_cache": "sim.scene.cache", "sim.frames": "sim.scene.frames",
    "sim.ik": "sim.control.ik", "sim.tracker": "sim.control.tracker", "sim.trajectory": "sim.control.trajectory",
    "sim.randomize": "sim.skills.variations",
    "sim.limits": "sim.verdict.limits", "sim.verdict_view": "sim.verdict.checks",
    "sim.html_report": "sim.report.html", "sim.figures": "sim.report.figures", "sim.traces": "sim.report.traces",
    "sim.render": "sim.report.video",
    "sim.pipeline": "sim.jobs.run", "sim.benchmark": "sim.jobs.benchmark", "sim.worker": "sim.jobs.worker",
    "sim.budget": "sim.jobs.budget", "sim.skill_data": "sim.jobs.demonstrations",
    "sim.demonstrator": "sim.jobs.demonstrator",
}


class _Forward(types.ModuleType):
    """A module whose attributes are another module's."""

    def __init__(self, name: str, target: str):
        super().__init__(name, f"Moved to {target} (deprecated name).")
        self.__dict__["_target"] = target

    def __getattr__(self, attr: str):
        return getattr(importlib.import_module(self.__dict__["_target"]), attr)

    def __dir__(self):
        return dir(importlib.import_module(self.__dict__["_target"]))


class _Loader(importlib.abc.Loader):
    def create_module(self, spec):
        return _Forward(spec.name, MOVED[spec.name])

    def exec_module(self, module) -> None:
        target = MOVED[module.__name__]
        warnings.warn(f"{module.__name__} is deprecated; import {target} instead", DeprecationWarning, stacklevel=2)
        importlib.import_module(target)


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, _Loader())


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())
