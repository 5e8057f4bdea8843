"""Is it a Franka arm? Its Denavit-Hartenberg constants measured from a model's joint axes.

A model's joint axes, in any configuration, fix the arm's kinematic constants (Craig, *Introduction
to Robotics*, sec. 3.4): for consecutive axes :math:`z_i, z_{i+1}` the link length
:math:`|a_i|` is the length of their common normal and the twist :math:`|\\alpha_i|` the angle
between them; the link offset :math:`|d_i|` is the distance along :math:`z_i` between the feet of
the common normals with :math:`z_{i-1}` and with :math:`z_{i+1}`. None of them depends on the
joint angles, on where a joint's zero is, or on where along its axis a model places the joint,
so they compare any MJCF of an arm with Franka's table (:data:`sim.robot.franka.DH`) -- a Kitchen
Panda whose wrist joints have another zero is still a Panda; a Sawyer is not.

>>> import numpy as np
>>> axes = np.array([[0, 0, 1.0], [1.0, 0, 0]]); anchors = np.array([[0, 0, 0.0], [0, 0.1, 0.5]])
>>> round(float(common_normal(anchors[0], axes[0], anchors[1], axes[1])[0]), 6)
0.1
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.robot.franka import DH

__all__ = ["common_normal", "dh_constants", "DHConstants", "franka_mismatch", "LENGTH_TOLERANCE",
           "ANGLE_TOLERANCE"]

#: Largest difference (m) of a link length or offset from Franka's for a model to count as a Franka.
LENGTH_TOLERANCE = 0.002
#: Largest difference (rad) of a twist from Franka's (1 degree).
ANGLE_TOLERANCE = np.deg2rad(1.0)


def common_normal(p1: np.ndarray, u1: np.ndarray, p2: np.ndarray, u2: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """The common normal of the lines ``p1 + t u1`` and ``p2 + s u2``: its length and its two feet.

    Parallel lines have no unique normal: the feet are then ``p1`` and its projection on line 2.
    """
    u1, u2 = u1 / np.linalg.norm(u1), u2 / np.linalg.norm(u2)
    w = p1 - p2
    b = float(u1 @ u2)
    denom = 1.0 - b * b
    if denom < 1e-12:
        foot1 = p1
    else:
        t = (b * float(u2 @ w) - float(u1 @ w)) / denom
        foot1 = p1 + t * u1
    foot2 = p2 + float(u2 @ (foot1 - p2)) * u2
    return float(np.linalg.norm(foot1 - foot2)), foot1, foot2


@dataclass(frozen=True)
class DHConstants:
    """An arm's kinematic constants up to sign: link lengths and twists between axes i and i+1
    (6 each, joints 1-7), offsets of the inner axes (5, joints 2-6)."""

    lengths: tuple[float, ...]
    twists: tuple[float, ...]
    offsets: tuple[float, ...]


def dh_constants(anchors: np.ndarray, axes: np.ndarray) -> DHConstants:
    """The constants of a 7-joint chain from its joint anchors and axes, (7, 3) each, in one frame."""
    anchors, axes = np.asarray(anchors, float), np.asarray(axes, float)
    lengths, twists, feet = [], [], []
    for i in range(len(axes) - 1):
        dist, f1, f2 = common_normal(anchors[i], axes[i], anchors[i + 1], axes[i + 1])
        c = abs(float(axes[i] @ axes[i + 1]) / (np.linalg.norm(axes[i]) * np.linalg.norm(axes[i + 1])))
        lengths.append(dist)
        twists.append(float(np.arccos(min(1.0, c))))  # 0 to pi/2: the twist's size, sign and direction aside
        feet.append((f1, f2))
    offsets = []
    for i in range(1, len(axes) - 1):
        u = axes[i] / np.linalg.norm(axes[i])
        offsets.append(abs(float(u @ (feet[i][0] - feet[i - 1][1]))))
    return DHConstants(tuple(lengths), tuple(twists), tuple(offsets))


#: Franka's constants, from its published table.
FRANKA = DHConstants(lengths=tuple(abs(a) for a, _, _ in DH[1:]),
                     twists=tuple(min(abs(al) % np.pi, np.pi - abs(al) % np.pi) for _, _, al in DH[1:]),
                     offsets=tuple(abs(d) for _, d, _ in DH[1:6]))


def franka_mismatch(measured: DHConstants) -> str | None:
    """``None`` when ``measured`` are Franka's constants, else the first that differs, for a person."""
    for what, got, want, tol, unit in (("length", measured.lengths, FRANKA.lengths, LENGTH_TOLERANCE, "m"),
                                       ("twist", measured.twists, FRANKA.twists, ANGLE_TOLERANCE, "rad"),
                                       ("offset", measured.offsets, FRANKA.offsets, LENGTH_TOLERANCE, "m")):
        for i, (g, w) in enumerate(zip(got, want)):
            if abs(g - w) > tol:
                where = f"joints {i + 1} and {i + 2}" if what != "offset" else f"joint {i + 2}"
                shown = (lambda v: f"{v:.4f} m") if unit == "m" else (lambda v: f"{np.rad2deg(v):.1f} deg")
                return f"the link {what} of {where} is {shown(g)}, a Franka's {shown(w)}"
    return None
