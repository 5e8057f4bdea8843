"""Scene verdicts as JUnit XML, the test report CI dashboards read (the flavour pytest's ``--junitxml`` writes).

One ``<testcase>`` per scene: ``classname`` is ``skill.method[robot]`` (the robot adapter's
name, from the scene's report), ``name`` is ``scene_XX``, ``time`` the seconds its rollout
took when known. A scene whose verdict failed holds a ``<failure>`` whose ``message`` names
each failed check with its value and limit (:func:`sim.verdict.checks.format_failed`'s lines,
joined by ``; ``) and whose text lists every check of the scene. The cases sit in one
``<testsuite>`` (name, tests, failures, errors, skipped, time, timestamp, hostname, and the
job's provenance as ``<properties>``) inside ``<testsuites>``, as pytest writes them::

    <testsuites name="mccb">
      <testsuite name="mccb run pressing" tests="2" failures="1" errors="0" skipped="0" ...>
        <properties><property name="seed" value="0"/>...</properties>
        <testcase classname="pressing.mccb[embedded]" name="scene_00" time="0.412"/>
        <testcase classname="pressing.mccb[embedded]" name="scene_01" time="0.398">
          <failure message="joint_velocity: 3.10x (limit 1.00x)">...</failure>
        </testcase>
      </testsuite>
    </testsuites>

``mccb run``, ``mccb benchmark sim`` and ``mccb stress`` write it with ``--junit FILE``
(:func:`write_junit`).

>>> report = {"robot": "embedded", "success": False, "task_success": True, "checks": [
...     {"name": "contact_force", "value": 31.2, "limit": 20.0, "passed": False}]}
>>> xml = junit_xml([SceneCases("picking", "mccb", [report])], suite="example").decode()
>>> 'classname="picking.mccb[embedded]" name="scene_00"' in xml, 'message="contact_force: 31.2 N (limit 20.0 N)"' in xml
(True, True)
"""

from __future__ import annotations

import socket
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping, Sequence

from mccb.output import atomic_path
from sim.report.files import scene_files
from sim.verdict.checks import checks_of, failed_checks, format_check, format_failed

__all__ = ["SceneCases", "junit_xml", "write_junit", "flat_properties", "classname"]


@dataclass(frozen=True)
class SceneCases:
    """The scenes of one skill and method: their reports (``mccb.sim.report/2``) and, if known, their times.

    Attributes:
        skill, method: what was run (the ``classname``'s two parts).
        reports: one report per scene.
        seconds: the wall time of each scene's rollout (``None``: unknown, written as 0).
        scenes: each report's scene number (default 0, 1, ...): the case is named ``scene_XX``.
        variant: the conditions the scenes ran under, in the case's name as pytest writes a
            parameter: ``scene_XX[mid_move=0.05]`` (``mccb stress``'s axis and level; ``None``: none).
    """

    skill: str
    method: str
    reports: Sequence[Mapping[str, Any]]
    seconds: Sequence[float] | None = None
    scenes: Sequence[int] | None = None
    variant: str | None = None


def classname(skill: str, method: str, robot: str) -> str:
    """``skill.method[robot]``; a dot in the robot's name (a file's) would read as a package, so it becomes ``_``."""
    return f"{skill}.{method}[{str(robot).replace('.', '_')}]"


def flat_properties(data: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """A nested dict as ``{"a.b": "value"}`` strings (lists joined by commas, ``None`` as empty)."""
    out: dict[str, str] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flat_properties(value, name + "."))
        elif isinstance(value, (list, tuple)):
            out[name] = ",".join("" if v is None else str(v) for v in value)
        else:
            out[name] = "" if value is None else str(value).lower() if isinstance(value, bool) else str(value)
    return out


def _checks_text(report: Mapping[str, Any]) -> str:
    lines = [f"{'passed' if c['passed'] else 'FAILED' if c['passed'] is False else 'info  '}  {format_check(c)}"
             for c in checks_of(dict(report)) if c["counts"] or c["passed"] is not None]
    return "\n".join(lines)


def _case(parent: ET.Element, cls: str, name: str, seconds: float | None, report: Mapping[str, Any]) -> bool:
    case = ET.SubElement(parent, "testcase", {"classname": cls, "name": name, "time": f"{seconds or 0.0:.3f}"})
    if report.get("success"):
        return False
    report = dict(report)
    lines = [line.strip() for line in format_failed(report, indent="").splitlines() if line.strip()]
    message = "; ".join(lines) if lines else "the verdict failed" + ("" if failed_checks(report) else
                                                                     " (no check that counts is recorded)")
    failure = ET.SubElement(case, "failure", {"message": message})
    failure.text = _checks_text(report)
    return True


def junit_xml(cells: Sequence[SceneCases], *, suite: str, properties: Mapping[str, Any] | None = None,
              time_s: float | None = None, timestamp: datetime | None = None) -> bytes:
    """The JUnit XML document (UTF-8 bytes) of ``cells``' scenes (see the module doc).

    Args:
        cells: the scenes, by skill and method.
        suite: the test suite's name (``"mccb run pressing"``).
        properties: the suite's properties, e.g. the job's provenance (nested dicts are flattened
            by :func:`flat_properties`).
        time_s: the suite's wall time (default: the sum of the scenes' times).
        timestamp: when the suite started (default: now).
    """
    root = ET.Element("testsuites", {"name": "mccb"})
    testsuite = ET.SubElement(root, "testsuite", {"name": suite})
    props = flat_properties(properties or {})
    if props:
        holder = ET.SubElement(testsuite, "properties")
        for key, value in props.items():
            ET.SubElement(holder, "property", {"name": key, "value": value})
    tests = failures = 0
    total = 0.0
    for cell in cells:
        numbers = range(len(cell.reports)) if cell.scenes is None else cell.scenes
        seconds = [None] * len(cell.reports) if cell.seconds is None else list(cell.seconds)
        for k, report, t in zip(numbers, cell.reports, seconds):
            cls = classname(cell.skill, cell.method, report.get("robot") or "embedded")
            name = Path(scene_files(int(k))["json"]).stem + ("" if cell.variant is None else f"[{cell.variant}]")
            failures += _case(testsuite, cls, name, t, report)
            tests += 1
            total += t or 0.0
    stamp = timestamp or datetime.now(timezone.utc)
    testsuite.attrib.update({"errors": "0", "failures": str(failures), "skipped": "0", "tests": str(tests),
                             "time": f"{total if time_s is None else time_s:.3f}", "timestamp": stamp.isoformat(),
                             "hostname": socket.gethostname()})
    # attributes in pytest's order: name first, then the counts, time, timestamp, hostname
    testsuite.attrib = {k: testsuite.attrib[k] for k in ("name", "errors", "failures", "skipped", "tests", "time",
                                                         "timestamp", "hostname")}
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def write_junit(path: str | Path, cells: Sequence[SceneCases], *, suite: str,
                properties: Mapping[str, Any] | None = None, time_s: float | None = None) -> Path:
    """Write :func:`junit_xml` to ``path`` atomically (check it first with :func:`mccb.output.check_output_file`)."""
    path = Path(path)
    data = junit_xml(cells, suite=suite, properties=properties, time_s=time_s)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path
