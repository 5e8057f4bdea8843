"""The robot skills: one class a skill, registered in :mod:`sim.skills.registry`.

=========  ===========================  ==============================================
skill      class                        task frame in the Panda base frame
=========  ===========================  ==============================================
picking    :class:`PickingLayout`       the base frame itself
pressing   :class:`PressingLayout`      see :mod:`sim.skills.pressing`
pushing    :class:`PushingLayout`       see :mod:`sim.skills.pushing`
=========  ===========================  ==============================================

Everything a skill knows is on its class (:class:`~sim.skills.base.SkillLayout` lists
the members); its props are :class:`~sim.skills.props.Prop` objects that own their MJCF.
A new skill is one file ``sim/skills/NAME.py`` and one
:func:`sim.skills.registry.register` call (the built-in skills' call is below);
:func:`registry.names`, :func:`registry.descriptions` and
:func:`registry.default_via_nodes` give a command line its choices and help.

Example (a scene from explicit prop positions, and what a reproduction must hit)::

    >>> from sim.skills import PickingLayout
    >>> layout = PickingLayout(start=(0.45, -0.2, 0.35),
    ...                        magnets=((0.70, -0.05, 0.16), (0.60, 0.08, 0.08)),
    ...                        place=(0.60, 0.22, 0.17))
    >>> layout.targets()["via"].shape
    (2, 3)
"""

from __future__ import annotations

from sim.skills import registry
from sim.skills.base import N_NODES, SkillLayout, TaskMonitor, check_via_nodes
from sim.skills.picking import PickingLayout
from sim.skills.pressing import PressingLayout
from sim.skills.pushing import PushingLayout
from sim.skills.props import Prop
from sim.skills.registry import SKILLS
from sim.skills.variations import DEFAULT_PLACEMENT, Placement, random_layouts, scene_layout

#: Alias: a skill's layout *is* its scene description.
SceneLayout = SkillLayout

# The one place the built-in skills are registered.
for _skill in (PickingLayout, PressingLayout, PushingLayout):
    registry.register(_skill)
del _skill

#: The class of a skill by name (:func:`sim.skills.registry.get`).
layout_class = registry.get

__all__ = ["SKILLS", "N_NODES", "SceneLayout", "PickingLayout", "PressingLayout", "PushingLayout", "Prop",
           "SkillLayout", "TaskMonitor", "check_via_nodes", "layout_class", "registry", "Placement",
           "DEFAULT_PLACEMENT", "random_layouts", "scene_layout"]
