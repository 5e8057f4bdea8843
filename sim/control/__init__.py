"""Moving the arm along a tool path: timing it, differential IK, servos and physics stepping.

==============================  ==========================================================
module                          what it holds
==============================  ==========================================================
:mod:`~sim.control.trajectory`  :class:`TimedTrajectory`: nodes spread over a duration, a
                                cubic spline at rest at both ends
:mod:`~sim.control.ik`          :class:`IKStep`: one mink differential-IK step, solved by DAQP
:mod:`~sim.control.contacts`    :class:`ContactWatch`: time in contact and peak force per tick
:mod:`~sim.control.tracker`     :class:`Tracker`: the joint reference, servo targets and the
                                physics rollout (:class:`Rollout`), open or closed loop
:mod:`~sim.control.online`      :class:`SwitchedPath`: a new plan joined C2 mid-rollout;
                                :class:`ReplanningController`: re-plans when what is seen changes
:mod:`~sim.control.rate`        :class:`ControlRate`: the control rate as a variation
==============================  ==========================================================
"""

from __future__ import annotations

from sim.control.trajectory import TimedTrajectory, default_duration, validate_trajectory
from sim.control.tracker import JointPlan, Rollout, Tracker, TrackerConfig

__all__ = ["TimedTrajectory", "default_duration", "validate_trajectory", "Tracker", "TrackerConfig", "Rollout",
           "JointPlan"]
