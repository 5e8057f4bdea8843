"""The arm: finding a Panda model, preparing it for a scene, and Franka's numbers for it.

========================  ==============================================================
module                    what it holds
========================  ==============================================================
:mod:`~sim.robot.franka`    Franka's published limits, ready pose and hand mounting
:mod:`~sim.robot.adapters`  :class:`RobotAdapter`: how to find the parts mccb drives in one
                          family of Panda MJCFs; the built-in ones; :func:`resolve_robot`
:mod:`~sim.robot.model`     :func:`load_robot`: an MJCF prepared for a scene (servos, tool
                          site, contact bits), and :class:`RobotSpec`, the names it found
:mod:`~sim.robot.assets`    the MJCF files shipped in the package
:mod:`~sim.robot.fingerprint`  :func:`fingerprint`: a robot's adapter and a SHA-256 of its
                          model files (MJCF, hand, meshes, textures), for provenance
========================  ==============================================================

>>> from sim.robot import load_robot
>>> load_robot("embedded").spec.tcp_site
'tcp'
"""

from __future__ import annotations

from sim.robot.adapters import ADAPTERS, RobotAdapter, resolve_robot
from sim.robot.assets import asset_path, robot_label
from sim.robot.model import Robot, RobotSpec, load_robot

__all__ = ["ADAPTERS", "RobotAdapter", "resolve_robot", "Robot", "RobotSpec", "load_robot", "asset_path",
           "robot_label"]
