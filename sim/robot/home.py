"""The home pose, held as the tracker holds the tool: down, its x axis forward.

The tracker (:mod:`sim.control.tracker`) commands the tool pointing down with its ``x`` axis
along the base's ``x`` (:data:`TOOL_DOWN`), and a posture task pulls the arm's seventh degree of
freedom toward the robot's home pose; its IK also starts every plan from there. A home pose
that points the tool down but turned about its own axis asks the posture task for another
wrist angle than the frame task asks for: the two pull against each other, and the IK settles
the difference in the arm's null space, by turning joints 1 and 3 against each other. Measured
on the 20 pushing scenes of ``mccb run pushing --seed 25`` with a Menagerie-convention Panda
(:mod:`tests.robot_models`): Menagerie's home keyframe ``0 0 0 -1.5708 0 1.5708 -0.7853`` (joint 7
at -45 deg, the hand mounted at -45 deg on the flange) holds the tool 90 deg from ``x`` forward,
and the plans ran joints 1, 3 and 5 up to 1.08x the Panda's speed limit (7 scenes failed
``joint_velocity``), fastest where joint 2 is near 0 and axes 1 and 3 line up; the same home with
joint 7 at +45 deg ran at most 0.51x, as the embedded model's ready pose does (0.54x).

So :func:`hold_the_tool` measures the home pose's **tool yaw** :math:`\\psi`, the angle about the
tool's axis from the tracker's orientation: with :math:`R` the tool frame in the base frame,
:math:`E = R^T\\,\\mathrm{TOOL\\_DOWN}` and :math:`\\psi = \\operatorname{atan2}(E_{10}, E_{00})`.
Past :data:`YAW_TOLERANCE_DEG` the last arm joint, whose axis on a Franka is the tool's, is turned
by :math:`\\pm\\psi` (the sign of its axis along the tool's; within its range, else by
:math:`\\pm\\psi \\mp 2\\pi`), which turns the tool about its axis and leaves the tool centre where it was (on that axis). An
arm whose last axis is not the tool's, or whose range allows no such turn, is refused (one line,
exit 2): give a home pose that holds the tool ``x`` forward.

>>> from sim.robot.model import load_robot
>>> robot = load_robot()
>>> robot.check.home_tool_yaw_deg, robot.check.home_turned_deg
(0.0, 0.0)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np

from sim.exceptions import RobotModelError

__all__ = ["TOOL_DOWN", "TOOL_DOWN_TOLERANCE_DEG", "YAW_TOLERANCE_DEG", "HeldHome", "tool_yaw", "tool_tilt_deg",
           "hold_the_tool"]

#: Tool pointing down: the tool frame's rotation in the base frame the tracker commands (x forward, z down).
TOOL_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
#: Largest angle (deg) between the tool's axis in the home pose and straight down (:func:`sim.robot.model.check_robot`).
TOOL_DOWN_TOLERANCE_DEG = 10.0
#: Largest tool yaw (deg) of a home pose left as it is.
YAW_TOLERANCE_DEG = 10.0
#: Smallest |cos| between the last arm joint's axis and the tool's for turning it to be a turn of the tool.
_ALIGNED = np.cos(np.deg2rad(YAW_TOLERANCE_DEG))


@dataclass(frozen=True)
class HeldHome:
    """The home pose the tracker gets, the given one's tool yaw (deg) and how far its last joint was turned (deg)."""

    home: tuple[float, ...]
    given_yaw_deg: float
    turned_deg: float


def tool_yaw(rotation: np.ndarray) -> float:
    """The tool yaw (rad) of the tool frame ``rotation`` (3, 3) in the base frame (see the module doc)."""
    error = np.asarray(rotation, float).reshape(3, 3).T @ TOOL_DOWN
    return float(np.arctan2(error[1, 0], error[0, 0]))


def tool_tilt_deg(rotation: np.ndarray) -> float:
    """The angle (deg) between the tool's axis (the ``z`` column of ``rotation``, base frame) and straight down."""
    axis = np.asarray(rotation, float).reshape(3, 3)[:, 2]
    return float(np.degrees(np.arccos(np.clip(-axis[2], -1.0, 1.0))))


def _tool_rotation(model: mujoco.MjModel, data: mujoco.MjData, qadr: np.ndarray, q: np.ndarray,
                   site: int) -> np.ndarray:
    data.qpos[:] = model.qpos0
    data.qpos[qadr] = q
    mujoco.mj_kinematics(model, data)
    return data.site_xmat[site].reshape(3, 3).copy()


def hold_the_tool(model: mujoco.MjModel, arm_joints: Sequence[str], tcp_site: str, home: Sequence[float],
                  where: str) -> HeldHome:
    """``home`` with its last arm joint turned so the tool's ``x`` axis points forward (see the module doc).

    Args:
        model: the prepared robot alone (its tool-centre site included).
        arm_joints, tcp_site: the arm joints' and the tool-centre site's names in ``model``.
        home: the home pose (7,).
        where: how a message names the robot.

    A home pose whose tool does not point down is returned as it is (:func:`sim.robot.model.check_robot`
    refuses it).

    Raises:
        RobotModelError: the tool is turned past :data:`YAW_TOLERANCE_DEG` and the last joint cannot
            turn it back (its axis is not the tool's, or its range does not allow it).
    """
    data = mujoco.MjData(model)
    qadr = np.array([model.jnt_qposadr[model.joint(j).id] for j in arm_joints])
    site = model.site(tcp_site).id
    q = np.asarray(home, float).copy()
    rot = _tool_rotation(model, data, qadr, q, site)
    yaw = tool_yaw(rot)
    if abs(np.degrees(yaw)) <= YAW_TOLERANCE_DEG or tool_tilt_deg(rot) > TOOL_DOWN_TOLERANCE_DEG:
        # (a tool that does not point down has no yaw to speak of: check_robot refuses it)
        return HeldHome(tuple(float(v) for v in q), round(float(np.degrees(yaw)), 3) + 0.0, 0.0)
    last = model.joint(arm_joints[-1]).id
    along = float(data.xaxis[last] @ rot[:, 2])
    said = (f"{where}: in its home pose the tool is turned {np.degrees(yaw):.1f} deg about its axis from how the "
            "tracker holds it (x forward)")
    if abs(along) < _ALIGNED:
        raise RobotModelError(f"{said}, and the last arm joint's axis is not the tool's: give a home pose that "
                              "holds the tool x forward (\"home\" in the adapter, 7 joint angles)")
    lo, hi = model.jnt_range[last] if model.jnt_limited[last] else (-np.inf, np.inf)
    turn = np.sign(along) * yaw
    for candidate in (turn, turn - 2 * np.pi * np.sign(turn)):
        if lo <= q[-1] + candidate <= hi:
            turned = q.copy()
            turned[-1] += candidate
            new_rot = _tool_rotation(model, data, qadr, turned, site)
            if abs(np.degrees(tool_yaw(new_rot))) <= YAW_TOLERANCE_DEG:
                return HeldHome(tuple(float(v) for v in turned), round(float(np.degrees(yaw)), 3),
                                round(float(np.degrees(candidate)), 3))
    raise RobotModelError(f"{said}, and its last joint cannot turn it back within its range: give a home pose that "
                          "holds the tool x forward (\"home\" in the adapter, 7 joint angles)")
