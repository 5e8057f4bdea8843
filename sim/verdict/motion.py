"""The commanded joint motion against what libfranka requires of it: acceleration, jerk, rest.

A joint motion fed to libfranka must keep the commanded acceleration and jerk within the arm's
limits, and start and end at rest, or the motion is aborted (frankaemika/docs,
``source/control_parameters.rst``, "Joint trajectory requirements"; the Panda's and the FR3's
limits are :data:`sim.robot.franka.PANDA` and :data:`~sim.robot.franka.FR3`). The commanded
reference here is the tracker's joint plan: velocities :math:`v_k` at the control ticks
:math:`t_k = k \\Delta t` (:class:`sim.control.tracker.JointPlan`), the arm at rest before the first
tick and after the last (:math:`v_{-1} = v_n = 0`, the plan holds its last node for the settle
time). Its acceleration and jerk are the backward differences

.. math::

    a_k = \\frac{v_k - v_{k-1}}{\\Delta t}, \\quad k = 0 \\dots n, \\qquad
    j_k = \\frac{a_k - a_{k-1}}{\\Delta t}, \\quad k = 0 \\dots n + 1 \\quad (a_{-1} = a_{n+1} = 0),

so leaving rest and coming back to it count like every other tick. Each figure is the largest
over ticks and joints of :math:`|a_k| / \\ddot q_{max}` and :math:`|j_k| / \\dddot q_{max}` (1 = at the
limit). *At rest* is the plan's last velocity and acceleration as fractions of the limits
(:math:`|v_{n-1}| / \\dot q_{max}`, :math:`|a_{n-1}| / \\ddot q_{max}`): a plan still moving when it
ends stops abruptly.

The figures are of the 100 Hz plan; libfranka runs at 1 kHz, so a robot driver interpolating
between ticks sees smaller jerks than the 100 Hz differences, and the jerk figure is an upper bound.

>>> import numpy as np
>>> v = np.zeros((5, 7)); v[1:3, 0] = 0.1          # 0.1 rad/s on joint 1 for two ticks, then rest
>>> fig = commanded_motion(v, 0.01, acceleration=[10.0] * 7, jerk=[5000.0] * 7, velocity=[2.0] * 7)
>>> fig["max_joint_acceleration_ratio"], fig["max_joint_jerk_ratio"], fig["rest_ratio"]
(1.0, 0.2, 0.0)
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

__all__ = ["commanded_motion"]


def commanded_motion(qd: np.ndarray, dt: float, acceleration: Sequence[float], jerk: Sequence[float],
                     velocity: Sequence[float]) -> dict[str, Any]:
    """The commanded motion's figures (see the module doc) from the plan's joint velocities ``qd`` (n, 7)."""
    qd = np.asarray(qd, float)
    if len(qd) == 0 or not np.all(np.isfinite(qd)):
        return {"max_joint_acceleration_ratio": None, "max_joint_jerk_ratio": None, "rest_ratio": None,
                "max_joint_acceleration_rad_s2": None, "max_joint_jerk_rad_s3": None}
    rest = np.zeros((1, qd.shape[1]))
    v = np.concatenate([rest, qd, rest])                  # v_{-1}, v_0 .. v_{n-1}, v_n
    a = np.diff(v, axis=0) / dt                           # a_0 .. a_n
    j = np.diff(np.concatenate([rest, a, rest]), axis=0) / dt
    a_lim, j_lim, v_lim = (np.asarray(x, float)[None, :] for x in (acceleration, jerk, velocity))
    a_ratio, j_ratio = np.abs(a) / a_lim, np.abs(j) / j_lim
    end = max(float(np.max(np.abs(qd[-1]) / v_lim[0])), float(np.max(np.abs(a[-2]) / a_lim[0])))
    return {
        "max_joint_acceleration_ratio": round(float(a_ratio.max()), 6),
        "max_joint_jerk_ratio": round(float(j_ratio.max()), 6),
        "rest_ratio": round(end, 6),
        "max_joint_acceleration_rad_s2": [round(float(x), 4) for x in np.abs(a).max(axis=0)],
        "max_joint_jerk_rad_s3": [round(float(x), 2) for x in np.abs(j).max(axis=0)],
    }
