"""The verdict of a sim report as rows a person reads: checks, the first failed one, text.

A report of schema ``mccb.sim.report/2`` lists its verdict under ``checks``, each
``{"name", "value", "limit", "passed"}``; ``success`` is their conjunction. An older report
(``mccb.sim.report/1``) has no ``checks``: :func:`checks_of` derives rows from its keys, the
ones that decided ``success`` then (the task predicate, physics stability) marked as
counting, and the figures a reader looks for (via-point distances, goal and tracking
errors, contact forces) as ``informational`` (``counts: False``), so nothing is shown as
failing the verdict that did not.

Used by the video captions (:mod:`sim.render`) and the HTML report (:mod:`sim.html_report`).
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["checks_of", "failed_checks", "first_failed", "format_value", "format_check", "verdict_line",
           "task_reason", "robot_name"]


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


#: Units of the checks of ``mccb.sim.report/2`` (``sim.verdict``), by name.
UNITS = {"task_success": "", "via_points": "m", "goal_reached": "m", "reachable": "nodes",
         "tracking_error": "m", "contact_force": "N", "joint_limits": "rad", "joint_velocity": "x",
         "end_stops": "m", "physics_stable": "warnings"}


def _unit(name: str) -> str:
    """The unit of a check's value: from :data:`UNITS`, else from the name's suffix or words."""
    if name in UNITS:
        return UNITS[name]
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
        unit = _unit(name)
        if unit == "m":
            return f"{value * 1e3:.1f} mm"
        if unit == "N":
            return f"{value:.1f} N"
        if unit == "rad":
            return f"{value:.4f} rad"
        if unit == "x":
            return f"{value:.2f}x"
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        return f"{text} {unit}" if unit else text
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


def verdict_line(report: dict[str, Any]) -> str:
    """``PASSED`` or ``FAILED - <first failed check>`` (``FAILED`` alone when none counts).

    A failed task predicate says why in its own figures' words (:func:`task_reason`).
    """
    if report.get("success"):
        return "PASSED"
    first = first_failed(report)
    if first is None:
        return "FAILED"
    text = format_check(first)
    if "task" in str(first["name"]):
        reason = task_reason(report.get("task"))
        text = f"{first['name']}: {reason}" if reason else text
    return f"FAILED - {text}"


def robot_name(source: Any) -> str:
    """``embedded Panda`` for the embedded model's MJCF path, else the file's name."""
    from pathlib import Path

    from sim.resources import asset_path

    try:
        if Path(str(source)).resolve() == Path(asset_path("panda.xml")).resolve():
            return "embedded Panda"
    except Exception:  # noqa: BLE001 - a label only
        pass
    return Path(str(source)).name
