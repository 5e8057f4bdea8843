"""Franka's published numbers for the Panda: joint limits, the ready pose, the hand's mounting.

The constants every adapter starts from (:mod:`sim.robot.adapters`) and the tracker's and
verdict's defaults. Sources: the Panda datasheet and ``franka_ros`` (the hand's mounting and
tool-centre offset).

>>> len(VELOCITY_LIMITS), TCP_OFFSET
(7, 0.1034)
"""

from __future__ import annotations

import numpy as np

__all__ = ["VELOCITY_LIMITS", "READY_POSE", "TCP_OFFSET", "HAND_MOUNT_QUAT", "SERVO_KP", "SERVO_KV",
           "TORQUE_LIMITS", "ARM_JOINTS"]

#: The arm joints' names in Franka's own models (and Menagerie's).
ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
#: Franka's joint velocity limits (rad/s), from the Panda datasheet.
VELOCITY_LIMITS = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
#: Franka's "ready" pose (rad), tool pointing down in front of the base.
READY_POSE = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)
#: Flange-to-TCP offset (m) along the hand's z axis (Franka Hand datasheet).
TCP_OFFSET = 0.1034
#: The hand sits on the flange turned -45 deg about z (franka_ros' ``panda_hand_joint``).
HAND_MOUNT_QUAT = (0.9238795325112867, 0.0, 0.0, -0.3826834323650898)
#: Servo gains (N m/rad, N m s/rad) added where a model has no arm actuators: the
#: embedded model's, which track the planner's references within a few millimetres.
SERVO_KP = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)
SERVO_KV = (450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 200.0)
#: Franka's joint torque limits (N m), the force range of added servos.
TORQUE_LIMITS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
