"""The Panda robot model: loading an MJCF and naming the parts mccb drives.

The embedded model (``assets/panda.xml``, the default) is built from Franka's
published kinematics with primitive geometry. A user may instead point at MuJoCo
Menagerie's ``franka_emika_panda/panda.xml`` (or any Panda MJCF with the same names):

* joints ``joint1`` .. ``joint7`` (arm) — required;
* one position-servo actuator per arm joint (``<position>`` or ``<general>`` with an
  affine bias, as in Menagerie) — required;
* a body ``hand`` — required; its geoms and those of its sub-tree (fingers) are the
  "hand" for collision avoidance and contact checks;
* a site ``tcp`` at the fingertip centre — optional: when missing it is added to
  ``hand`` at ``(0, 0, 0.1034)`` (Franka's flange-to-TCP offset, hand frame);
* any other actuator (Menagerie's finger tendon ``actuator8``) is held at the low end of
  its control range, which closes the gripper.

Loading adds ``gravcomp="1"`` to every moving body of the arm (Menagerie's model has
none), drops the file's ``<option>`` (the scene sets timestep and integrator), and removes
the model's keyframes (the scene adds props, so their ``qpos`` would
no longer fit); the ``home`` keyframe, if present, becomes :attr:`RobotSpec.home`.

Example::

    >>> robot = load_robot()
    >>> robot.spec.tcp_site
    'tcp'
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from dm_control import mjcf

from sim.exceptions import RobotModelError
from sim.resources import asset_path

ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
#: Franka's joint velocity limits (rad/s).
VELOCITY_LIMITS = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
#: Franka's "ready" pose (rad), tool pointing down in front of the base.
READY_POSE = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)
#: Flange-to-TCP offset (m) along the hand's z axis.
TCP_OFFSET = 0.1034


@dataclass(frozen=True)
class RobotSpec:
    """Names (un-prefixed, as in the robot MJCF) of the parts mccb uses."""

    arm_joints: tuple[str, ...] = ARM_JOINTS
    arm_actuators: tuple[str, ...] = tuple(f"actuator{i}" for i in range(1, 8))
    hold_actuators: tuple[str, ...] = ("finger_actuator1", "finger_actuator2")
    hand_body: str = "hand"
    base_body: str = "link0"
    tcp_site: str = "tcp"
    home: tuple[float, ...] = READY_POSE
    velocity_limits: tuple[float, ...] = VELOCITY_LIMITS


@dataclass
class Robot:
    """A robot MJCF (a :mod:`dm_control.mjcf` root, ready to attach) and its :class:`RobotSpec`."""

    mjcf_model: mjcf.RootElement
    spec: RobotSpec
    source: Path


def _actuated_joint(act) -> str | None:
    joint = getattr(act, "joint", None)
    if joint is None:
        return None
    return joint if isinstance(joint, str) else joint.name


def load_robot(xml_path: str | Path | None = None) -> Robot:
    """Load the embedded Panda (``xml_path=None``) or a user's Panda MJCF.

    Raises:
        RobotModelError: the file is missing, does not parse, or lacks the required names.
    """
    path = asset_path("panda.xml") if xml_path is None else Path(xml_path)
    if not path.is_file():
        raise RobotModelError(f"robot MJCF {str(path)!r} does not exist")
    try:
        root = mjcf.from_path(str(path))
    except Exception as exc:  # dm_control raises many types for a bad file
        raise RobotModelError(f"cannot parse robot MJCF {str(path)!r}: {exc}") from None
    root.model = "panda"

    missing = [j for j in ARM_JOINTS if root.find("joint", j) is None]
    if missing:
        raise RobotModelError(
            f"robot MJCF {str(path)!r} lacks the Panda arm joints {missing} (expected joint1..joint7)"
        )
    hand = root.find("body", "hand")
    if hand is None:
        raise RobotModelError(f"robot MJCF {str(path)!r} has no body named 'hand'")

    arm_actuators: list[str] = []
    hold: list[str] = []
    by_joint: dict[str, str] = {}
    for act in root.actuator.all_children():
        joint = _actuated_joint(act)
        if joint in ARM_JOINTS and act.name:
            by_joint[joint] = act.name
        elif act.name:
            hold.append(act.name)
    for joint in ARM_JOINTS:
        if joint not in by_joint:
            raise RobotModelError(
                f"robot MJCF {str(path)!r} has no named position actuator on {joint}"
            )
        arm_actuators.append(by_joint[joint])

    if root.find("site", "tcp") is None:
        hand.add("site", name="tcp", pos=[0.0, 0.0, TCP_OFFSET], size=[0.006], group=4)

    # The scene owns the physics options (timestep, integrator); a robot file's <option>
    # (Menagerie's says integrator="implicit") would conflict when attached.
    for attr in list(root.option.get_attributes()):
        setattr(root.option, attr, None)
    for child in list(root.option.all_children()):
        child.remove()

    base = root.find("body", "link0")
    for body in root.worldbody.find_all("body"):
        if body is not base:  # everything the arm carries, joints or not
            body.gravcomp = 1.0

    home = READY_POSE
    keyframe = getattr(root, "keyframe", None)
    if keyframe is not None:
        for key in list(keyframe.all_children()):
            if key.name == "home" and key.qpos is not None and len(key.qpos) >= 7:
                home = tuple(float(q) for q in key.qpos[:7])
            key.remove()

    spec = RobotSpec(arm_actuators=tuple(arm_actuators), hold_actuators=tuple(hold), home=home)
    return Robot(mjcf_model=root, spec=spec, source=path)
