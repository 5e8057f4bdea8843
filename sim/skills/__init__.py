"""The paper's robot skills: task frames, scene layouts and task predicates.

=========  ===========================  ==============================================
skill      layout                       task frame in the Panda base frame
=========  ===========================  ==============================================
picking    :class:`PickingLayout`       the base frame itself
pressing   :class:`PressingLayout`      see :mod:`sim.skills.pressing`
pushing    :class:`PushingLayout`       see :mod:`sim.skills.pushing`
=========  ===========================  ==============================================

Example (a scene from explicit prop positions, and what a reproduction must hit)::

    >>> from sim.skills import PickingLayout
    >>> layout = PickingLayout(start=(0.45, -0.2, 0.35),
    ...                        magnets=((0.70, -0.05, 0.16), (0.60, 0.08, 0.08)),
    ...                        place=(0.60, 0.22, 0.17))
    >>> layout.targets()["via"].shape
    (2, 3)
"""

from __future__ import annotations

from sim.exceptions import UnknownSkillError
from sim.skills.base import SkillLayout, TaskMonitor, check_via_nodes
from sim.skills.picking import PickingLayout
from sim.skills.pressing import PressingLayout
from sim.skills.pushing import PushingLayout

#: Alias: a skill's layout *is* its scene description.
SceneLayout = SkillLayout

#: Skill name -> layout class.
SKILLS: dict[str, type[SkillLayout]] = {
    "picking": PickingLayout,
    "pressing": PressingLayout,
    "pushing": PushingLayout,
}


def layout_class(skill: str) -> type[SkillLayout]:
    """The layout class of ``skill``, or :class:`UnknownSkillError` listing the skills."""
    try:
        return SKILLS[skill]
    except (KeyError, TypeError):
        raise UnknownSkillError(f"unknown skill {skill!r}; choose from {', '.join(SKILLS)}") from None


__all__ = ["SKILLS", "SceneLayout", "PickingLayout", "PressingLayout", "PushingLayout", "SkillLayout", "TaskMonitor",
           "check_via_nodes", "layout_class"]
