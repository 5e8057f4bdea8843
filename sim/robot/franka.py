"""Franka's published numbers: the Panda's and the FR3's joint limits, their kinematics, the hand's mounting.

Every adapter (:mod:`sim.robot.adapters`) says which of Franka's arms its model is
(:data:`ARMS`: ``"panda"`` or ``"fr3"``), and the verdict's joint checks read that arm's
:class:`JointLimits` -- never the Panda's applied to another arm. An adapter of an arm that is
no Franka gives its own limits.

Sources:

* **Joint limits of a commanded motion** -- frankaemika/docs, ``source/control_parameters.rst``
  ("Control parameters specifications"): a joint motion fed to libfranka must meet the
  *necessary conditions* :math:`q_{min} < q_d < q_{max}`, :math:`|\\dot q_d| < \\dot q_{max}`,
  :math:`|\\ddot q_d| < \\ddot q_{max}`, :math:`|\\dddot q_d| < \\dddot q_{max}` or the motion is
  aborted, and should start (:math:`q = q_d`, :math:`\\dot q = 0`, :math:`\\ddot q = 0`) and end
  (:math:`\\dot q = 0`, :math:`\\ddot q = 0`) at rest. Its constants are one table for the Panda
  (``control-parameters-joint.csv``) and one for the FR3 (``control-parameters-joint-fr3.csv``),
  copied below. The Panda's velocity limits here are the datasheet's (2.175 and 2.61 rad/s),
  stricter than the table's 2.3925 and 2.871, as the verdict always used.
* **Kinematics** -- the same page's Denavit-Hartenberg table (Craig's convention), the same for
  both arms: :data:`DH`.
* **The hand** -- ``franka_ros``: mounted on the flange turned -45 deg about ``z``
  (``panda_hand_joint``), its nominal tool centre 0.1034 m from the flange (:data:`TCP_OFFSET`;
  the tool centre mccb uses is found at the fingertips, :mod:`sim.robot.fingers`).

>>> PANDA.acceleration[1], FR3.jerk[0], FR3.velocity[4]
(8.25, 5000.0, 5.26)
>>> len(VELOCITY_LIMITS), TCP_OFFSET
(7, 0.1034)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["JointLimits", "PANDA", "FR3", "ARMS", "DH", "FLANGE_D", "VELOCITY_LIMITS", "READY_POSE",
           "TCP_OFFSET", "HAND_MOUNT_QUAT", "SERVO_KP", "SERVO_KV", "TORQUE_LIMITS", "ARM_JOINTS", "FR3_JOINTS"]

#: The arm joints' names in Franka's own models (and Menagerie's Panda).
ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
#: The arm joints' names in Menagerie's ``franka_fr3/fr3.xml``.
FR3_JOINTS = tuple(f"fr3_joint{i}" for i in range(1, 8))


@dataclass(frozen=True)
class JointLimits:
    """One arm's limits of a commanded joint motion, joint 1 to 7 (rad, rad/s, rad/s^2, rad/s^3, N m).

    Attributes:
        name: the arm (``"panda"``, ``"fr3"``, or an adapter's own).
        q_min, q_max: joint position range.
        velocity, acceleration, jerk: the largest commanded speed, acceleration and jerk.
        torque: the joint torque limits (the force range of servos mccb adds).
        source: where the numbers come from, for a report.
    """

    name: str
    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    velocity: tuple[float, ...]
    acceleration: tuple[float, ...]
    jerk: tuple[float, ...]
    torque: tuple[float, ...]
    source: str

    def as_arrays(self) -> dict[str, np.ndarray]:
        """The limits as float arrays (7,), by field name."""
        return {k: np.asarray(getattr(self, k), float) for k in ("q_min", "q_max", "velocity", "acceleration",
                                                                 "jerk", "torque")}


_DOCS = "frankaemika/docs source/control_parameters.rst"

#: The Panda (Franka Emika Robot): ``control-parameters-joint.csv``; the position range is the
#: table's soft range (``q_{min soft}``, ``q_{max soft}``), the one the embedded model's joints have,
#: and the velocities the datasheet's.
PANDA = JointLimits(
    name="panda",
    q_min=(-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973),
    q_max=(2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973),
    velocity=(2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61),
    acceleration=(16.5, 8.25, 13.75, 13.75, 16.5, 22.0, 22.0),
    jerk=(50000.0,) * 7,
    torque=(87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),
    source=f"{_DOCS} (control-parameters-joint.csv; velocities from the Panda datasheet)",
)
#: The FR3 (Franka Research 3): ``control-parameters-joint-fr3.csv``.
FR3 = JointLimits(
    name="fr3",
    q_min=(-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159),
    q_max=(2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159),
    velocity=(2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26),
    acceleration=(10.0,) * 7,
    jerk=(5000.0,) * 7,
    torque=(87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),
    source=f"{_DOCS} (control-parameters-joint-fr3.csv)",
)
#: Franka's arms by the name an adapter gives (``RobotAdapter.arm``).
ARMS: dict[str, JointLimits] = {"panda": PANDA, "fr3": FR3}

#: Franka's Denavit-Hartenberg table (Craig's convention), joints 1-7: ``(a, d, alpha)`` (m, m, rad),
#: ``T_i = RotX(alpha_i) TransX(a_i) RotZ(q_i) TransZ(d_i)``; the same for the Panda and the FR3.
DH = ((0.0, 0.333, 0.0), (0.0, 0.0, -np.pi / 2), (0.0, 0.316, np.pi / 2), (0.0825, 0.0, np.pi / 2),
      (-0.0825, 0.384, -np.pi / 2), (0.0, 0.0, np.pi / 2), (0.088, 0.0, np.pi / 2))
#: The flange's distance from joint 7's frame along its axis (m).
FLANGE_D = 0.107

#: Franka's joint velocity limits (rad/s), from the Panda datasheet (:data:`PANDA` ``.velocity``).
VELOCITY_LIMITS = PANDA.velocity
#: Franka's "ready" pose (rad), tool pointing down in front of the base.
READY_POSE = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)
#: Flange-to-TCP offset (m) along the hand's z axis (Franka Hand datasheet): the nominal one.
TCP_OFFSET = 0.1034
#: The hand sits on the flange turned -45 deg about z (franka_ros' ``panda_hand_joint``).
HAND_MOUNT_QUAT = (0.9238795325112867, 0.0, 0.0, -0.3826834323650898)
#: Servo gains (N m/rad, N m s/rad) added where a model has no arm actuators: the
#: embedded model's, which track the planner's references within a few millimetres.
SERVO_KP = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)
SERVO_KV = (450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 200.0)
#: Franka's joint torque limits (N m), the force range of added servos.
TORQUE_LIMITS = PANDA.torque
