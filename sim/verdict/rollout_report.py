"""The validation report of a tracked rollout (a JSON-ready dict).

Schema ``mccb.sim.report/2`` (lengths in metres, angles in radians, times in seconds;
points in the **skill frame** unless the key says ``_base``):

=============================  ==========================================================
key                            meaning
=============================  ==========================================================
``schema``                     ``"mccb.sim.report/2"`` (``/1`` had no ``checks``, and its
                               ``success`` was the task predicate and stability alone)
``skill``                      ``"picking"``, ``"pressing"`` or ``"pushing"``
``success``                    every check in ``checks`` passed
``checks``                     list of ``{name, value, limit, passed}``, see
                               :mod:`sim.verdict.checks` (names) and :mod:`sim.verdict.limits` (limits)
``limits``                     the :class:`~sim.verdict.limits.Limits` used, as a dict
``task_success``               the skill's task predicate held (see ``task``)
``task``                       the predicate's own figures (per skill: magnets captured
                               and lifted; pegs' pressed fractions; lid's gap to closed)
``via_points``                 list of ``{node, target, min_distance_m, hit, time_s,
                               window_s}``: closest approach of the tool to ``target``
                               within ``window_s`` around the node's time; ``hit`` when
                               ``min_distance_m <= via_tolerance_m``
``via_tolerance_m``            hit tolerance (default 0.01)
``all_via_points_hit``         every via point hit
``goal_error_m``               distance from the tool's final position to the goal
``start_error_m``              distance from the tool's initial position to the start
``tracking_rmse_m``            RMS over control ticks of achieved minus commanded tool
                               position (same instant)
``max_tracking_error_m``       largest such error
``max_joint_limit_violation``  largest excursion of an arm joint beyond its limits (rad)
``max_joint_velocity_ratio``   largest arm joint speed over Franka's velocity limit
``prop_end_stops``             prop joint name -> largest excursion past its end stop (m)
``unreachable_nodes``          nodes the arm's kinematics cannot reach (the IK reference
                               misses them by more than ``reach_tolerance_m``)
``contacts``                   ``{hand_table, arm_table, hand_props, arm_props}`` each
                               ``{in_contact_s, first_contact_time_s, max_normal_force_n}``
``physics_warnings``           MuJoCo warning name -> count (empty when clean)
``unstable``                   the simulation diverged (NaN state or bad acceleration)
``duration_s``                 duration of the commanded trajectory
``n_nodes``, ``control_dt_s``  trajectory nodes; control period
``layout``                     the scene's layout (skill frame, prop positions)
``robot_model``                path of the robot MJCF used
``robot``                      name of the robot adapter used (:mod:`sim.robot.adapters`)
``robot_check``                the robot as loaded: ``adapter``, ``arm`` (whose limits:
                               ``panda``, ``fr3`` or the adapter's), ``limits_source``,
                               ``tcp_site``, ``tcp_from_flange_m`` (the tool centre's
                               distance from the flange), ``tcp_placed`` (at the fingertip
                               pads, the model's site, the adapter's offset), and the home
                               pose's ``home_self_penetration_m``, ``home_tool_angle_deg``,
                               ``tcp_between_fingers`` (:func:`sim.robot.model.check_robot`)
``commanded_motion``           the joint plan against libfranka's requirements
                               (:mod:`sim.verdict.motion`): ``max_joint_acceleration_ratio``,
                               ``max_joint_jerk_ratio``, ``rest_ratio`` (over the robot's
                               limits), ``max_joint_acceleration_rad_s2`` and
                               ``max_joint_jerk_rad_s3`` per joint
``self_collision``             ``{max_penetration_m, pair, time_s}``: the deepest overlap of
                               two robot geoms over the rollout, the bodies and when
                               (``pair`` ``null`` below the tolerance)
``video``                      path of the rendered video, or ``null``
``video_frames``               frames in the video (one per ``1/fps`` s simulated), or
                               ``null``
=============================  ==========================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from sim.control.tracker import Rollout, TrackerConfig
from sim.control.trajectory import TimedTrajectory
from sim.robot.model import Robot
from sim.skills.base import SkillLayout
from sim.verdict.checks import evaluate
from sim.verdict.limits import DEFAULT_LIMITS, Limits
from sim.verdict.motion import commanded_motion

__all__ = ["build_report", "ViaTargets", "via_window", "via_point_checks", "unreachable_nodes", "SCHEMA",
           "REQUIRED_KEYS", "VIA_WINDOW_MIN_S", "VIA_WINDOW_NODES"]

SCHEMA = "mccb.sim.report/2"
#: Half-width of a via point's time window: at least this many seconds ...
VIA_WINDOW_MIN_S = 0.25
#: ... and at least this many node spacings.
VIA_WINDOW_NODES = 2.0
#: Keys every report has.
REQUIRED_KEYS = (
    "schema", "skill", "success", "task", "via_points", "via_tolerance_m", "all_via_points_hit",
    "goal_error_m", "start_error_m", "tracking_rmse_m", "max_tracking_error_m",
    "max_joint_limit_violation", "unreachable_nodes", "contacts", "physics_warnings", "unstable",
    "duration_s", "n_nodes", "control_dt_s", "layout", "robot_model", "video", "video_frames",
    "checks", "limits", "task_success", "max_joint_velocity_ratio", "prop_end_stops", "robot",
)


def via_window(trajectory: TimedTrajectory, node: int) -> tuple[float, float]:
    """The time window (s) in which a via point at ``node`` may be hit."""
    spacing = trajectory.duration / (trajectory.n_nodes - 1)
    half = max(VIA_WINDOW_MIN_S, VIA_WINDOW_NODES * spacing)
    t = trajectory.node_time(node)
    return max(0.0, t - half), min(trajectory.duration, t + half)


def via_point_checks(rollout: Rollout, trajectory: TimedTrajectory, layout: SkillLayout,
                     nodes: Sequence[int], targets: np.ndarray, tolerance: float) -> list[dict[str, Any]]:
    """Closest approach of the achieved tool path to each via target in its window."""
    out = []
    targets_base = layout.frame.to_base(np.asarray(targets, float).reshape(-1, 3))
    for node, target, target_b in zip(nodes, np.asarray(targets).reshape(-1, 3), targets_base):
        lo, hi = via_window(trajectory, node)
        window = (rollout.times >= lo - 1e-9) & (rollout.times <= hi + 1e-9)
        dist = np.linalg.norm(rollout.achieved[window] - target_b, axis=1)
        finite = np.isfinite(dist)
        if finite.any():
            k = int(np.nanargmin(np.where(finite, dist, np.inf)))
            dmin, tmin = float(dist[k]), float(rollout.times[window][k])
        else:
            dmin, tmin = float("inf"), None
        out.append({"node": int(node), "target": [round(float(v), 6) for v in target],
                    "min_distance_m": round(dmin, 6) if np.isfinite(dmin) else None,
                    "hit": bool(np.isfinite(dmin) and dmin <= tolerance),
                    "time_s": None if tmin is None else round(tmin, 4), "window_s": [round(lo, 4), round(hi, 4)]})
    return out


def unreachable_nodes(rollout: Rollout, trajectory: TimedTrajectory, tolerance: float) -> list[int]:
    """Nodes whose commanded position the IK reference misses by more than ``tolerance``."""
    out = []
    for n in range(trajectory.n_nodes):
        k = int(np.argmin(np.abs(rollout.times - trajectory.node_time(n))))
        if np.linalg.norm(rollout.reference_tcp[k] - rollout.planned[k]) > tolerance:
            out.append(n)
    return out


def _commanded(rollout: Rollout, robot: Robot | None, dt: float) -> dict[str, Any] | None:
    if rollout.qd_ref is None or robot is None:
        return None
    lim = robot.spec.limits
    return commanded_motion(rollout.qd_ref[1:], dt, lim.acceleration, lim.jerk, lim.velocity)


@dataclass(frozen=True)
class ViaTargets:
    """The via points a rollout must pass: their nodes and their targets (skill frame, (k, 3))."""

    nodes: tuple[int, ...]
    points: np.ndarray


def build_report(layout: SkillLayout, trajectory: TimedTrajectory, rollout: Rollout,
                 task: tuple[bool, dict[str, Any]], via: ViaTargets, limits: Limits = DEFAULT_LIMITS,
                 tracker: TrackerConfig | None = None, robot: Robot | None = None,
                 video: str | None = None) -> dict[str, Any]:
    """Assemble the report dict (see the module doc for the schema).

    Args:
        layout: the scene's layout.
        trajectory: the commanded trajectory in the skill frame (its nodes and timing).
        rollout: what the tracker recorded (base frame).
        task: the skill monitor's ``(success, figures)``.
        via: the via nodes and their targets.
        limits: the checks' thresholds; ``limits.via_tolerance_m`` is also the via hit tolerance.
        tracker: the tracker's parameters (its reach tolerance and control period are reported).
        robot: the robot tracked with (its model file and adapter are named).
        video: the rendered video's path, if any.
    """
    tracker = tracker if tracker is not None else TrackerConfig()
    task_success, task_figures = task
    via_tolerance = limits.via_tolerance_m
    reach_tolerance, control_dt = tracker.reach_tolerance, tracker.control_dt
    robot_model = "" if robot is None else str(robot.source)
    robot_name = "embedded" if robot is None else robot.adapter.name if robot.adapter is not None else "custom"
    vias = via_point_checks(rollout, trajectory, layout, via.nodes, via.points, via_tolerance)
    active = rollout.times <= trajectory.duration + 1e-9
    err = np.linalg.norm(rollout.achieved[active] - rollout.planned[active], axis=1)
    finite = np.isfinite(err)
    rmse = float(np.sqrt(np.mean(err[finite] ** 2))) if finite.any() else float("nan")
    goal_b = layout.frame.to_base(layout.goal)
    start_b = layout.frame.to_base(layout.start)
    final = rollout.achieved[-1]
    goal_error = float(np.linalg.norm(final - goal_b)) if np.all(np.isfinite(final)) else None
    start_error = float(np.linalg.norm(rollout.achieved[0] - start_b))
    rep = {
        "schema": SCHEMA,
        "skill": layout.skill,
        "success": False,
        "checks": [],
        "limits": limits.to_dict(),
        "task_success": bool(task_success),
        "task": task_figures,
        "via_points": vias,
        "via_tolerance_m": via_tolerance,
        "all_via_points_hit": all(v["hit"] for v in vias),
        "goal_error_m": None if goal_error is None else round(goal_error, 6),
        "start_error_m": round(start_error, 6),
        "tracking_rmse_m": round(rmse, 6),
        "max_tracking_error_m": round(float(np.nanmax(err)), 6) if finite.any() else None,
        "max_joint_limit_violation": round(rollout.max_joint_limit_violation(), 6),
        "max_joint_velocity_ratio": round(rollout.max_velocity_ratio(), 6),
        "prop_end_stops": dict(rollout.prop_end_stops),
        "unreachable_nodes": unreachable_nodes(rollout, trajectory, reach_tolerance),
        "reach_tolerance_m": reach_tolerance,
        "contacts": rollout.contacts,
        "physics_warnings": rollout.warnings,
        "unstable": bool(rollout.unstable),
        "duration_s": round(trajectory.duration, 6),
        "n_nodes": int(trajectory.n_nodes),
        "control_dt_s": control_dt,
        "layout": layout.to_dict(),
        "robot_model": robot_model,
        "robot": robot_name,
        "robot_check": None if robot is None else robot.summary(),
        "commanded_motion": _commanded(rollout, robot, control_dt),
        "self_collision": None if rollout.self_collision is None else rollout.self_collision.to_dict(),
        "video": video,
    }
    rep["checks"] = evaluate(rep, limits)
    rep["success"] = all(c["passed"] for c in rep["checks"])
    return rep
