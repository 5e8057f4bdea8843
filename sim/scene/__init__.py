"""The MuJoCo world: the arena (table, lights, cameras), the robot in it, and a skill's props.

========================  ==============================================================
module                    what it holds
========================  ==============================================================
:mod:`~sim.scene.frames`  :class:`TaskFrame`: where a skill's coordinates sit in the base frame
:mod:`~sim.scene.arena`   the table, floor, lights and named cameras (:data:`CAMERAS`)
:mod:`~sim.scene.scene`   :class:`Scene`: arena, robot and props compiled, ready to step
:mod:`~sim.scene.cache`   :class:`SceneCache`: one compiled scene re-posed for new layouts
:mod:`~sim.scene.physics` :class:`PhysicsScales`: friction, prop masses, servo gains scaled for a rollout
:mod:`~sim.scene.live`    :func:`move_props`: a compiled scene's props moved while it runs
========================  ==============================================================
"""

from __future__ import annotations

from sim.scene.arena import CAMERAS, CameraPose, parse_camera
from sim.scene.cache import SceneCache
from sim.scene.frames import TaskFrame
from sim.scene.scene import Scene

__all__ = ["CAMERAS", "CameraPose", "parse_camera", "Scene", "SceneCache", "TaskFrame"]
