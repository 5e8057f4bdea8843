"""The verdict of a rollout as a registry of checks: ``success`` is every check passing.

A check is one :class:`Check` entry of :data:`CHECKS`, as a metric is one entry of
:data:`mccb.scoring.METRICS` (and a scorer one of scikit-learn's): its name, the unit of its
value, the :class:`~sim.verdict.limits.Limits` field holding its threshold, how its value is
read from a report's figures (the keys of :mod:`sim.verdict.rollout_report`), and what it
means. Everything that evaluates, counts or prints checks reads this one table -- the report's
``checks`` (:func:`evaluate`), the run's and the benchmark's most-failed check
(:func:`failure_counts`, :func:`most_failed`), report.html's cells and the video's verdict
banner (:func:`format_check`, :func:`verdict_line`) and the terminal's failed-check lines
(:func:`format_failed`) -- so a new check is one :func:`register` call.

Each evaluated check is a JSON-ready dict ``{"name", "value", "limit", "passed"}``, ``value``
and ``limit`` in the check's unit.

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
``joint_acceleration``  the largest commanded joint acceleration over the robot's limit
                        (ratio) is at most ``max_acceleration_ratio``
``joint_jerk``          the largest commanded joint jerk over the robot's limit (ratio) is
                        at most ``max_jerk_ratio``
``motion_at_rest``      the plan's final joint velocity and acceleration over the limits
                        (ratio) are at most ``max_rest_ratio``
``self_collision``      the deepest overlap (m) of two robot geoms that are not parent and
                        child, over the rollout, is at most ``max_self_penetration_m``
======================  ==============================================================

A report of the older schema ``mccb.sim.report/1`` has no ``checks``: :func:`checks_of`
derives rows from its keys, the ones that decided ``success`` then (the task predicate,
physics stability) marked as counting, and the figures a reader looks for (via-point
distances, goal and tracking errors, contact forces) as ``informational`` (``counts: False``),
so nothing is shown as failing the verdict that did not.

>>> [c.name for c in CHECKS.values()][:3]
['task_success', 'via_points', 'goal_reached']
>>> format_check({"name": "contact_force", "value": 31.2, "limit": 20.0, "passed": False})
'contact_force: 31.2 N (limit 20.0 N)'
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator, Mapping

from sim.exceptions import SimInputError
from sim.verdict.limits import DEFAULT_LIMITS, Limits

__all__ = ["Check", "CHECKS", "UNITS", "register", "check_names", "evaluate", "checks_of", "failed_checks",
           "first_failed", "failure_counts", "most_failed", "format_value", "format_check", "format_failed",
           "task_reason", "verdict_line", "CHECK_NAMES"]

Value = "float | int | None"


def _at_most(value: Any, limit: Any) -> bool:
    return value is not None and value <= limit


@dataclass(frozen=True)
class Check:
    """One check of the verdict (see the module doc).

    Attributes:
        name: its name in reports and tables.
        unit: the unit of its value: ``"m"``, ``"N"``, ``"rad"``, ``"x"`` (a ratio),
            ``"nodes"``, ``"warnings"`` or ``""`` (a yes/no figure).
        limit_field: the :class:`~sim.verdict.limits.Limits` field holding its threshold, or
            ``None`` for a check with the fixed limit :attr:`fixed_limit`.
        read: the check's value from a report's figures (``None`` when it has none, e.g. a
            diverged rollout's goal error).
        meaning: one line on what passing means, for help texts.
        fixed_limit: the limit of a check without a ``limit_field``.
        passes: ``passes(report, value, limit)``; default: the value is at most the limit.
    """

    name: str
    unit: str
    limit_field: str | None
    read: Callable[[dict[str, Any]], Any]
    meaning: str
    fixed_limit: float | int | None = None
    passes: Callable[[dict[str, Any], Any, Any], bool] | None = None

    def limit(self, limits: Limits) -> Any:
        """This check's threshold in ``limits``."""
        return self.fixed_limit if self.limit_field is None else getattr(limits, self.limit_field)

    def evaluate(self, report: dict[str, Any], limits: Limits) -> dict[str, Any]:
        """``{"name", "value", "limit", "passed"}`` for ``report`` (its value rounded to 1e-6 for reading)."""
        value, limit = self.read(report), self.limit(limits)
        passed = _at_most(value, limit) if self.passes is None else self.passes(report, value, limit)
        shown = value if value is None or isinstance(value, int) else round(float(value), 6)
        return {"name": self.name, "value": shown, "limit": limit, "passed": bool(passed)}


#: The checks of the verdict, in the order they are reported; :func:`register` adds one.
CHECKS: dict[str, Check] = {}


def register(check: Check, *, replace: bool = False) -> Check:
    """Add ``check`` to :data:`CHECKS` (after the others); returns it.

    Raises:
        SimInputError: its name is taken (and ``replace`` is false), its unit is unknown,
            or its ``limit_field`` is not a :class:`~sim.verdict.limits.Limits` field.
    """
    if check.name in CHECKS and not replace:
        raise SimInputError(f"a check named {check.name!r} is already registered; pass replace=True")
    if check.unit not in _UNIT_FORMATS:
        raise SimInputError(f"check {check.name!r}: unknown unit {check.unit!r}; use one of {sorted(_UNIT_FORMATS)}")
    if check.limit_field is not None and check.limit_field not in Limits.__dataclass_fields__:
        raise SimInputError(f"check {check.name!r}: {check.limit_field!r} is not a field of sim.verdict.Limits")
    CHECKS[check.name] = check
    return check


def check_names() -> tuple[str, ...]:
    """The registered checks' names, in report order."""
    return tuple(CHECKS)


class _Units(Mapping[str, str]):
    """Check name -> unit of its value: a read-only view of :data:`CHECKS`."""

    def __getitem__(self, name: str) -> str:
        return CHECKS[name].unit

    def __iter__(self) -> Iterator[str]:
        return iter(CHECKS)

    def __len__(self) -> int:
        return len(CHECKS)


#: The unit of each registered check's value (a view of :data:`CHECKS`).
UNITS: Mapping[str, str] = _Units()


def __getattr__(name: str) -> Any:
    if name == "CHECK_NAMES":  # the registered names, read at the time of asking
        return check_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# -- the built-in checks --------------------------------------------------------------------

def _via_worst(report: dict[str, Any]) -> float | None:
    dist = [v["min_distance_m"] if v["min_distance_m"] is not None else math.inf for v in report["via_points"]]
    worst = max(dist, default=0.0)
    return None if worst == math.inf else worst


def _task_value(report: dict[str, Any]) -> int:
    return int(bool(report["task_success"]))


for _check in (
    Check("task_success", "", None, _task_value, "the skill's task predicate held", fixed_limit=1,
          passes=lambda report, value, limit: bool(report["task_success"])),
    Check("via_points", "m", "via_tolerance_m", _via_worst,
          "the tool came within the tolerance of every via point in its time window"),
    Check("goal_reached", "m", "goal_tolerance_m", lambda r: r["goal_error_m"],
          "the tool's final distance to the goal is within the tolerance"),
    Check("reachable", "nodes", "max_unreachable_nodes", lambda r: len(r["unreachable_nodes"]),
          "the arm's kinematics reach the plan's nodes"),
    Check("tracking_error", "m", "max_tracking_error_m", lambda r: r["max_tracking_error_m"],
          "the arm followed the commanded tool path"),
    Check("contact_force", "N", "max_contact_force_n",
          lambda r: max((c["max_normal_force_n"] for c in r["contacts"].values()), default=0.0),
          "no robot contact with a prop or the table pressed harder than the limit"),
    Check("joint_limits", "rad", "joint_limit_tolerance_rad", lambda r: r["max_joint_limit_violation"],
          "no arm joint went past its range"),
    Check("joint_velocity", "x", "max_velocity_ratio", lambda r: r["max_joint_velocity_ratio"],
          "no arm joint moved faster than the robot's limit"),
    Check("end_stops", "m", "end_stop_tolerance_m", lambda r: max(r.get("prop_end_stops", {}).values(), default=0.0),
          "no prop was rammed past its end stop"),
    Check("physics_stable", "warnings", "max_physics_warnings",
          lambda r: int(sum(r["physics_warnings"].values())) + int(bool(r["unstable"])),
          "MuJoCo gave no warning and the state stayed finite"),
    Check("joint_acceleration", "x", "max_acceleration_ratio",
          lambda r: r.get("commanded_motion", {}).get("max_joint_acceleration_ratio", 0.0),
          "no commanded joint acceleration was past the robot's limit (libfranka's necessary condition)"),
    Check("joint_jerk", "x", "max_jerk_ratio",
          lambda r: r.get("commanded_motion", {}).get("max_joint_jerk_ratio", 0.0),
          "no commanded joint jerk was past the robot's limit (libfranka's necessary condition)"),
    Check("motion_at_rest", "x", "max_rest_ratio", lambda r: r.get("commanded_motion", {}).get("rest_ratio", 0.0),
          "the commanded motion ended at rest"),
    Check("self_collision", "m", "max_self_penetration_m",
          lambda r: (r.get("self_collision") or {}).get("max_penetration_m", 0.0),
          "no two robot bodies that are not parent and child overlapped"),
):
    CHECKS[_check.name] = _check
del _check


def evaluate(report: dict[str, Any], limits: Limits = DEFAULT_LIMITS) -> list[dict[str, Any]]:
    """The registered checks of a report's figures (the keys of :mod:`sim.verdict.rollout_report`), in order."""
    return [check.evaluate(report, limits) for check in CHECKS.values()]


# -- reading a report's verdict -------------------------------------------------------------

def _row(name: str, value: Any, limit: Any, passed: bool | None, counts: bool = True) -> dict[str, Any]:
    return {"name": name, "value": value, "limit": limit, "passed": passed, "counts": counts}


def checks_of(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The report's checks, each with ``name, value, limit, passed, counts``.

    ``counts`` is True for a check the verdict depends on; the rows derived from a
    report without ``checks`` that did not decide its ``success`` have ``counts: False``.
    """
    if isinstance(report.get("checks"), list):
        return [{**c, "counts": bool(c.get("counts", True))} for c in report["checks"]]
    rows = []
    unstable = bool(report.get("unstable"))
    task_ok = bool(report.get("success")) or unstable  # v1: success = task and not unstable
    rows.append(_row("task_success", task_ok if not unstable else None, True, task_ok if not unstable else None,
                     counts=not unstable))
    rows.append(_row("physics_stable", not unstable, True, not unstable))
    tol = report.get("via_tolerance_m")
    for v in report.get("via_points", []):
        rows.append(_row(f"via_point_{v['node']}", v.get("min_distance_m"), tol, bool(v.get("hit")), counts=False))
    rows.append(_row("goal_error_m", report.get("goal_error_m"), None, None, counts=False))
    rows.append(_row("max_tracking_error_m", report.get("max_tracking_error_m"), None, None, counts=False))
    contacts = report.get("contacts") or {}
    for key in ("hand_props", "arm_props", "hand_table", "arm_table"):
        if key in contacts:
            rows.append(_row(f"max_force_{key}_n", contacts[key].get("max_normal_force_n"), None, None, counts=False))
    if report.get("unreachable_nodes") is not None:
        rows.append(_row("unreachable_nodes", len(report["unreachable_nodes"]), 0,
                         len(report["unreachable_nodes"]) == 0, counts=False))
    return rows


def failed_checks(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The checks that count and failed, in report order."""
    return [c for c in checks_of(report) if c["counts"] and c["passed"] is False]


def first_failed(report: dict[str, Any]) -> dict[str, Any] | None:
    """The first failed check that counts, or ``None`` when the verdict passed."""
    failed = failed_checks(report)
    return failed[0] if failed else None


def failure_counts(reports: Iterable[dict[str, Any]]) -> list[tuple[str, int]]:
    """``(check, scenes it failed in)`` for every check that failed, most failed first.

    The one "most failed" rule of report.json, the benchmark's tables and report.html: more
    scenes first, then registry order (checks of older reports not in the registry after
    them, by name).
    """
    counts = Counter(c["name"] for r in reports for c in failed_checks(r))
    order = {n: i for i, n in enumerate(CHECKS)}
    return sorted(counts.items(), key=lambda kv: (-kv[1], order.get(kv[0], len(order)), kv[0]))


def most_failed(reports: Iterable[dict[str, Any]]) -> tuple[str | None, int]:
    """The check that fails in most of ``reports`` and in how many (``(None, 0)`` when none fails)."""
    counts = failure_counts(reports)
    return counts[0] if counts else (None, 0)


# -- printing -------------------------------------------------------------------------------

#: How a value in each unit is printed (metres as millimetres).
_UNIT_FORMATS: dict[str, Callable[[float], str]] = {
    "m": lambda v: f"{v * 1e3:.1f} mm", "N": lambda v: f"{v:.1f} N", "rad": lambda v: f"{v:.4f} rad",
    "x": lambda v: f"{v:.2f}x", "nodes": lambda v: _plain(v, "nodes"), "warnings": lambda v: _plain(v, "warnings"),
    "": lambda v: _plain(v, ""),
}


def _plain(value: float, unit: str) -> str:
    text = f"{value:.4g}" if isinstance(value, float) else str(value)
    return f"{text} {unit}" if unit else text


def _unit(name: str) -> str:
    """The unit of a check's value: the registry's, else (an older report's row) from its name."""
    if name in CHECKS:
        return CHECKS[name].unit
    if name.endswith("_m") or name.startswith("via") or "distance" in name or "error" in name:
        return "m"
    if name.endswith("_n") or "force" in name:
        return "N"
    if name.endswith("_rad") or "joint" in name:
        return "rad"
    return ""


def format_value(value: Any, name: str = "") -> str:
    """A value for a person: metres as mm, newtons and radians with their unit, lists shortened."""
    if value is None:
        return "-"
    if isinstance(value, bool) or (name == "task_success" and value in (0, 1)):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            return str(value)
        return _UNIT_FORMATS[_unit(name)](value)
    if isinstance(value, (list, tuple)):
        text = ", ".join(format_value(v) for v in value[:6])
        return f"[{text}{', ...' if len(value) > 6 else ''}]"
    if isinstance(value, dict):
        return ", ".join(f"{k}: {format_value(v)}" for k, v in list(value.items())[:4])
    return str(value)


def format_check(check: dict[str, Any]) -> str:
    """``name: value (limit L)``, one line (a yes/no check has no limit to show)."""
    name = str(check["name"])
    text = f"{name}: {format_value(check.get('value'), name)}"
    lim = check.get("limit")
    if lim is not None and not isinstance(lim, bool) and name != "task_success":
        text += f" (limit {format_value(lim, name)})"
    return text


def task_reason(task: Any) -> str:
    """Why a task predicate failed, from its figures: the parts whose yes/no figures say no.

    E.g. ``magnet_0 not lifted`` (picking), ``peg_1 not pressed`` (pressing), ``not closed``
    (pushing); empty when the figures name nothing.
    """
    if not isinstance(task, dict):
        return ""
    parts = []
    for value in task.values():
        if isinstance(value, list):
            for item in value:
                if isinstance(item, dict):
                    nos = [k for k, v in item.items() if v is False]
                    if nos:
                        parts.append(f"{item.get('name', '?')} not {nos[-1].replace('_', ' ')}")
    parts += [f"not {k.replace('_', ' ')}" for k, v in task.items() if v is False]
    return ", ".join(parts)


def _failure_text(check: dict[str, Any], report: dict[str, Any]) -> str:
    """A failed check for a person; a task predicate's in its own figures' words (:func:`task_reason`)."""
    if "task" in str(check["name"]):
        reason = task_reason(report.get("task"))
        if reason:
            return f"{check['name']}: {reason}"
    return format_check(check)


def format_failed(report: dict[str, Any], indent: str = "  ") -> str:
    """Each failed check on one line (name, value, limit); empty when the verdict passed."""
    return "\n".join(indent + _failure_text(c, report) for c in failed_checks(report))


def verdict_line(report: dict[str, Any]) -> str:
    """``PASSED`` or ``FAILED - <first failed check>`` (``FAILED`` alone when none counts)."""
    if report.get("success"):
        return "PASSED"
    first = first_failed(report)
    return "FAILED" if first is None else f"FAILED - {_failure_text(first, report)}"
