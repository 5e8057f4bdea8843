"""The verdict of a rollout: ``success`` is the conjunction of named checks.

Each check is a JSON-ready dict ``{"name", "value", "limit", "passed"}`` (``value`` and
``limit`` in the units the name says); the thresholds are a :class:`~sim.limits.Limits`.

======================  ==============================================================
check                   passes when
======================  ==============================================================
``task_success``        the skill's task predicate held (value 1/0, limit 1)
``via_points``          the farthest closest-approach to a via point (m) is within
                        ``via_tolerance_m`` (no via points: value 0)
``goal_reached``        the tool's final distance to the goal (m) is within
                        ``goal_tolerance_m``
``reachable``           the number of nodes the arm's kinematics cannot reach is at
                        most ``max_unreachable_nodes``
``tracking_error``      the largest achieved-minus-commanded tool distance (m) is at
                        most ``max_tracking_error_m``
``contact_force``       the largest normal force (N) of a robot contact with a prop or
                        the table is at most ``max_contact_force_n``
``joint_limits``        the largest arm joint excursion past its range (rad) is at most
                        ``joint_limit_tolerance_rad``
``joint_velocity``      the largest arm joint speed over Franka's limit (ratio) is at most
                        ``max_velocity_ratio``
``end_stops``           the largest prop joint excursion past its end stop (m) is at most
                        ``end_stop_tolerance_m``
``physics_stable``      MuJoCo warnings (count, plus 1 for a diverged state) are at most
                        ``max_physics_warnings``
======================  ==============================================================

:func:`format_failed` renders the failed checks one per line, what every command that
prints a verdict shows.
"""

from __future__ import annotations

from collections import Counter
from typing import Any, Iterable, Sequence

from sim.limits import DEFAULT_LIMITS, Limits

#: Check names, in the order they are reported.
CHECK_NAMES = ("task_success", "via_points", "goal_reached", "reachable", "tracking_error", "contact_force",
               "joint_limits", "joint_velocity", "end_stops", "physics_stable")
#: Units of each check's value, for display.
UNITS = {"task_success": "", "via_points": "m", "goal_reached": "m", "reachable": "nodes",
         "tracking_error": "m", "contact_force": "N", "joint_limits": "rad", "joint_velocity": "x",
         "end_stops": "m", "physics_stable": "warnings"}


def _check(name: str, value: float | None, limit: float, passed: bool | None = None) -> dict[str, Any]:
    if passed is None:
        passed = value is not None and value <= limit
    v = value if value is None or isinstance(value, int) else round(float(value), 6)
    return {"name": name, "value": v, "limit": limit, "passed": bool(passed)}


def evaluate(report: dict[str, Any], limits: Limits = DEFAULT_LIMITS) -> list[dict[str, Any]]:
    """The checks of a report's figures (the keys of :mod:`sim.report`), in :data:`CHECK_NAMES` order."""
    vias = report["via_points"]
    via_worst = max((v["min_distance_m"] if v["min_distance_m"] is not None else float("inf") for v in vias),
                    default=0.0)
    forces = [c["max_normal_force_n"] for c in report["contacts"].values()]
    stops = report.get("prop_end_stops", {})
    warnings = int(sum(report["physics_warnings"].values())) + int(bool(report["unstable"]))
    goal = report["goal_error_m"]
    tracking = report["max_tracking_error_m"]
    return [
        _check("task_success", int(bool(report["task_success"])), 1, bool(report["task_success"])),
        _check("via_points", via_worst if via_worst != float("inf") else None, limits.via_tolerance_m),
        _check("goal_reached", goal, limits.goal_tolerance_m),
        _check("reachable", len(report["unreachable_nodes"]), limits.max_unreachable_nodes),
        _check("tracking_error", tracking, limits.max_tracking_error_m),
        _check("contact_force", max(forces, default=0.0), limits.max_contact_force_n),
        _check("joint_limits", report["max_joint_limit_violation"], limits.joint_limit_tolerance_rad),
        _check("joint_velocity", report["max_joint_velocity_ratio"], limits.max_velocity_ratio),
        _check("end_stops", max(stops.values(), default=0.0), limits.end_stop_tolerance_m),
        _check("physics_stable", warnings, limits.max_physics_warnings),
    ]


def failed(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The report's failed checks."""
    return [c for c in report.get("checks", []) if not c["passed"]]


def _fmt(value: Any) -> str:
    if value is None:
        return "none"
    if isinstance(value, int):
        return str(value)
    return f"{value:.4g}"


def format_check(check: dict[str, Any]) -> str:
    """``name: value (limit L unit)`` for one check."""
    unit = UNITS.get(check["name"], "")
    unit = unit if unit in ("", "x") else f" {unit}"  # "2.6x (limit 1x)": joint speed over Franka's limit
    if check["name"] == "task_success":
        return f"task_success: {check['value']} (limit {check['limit']}; the skill's task predicate, see task)"
    return f"{check['name']}: {_fmt(check['value'])}{unit} (limit {_fmt(check['limit'])}{unit})"


def format_failed(report: dict[str, Any], indent: str = "  ") -> str:
    """Each failed check on one line (name, value, limit); empty when the verdict passed."""
    return "\n".join(indent + format_check(c) for c in failed(report))


def failed_names(report: dict[str, Any]) -> str:
    """The failed checks' names, comma-separated ("-" when none failed), for table cells."""
    return ",".join(c["name"] for c in failed(report)) or "-"


def most_failed(reports: Iterable[dict[str, Any]]) -> tuple[str | None, int]:
    """The check that fails in most of ``reports`` and in how many (``(None, 0)`` when none fails)."""
    counts = Counter(c["name"] for r in reports for c in failed(r))
    if not counts:
        return None, 0
    order = {n: i for i, n in enumerate(CHECK_NAMES)}
    name = min(counts, key=lambda n: (-counts[n], order.get(n, len(order))))
    return name, counts[name]


def summarize(reports: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per-check failure counts over ``reports`` (for benchmark tables)."""
    counts = Counter(c["name"] for r in reports for c in failed(r))
    return {n: counts.get(n, 0) for n in CHECK_NAMES}
