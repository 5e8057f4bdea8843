"""Regression tests on task success: two results read back, checked to be of the same scenes, and compared.

A result is a run folder (``mccb run``: ``report.json`` and one ``scene_XX.json`` per scene)
or a benchmark folder (``mccb benchmark sim``: ``benchmark.json`` -- or, from a release before
it, ``benchmark.csv`` -- and ``cells/<skill>/<method>/scene_XX.json``). :func:`read_results`
reads one into :class:`Results`: its scene reports by (skill, method) -- a run is the one
cell (skill, ``mccb``) -- and what makes its scenes what they are (:class:`Identity`).

**Comparable.** Two results are of the same scenes when their seed, scene count, placement,
verdict limits, robot (adapter and a SHA-256 of its model files), skills and methods agree:
scene k of seed S is then the same scene in both (:func:`sim.jobs.planning.plan_scene`).
:func:`differences` names each that does not; a result from an older release that did not
record one (the placement, the robot's files) is compared on what it recorded, with a note.

**Regressed.** In comparable results a scene that passed in OLD and fails in NEW is a
regression of its (skill, method). Where the scenes are not the same -- compared anyway
(``allow_different``), or laid out around another nominal scene (demonstrations from another
file place the props where they show them: the scene reports' layouts differ) -- a cell
regressed when its success rate dropped. :func:`compare` returns a :class:`Comparison`: a table per
cell of the success rate, the via-hit rate and each check's worst value in OLD and NEW, and
the regressions, each naming the scenes that now fail and their failed checks.

Checks are read from the reports, never listed here: a check registered after this module
was written (:func:`sim.verdict.checks.register`) is compared like the others. A check's
*worst* value is the value of the scene where it did worst, read from each scene's value,
limit and verdict alone: where it failed, the value farthest past the limit; where it passed
everywhere, the value closest to it (for an at-most check the largest value either way).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from mccb.files import Fields, read_json
from mccb.tables import markdown_table
from sim.exceptions import NotComparableError, ResultsFolderError
from sim.report.files import (BENCHMARK_CSV, BENCHMARK_JSON, BENCHMARK_SCHEMA, CELLS_DIR, RUN_JSON, RUN_SCHEMA,
                              scene_files)
from sim.verdict.checks import CHECKS, checks_of, failure_counts, format_failed, format_value

__all__ = ["Identity", "Results", "CellSummary", "CellComparison", "Comparison", "read_results", "differences",
           "compare", "same_layout", "RUN_METHOD", "MAX_RESULTS_BYTES", "MAX_SCENE_BYTES", "LAYOUT_TOLERANCE_M"]

#: The method of a run folder's one cell (``mccb run`` learns MCCB's default balance).
RUN_METHOD = "mccb"
#: Largest ``report.json`` or ``benchmark.json`` read (a run's report holds every scene's reproduction
#: and report, about 15 KB a scene: this is some 15,000 scenes).
MAX_RESULTS_BYTES = 256 * 1024 * 1024
#: Largest ``scene_XX.json`` read (a 10,000-node reproduction is about 0.7 MB).
MAX_SCENE_BYTES = 64 * 1024 * 1024
#: Two scenes' props and start within this (m) are the same scene.
LAYOUT_TOLERANCE_M = 1e-6


@dataclass(frozen=True)
class Identity:
    """What makes a result's scenes what they are; ``None`` where the result did not record it.

    Attributes:
        seed, n_scenes: which scenes.
        placement: how they were drawn (:class:`~sim.skills.variations.Placement`'s fields).
        limits: the verdict's limits (:class:`~sim.verdict.limits.Limits`' fields).
        robot: the adapter's name; robot_sha256: the hash of its model files.
        cells: the (skill, method) pairs.
    """

    seed: int | None
    n_scenes: int | None
    placement: Mapping[str, Any] | None
    limits: Mapping[str, Any] | None
    robot: str | None
    robot_sha256: str | None
    cells: tuple[tuple[str, str], ...]

    @classmethod
    def of(cls, provenance: Mapping[str, Any], cells: Iterable[tuple[str, str]]) -> "Identity":
        """The identity a job's provenance (:func:`sim.jobs.provenance.job_provenance`) records."""
        robot = provenance.get("robot") or {}
        return cls(provenance.get("seed"), provenance.get("n_scenes"), provenance.get("placement"),
                   provenance.get("limits"), robot.get("adapter"), robot.get("sha256"), tuple(cells))


@dataclass(frozen=True)
class Results:
    """The scene reports of one result and what they were computed from.

    Attributes:
        where: how messages name it (``"OLD runs/picking"``).
        kind: ``"run"`` or ``"benchmark"``.
        cells: (skill, method) -> the scene reports (``mccb.sim.report/2``), scene k at index k.
        identity: its scenes, limits and robot (:class:`Identity`).
        provenance: the recorded provenance (``None`` for an older result).
    """

    where: str
    kind: str
    cells: Mapping[tuple[str, str], Sequence[Mapping[str, Any]]]
    identity: Identity
    provenance: Mapping[str, Any] | None = None


# ----------------------------------------------------------------------------- reading
def _mapping(value: Any, what: str, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ResultsFolderError(f"{where}: {what} must be a JSON object, got {type(value).__name__}")
    return value


def _check_rows(report: dict[str, Any], where: str) -> None:
    """The fields of a scene report that a comparison reads, each checked (a forged file is refused, named)."""
    fields = Fields(report, where, "a scene report", error=ResultsFolderError)
    fields.boolean("success")
    vias = report.get("via_points", [])
    if not isinstance(vias, list) or not all(isinstance(v, dict) and isinstance(v.get("hit"), bool) for v in vias):
        raise ResultsFolderError(f"{where}: field 'via_points' must be a list of objects with a true/false 'hit'")
    if "checks" in report:
        checks = report["checks"]
        if not isinstance(checks, list):
            raise ResultsFolderError(f"{where}: field 'checks' must be a list, got {type(checks).__name__}")
        for i, c in enumerate(checks):
            row = Fields(c, f"{where}: checks[{i}]", "a check", error=ResultsFolderError)
            row.string("name", max_length=200)
            if c.get("passed") is not None:
                row.boolean("passed")
            for key in ("value", "limit"):
                v = c.get(key)
                if v is not None and not isinstance(v, (bool, int, float)):
                    raise ResultsFolderError(f"{where}: checks[{i}] field {key!r} must be a number, true/false "
                                             f"or null, got {type(v).__name__}")
    for key in ("robot",):
        if report.get(key) is not None:
            fields.string(key)
    if report.get("limits") is not None:
        _mapping(report["limits"], "field 'limits'", where)


def _scene(folder: Path, rel: str, k: int, where: str, seeds: set[int]) -> dict[str, Any]:
    path = folder / rel
    if not path.is_file():
        raise ResultsFolderError(f"{where}: {rel} is missing" + (" (it is a folder)" if path.is_dir() else ""))
    data = _mapping(read_json(path, where, max_bytes=MAX_SCENE_BYTES, error=ResultsFolderError), "the file",
                    f"{where}: {rel}")
    fields = Fields(data, f"{where}: {rel}", "a scene record", error=ResultsFolderError)
    if fields.number("scene", integer=True, minimum=0) != k:
        raise ResultsFolderError(f"{where}: {rel} holds scene {data['scene']}, not scene {k}")
    seed = data.get("seed")
    if not (isinstance(seed, list) and len(seed) == 2 and all(isinstance(s, int) and not isinstance(s, bool)
                                                               for s in seed)):
        raise ResultsFolderError(f"{where}: {rel}: field 'seed' must be [seed, scene], got {seed!r}")
    report = _mapping(data.get("report"), "field 'report'", f"{where}: {rel}")
    _check_rows(report, f"{where}: {rel}: report")
    seeds.add(seed[0])
    return report


def _cell(folder: Path, prefix: str, n: int, where: str, seeds: set[int]) -> list[dict[str, Any]]:
    return [_scene(folder, f"{prefix}{scene_files(k)['json']}", k, where, seeds) for k in range(n)]


def _scenes_identity(cells: Mapping[tuple[str, str], Sequence[Mapping[str, Any]]], seeds: set[int], where: str
                     ) -> tuple[int | None, Mapping[str, Any] | None, str | None]:
    """The seed, limits and robot the scene files record (all scenes of a result share them)."""
    reports = [r for reps in cells.values() for r in reps]
    if len(seeds) > 1:
        raise ResultsFolderError(f"{where}: its scenes are of several seeds ({', '.join(map(str, sorted(seeds)))})")
    limits = [r.get("limits") for r in reports]
    robots = {r.get("robot") for r in reports}
    return (seeds.pop() if seeds else None, limits[0] if limits and all(x == limits[0] for x in limits) else None,
            robots.pop() if len(robots) == 1 else None)


def _provenance(data: dict[str, Any], where: str) -> dict[str, Any] | None:
    prov = data.get("provenance")
    if prov is None:
        return None
    prov = _mapping(prov, "field 'provenance'", where)
    fields = Fields(prov, f"{where}: provenance", error=ResultsFolderError)
    fields.number("seed", integer=True, minimum=0)
    fields.number("n_scenes", integer=True, minimum=1)
    for key in ("placement", "limits", "robot", "environment"):
        if prov.get(key) is not None:
            _mapping(prov[key], f"provenance field {key!r}", where)
    return prov


def _read_run(folder: Path, where: str) -> Results:
    data = _mapping(read_json(folder / RUN_JSON, where, max_bytes=MAX_RESULTS_BYTES, error=ResultsFolderError),
                    "the file", f"{where}: {RUN_JSON}")
    src = f"{where}: {RUN_JSON}"
    fields = Fields(data, src, error=ResultsFolderError)
    fields.string("schema", choices=(RUN_SCHEMA,))
    skill = fields.string("skill", max_length=200)
    n = fields.number("n_scenes", integer=True, minimum=1)
    prov = _provenance(data, src)
    seeds: set[int] = set()
    cells = {(skill, RUN_METHOD): _cell(folder, "", n, where, seeds)}
    seed, limits, robot = _scenes_identity(cells, seeds, where)
    placement = None
    if "prop_range_m" in data and "start_range_m" in data:  # recorded before the provenance was
        placement = {"prop_range": fields.number("prop_range_m"), "start_range": fields.number("start_range_m")}
    fallback = Identity(seed, n, placement, limits, robot, None, tuple(cells))
    return Results(where, "run", cells, _merged(prov, fallback), prov)


def _check_name(name: str, what: str, where: str) -> str:
    """A skill's or method's name, which is also a folder under ``cells/``: one plain part."""
    if not name or "/" in name or "\\" in name or name.startswith("."):
        raise ResultsFolderError(f"{where}: {name!r} is not a {what} name")
    return name


def _benchmark_cells(folder: Path, where: str) -> tuple[list[tuple[str, str]], int, dict[str, Any] | None]:
    if (folder / BENCHMARK_JSON).is_file():
        data = _mapping(read_json(folder / BENCHMARK_JSON, where, max_bytes=MAX_RESULTS_BYTES,
                                  error=ResultsFolderError), "the file", f"{where}: {BENCHMARK_JSON}")
        src = f"{where}: {BENCHMARK_JSON}"
        fields = Fields(data, src, error=ResultsFolderError)
        fields.string("schema", choices=(BENCHMARK_SCHEMA,))
        skills = [_check_name(x, "skill", src) for x in fields.strings("skills")]
        methods = [_check_name(x, "method", src) for x in fields.strings("methods")]
        n = fields.number("n_scenes", integer=True, minimum=1)
        return [(s, m) for s in skills for m in methods], n, _provenance(data, src)
    try:  # a benchmark of a release before benchmark.json: its table names the cells
        text = (folder / BENCHMARK_CSV).read_text(encoding="utf-8")
        rows = list(csv.DictReader(io.StringIO(text)))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ResultsFolderError(f"{where}: {BENCHMARK_CSV} cannot be read: {exc}") from None
    if not rows or not {"skill", "method", "scenes"} <= set(rows[0]):
        raise ResultsFolderError(f"{where}: {BENCHMARK_CSV} has no rows with the columns skill, method, scenes")
    counts = {r["scenes"] for r in rows}
    if len(counts) != 1 or not next(iter(counts)).isdigit() or int(next(iter(counts))) < 1:
        raise ResultsFolderError(f"{where}: {BENCHMARK_CSV}: the column 'scenes' must hold one whole number >= 1, "
                                 f"got {', '.join(sorted(counts))}")
    for r in rows:
        for key in ("skill", "method"):
            _check_name(r[key] or "", key, f"{where}: {BENCHMARK_CSV}")
    return [(r["skill"], r["method"]) for r in rows], int(counts.pop()), None


def _read_benchmark(folder: Path, where: str) -> Results:
    pairs, n, prov = _benchmark_cells(folder, where)
    seeds: set[int] = set()
    cells = {(s, m): _cell(folder, f"{CELLS_DIR}/{s}/{m}/", n, where, seeds) for s, m in pairs}
    seed, limits, robot = _scenes_identity(cells, seeds, where)
    fallback = Identity(seed, n, None, limits, robot, None, tuple(pairs))
    return Results(where, "benchmark", cells, _merged(prov, fallback), prov)


def _merged(prov: Mapping[str, Any] | None, fallback: Identity) -> Identity:
    """The provenance's identity, with what the scene files record where the provenance says nothing."""
    if prov is None:
        return fallback
    recorded = Identity.of(prov, fallback.cells)
    return Identity(*(fallback_value if value is None else value for value, fallback_value in
                      zip((recorded.seed, recorded.n_scenes, recorded.placement, recorded.limits, recorded.robot,
                           recorded.robot_sha256), (fallback.seed, fallback.n_scenes, fallback.placement,
                                                    fallback.limits, fallback.robot, fallback.robot_sha256))),
                    fallback.cells)


def read_results(folder: str | Path, role: str = "results") -> Results:
    """The results in a run or benchmark folder (see the module doc); ``role`` names it in messages (``"OLD"``).

    Raises:
        ResultsFolderError: not a folder, neither a run's nor a benchmark's output, or a file in it
            missing or malformed (the message names the file and the field).
    """
    folder = Path(folder)
    where = f"{role} {folder}"
    if not folder.is_dir():
        raise ResultsFolderError(f"{where} is not a folder" if folder.exists() else f"{where} does not exist")
    if (folder / RUN_JSON).is_file():
        return _read_run(folder, where)
    if (folder / BENCHMARK_JSON).is_file() or (folder / BENCHMARK_CSV).is_file():
        return _read_benchmark(folder, where)
    raise ResultsFolderError(f"{where} is neither a run folder (no {RUN_JSON}, see mccb run) nor a benchmark "
                             f"folder (no {BENCHMARK_JSON} or {BENCHMARK_CSV}, see mccb benchmark sim)")


# ----------------------------------------------------------------------------- comparable?
def _names(pairs: Iterable[tuple[str, str]], i: int) -> list[str]:
    return list(dict.fromkeys(p[i] for p in pairs))


def _fields_differ(name: str, old: Mapping[str, Any], new: Mapping[str, Any]) -> str | None:
    keys = [k for k in dict.fromkeys([*old, *new]) if old.get(k) != new.get(k) and k in old and k in new]
    if not keys:
        return None
    return f"{name} " + ", ".join(f"{k} {old[k]!r} vs {new[k]!r}" for k in keys)


def differences(old: Identity, new: Identity) -> tuple[list[str], list[str]]:
    """``(differences, notes)``: what makes ``old``'s and ``new``'s scenes differ, each named, and what
    could not be compared because one of them did not record it."""
    diffs, notes = [], []
    for label, a, b in (("seed", old.seed, new.seed), ("scene count", old.n_scenes, new.n_scenes)):
        if a is not None and b is not None and a != b:
            diffs.append(f"{label} {a} vs {b}")
    for label, a, b in (("placement", old.placement, new.placement), ("limits", old.limits, new.limits)):
        if a is None or b is None:
            notes.append(f"the {label} of {'OLD' if a is None else 'NEW'} is not recorded; not compared")
            continue
        text = _fields_differ(label, a, b)
        if text:
            diffs.append(text)
        one_only = [f"{k} ({'OLD' if k in a else 'NEW'} only)" for k in dict.fromkeys([*a, *b]) if (k in a) != (k in b)]
        if one_only:  # a field of a newer release (a check's limit added since): its check is compared as any
            notes.append(f"{label} recorded by one of them only: {', '.join(one_only)}")
    if old.robot is not None and new.robot is not None and old.robot != new.robot:
        diffs.append(f"robot {old.robot} vs {new.robot}")
    elif old.robot_sha256 is None or new.robot_sha256 is None:
        notes.append(f"the robot model files of {'OLD' if old.robot_sha256 is None else 'NEW'} are not "
                     "recorded; the robot compared by its adapter's name")
    elif old.robot_sha256 != new.robot_sha256:
        diffs.append(f"robot model files (SHA-256) {old.robot_sha256[:12]} vs {new.robot_sha256[:12]}")
    for label, i in (("skills", 0), ("methods", 1)):
        a, b = _names(old.cells, i), _names(new.cells, i)
        if set(a) != set(b):
            diffs.append(f"{label} {', '.join(a)} vs {', '.join(b)}")
    if not diffs and set(old.cells) != set(new.cells):
        only = sorted(set(old.cells) ^ set(new.cells))
        diffs.append("cells " + ", ".join(f"{s}/{m}" for s, m in only) + " in one only")
    return diffs, notes


def same_layout(a: Any, b: Any, tol: float = LAYOUT_TOLERANCE_M) -> bool:
    """Whether two scene layouts (the reports' ``layout``) are the same, numbers within ``tol``."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_layout(a[k], b[k], tol) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_layout(x, y, tol) for x, y in zip(a, b))
    na, nb = _number(a), _number(b)
    if na is not None and nb is not None and not isinstance(a, bool) and not isinstance(b, bool):
        return abs(na - nb) <= tol
    return a == b


def _same_scenes(a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]]) -> bool:
    return len(a) == len(b) and all(same_layout(x.get("layout"), y.get("layout")) for x, y in zip(a, b))


# ----------------------------------------------------------------------------- summaries
def _order(names: Iterable[str]) -> list[str]:
    """Check names in the registry's order, then any it does not hold by name (as :func:`failure_counts`)."""
    order = {n: i for i, n in enumerate(CHECKS)}
    return sorted(set(names), key=lambda n: (order.get(n, len(order)), n))


def _number(value: Any) -> float | None:
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, (int, float)) and math.isfinite(value):
        return float(value)
    return None


def _worst(rows: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """The row of the scene where a check did worst (see the module doc)."""
    failed = [r for r in rows if r["passed"] is False]
    pool = failed or list(rows)

    def badness(r: Mapping[str, Any]) -> float:
        v, lim = _number(r.get("value")), _number(r.get("limit"))
        if v is None:  # no value: a diverged rollout (failed), or a yes/no figure
            return math.inf if r["passed"] is False else -math.inf
        if lim is None:
            return v
        return abs(v - lim) if failed else -abs(v - lim)

    return max(pool, key=badness)


@dataclass(frozen=True)
class CellSummary:
    """One cell's scenes: success and via-hit rates, each check's worst row and the scenes it failed in."""

    n: int
    passed: tuple[bool, ...]
    via_hit_rate: float | None
    worst: Mapping[str, Mapping[str, Any]]
    failed_in: Mapping[str, int]

    @property
    def success_rate(self) -> float:
        return sum(self.passed) / self.n if self.n else 0.0

    @classmethod
    def of(cls, reports: Sequence[Mapping[str, Any]]) -> "CellSummary":
        rows: dict[str, list[Mapping[str, Any]]] = {}
        for r in reports:
            for c in checks_of(dict(r)):
                if c["counts"]:
                    rows.setdefault(str(c["name"]), []).append(c)
        hits = [bool(v["hit"]) for r in reports for v in r.get("via_points", [])]
        return cls(len(reports), tuple(bool(r["success"]) for r in reports),
                   sum(hits) / len(hits) if hits else None,
                   {name: _worst(rows[name]) for name in _order(rows)},
                   dict(failure_counts(dict(r) for r in reports)))


def _rate(x: float | None) -> str:
    return "-" if x is None else f"{x:.0%}"


@dataclass(frozen=True)
class CellComparison:
    """One (skill, method) in OLD and NEW, and whether it regressed.

    Attributes:
        now_failing: the scenes that fail in NEW and passed in OLD (the same scenes), or -- when
            the results are not of the same scenes -- every scene that fails in NEW.
        now_passing: the scenes that pass in NEW and failed in OLD (the same scenes only).
    """

    skill: str
    method: str
    old: CellSummary
    new: CellSummary
    new_reports: Sequence[Mapping[str, Any]]
    same_scenes: bool
    now_failing: tuple[int, ...]
    now_passing: tuple[int, ...]

    @property
    def regressed(self) -> bool:
        if self.same_scenes:
            return bool(self.now_failing)
        return self.new.success_rate < self.old.success_rate

    def table(self) -> str:
        """The cell's table: success rate, via-hit rate and each check's worst value, OLD and NEW."""
        def cell(s: CellSummary, name: str) -> str:
            row = s.worst.get(name)
            if row is None:
                return "not checked"
            text = format_value(row.get("value"), name)
            k = s.failed_in.get(name, 0)
            return f"{text} ({k} failed)" if k else text

        rows = [("success rate", _rate(self.old.success_rate), _rate(self.new.success_rate)),
                ("via-hit rate", _rate(self.old.via_hit_rate), _rate(self.new.via_hit_rate))]
        rows += [(name, cell(self.old, name), cell(self.new, name))
                 for name in _order([*self.old.worst, *self.new.worst])]
        verdict = "REGRESSED" if self.regressed else "no regression"
        scenes = f"{self.new.n} scenes" if self.old.n == self.new.n else f"{self.old.n} and {self.new.n} scenes"
        how = "" if self.same_scenes else " (not the same scenes: compared by success rate)"
        head = f"{self.skill} / {self.method}: {scenes}, {verdict}{how}"
        return head + "\n\n" + markdown_table(("", "OLD", "NEW"), rows, align=("---", "---:", "---:"))

    def regression(self) -> str:
        """What regressed, one line per scene that now fails with its failed checks (empty when nothing did)."""
        if not self.regressed:
            return ""
        how = "passed in OLD and fail in NEW" if self.same_scenes else "fail in NEW"
        lines = [f"{self.skill}/{self.method}: success rate {_rate(self.old.success_rate)} -> "
                 f"{_rate(self.new.success_rate)}; scenes that {how}:"]
        for k in self.now_failing:
            failed = format_failed(dict(self.new_reports[k]), indent="").splitlines()
            lines.append(f"  {Path(scene_files(k)['json']).stem}: " + "; ".join(f.strip() for f in failed))
        return "\n".join(lines)


@dataclass(frozen=True)
class Comparison:
    """OLD against NEW: the cells compared, and what differed between the two results.

    Attributes:
        cells: the (skill, method) cells both hold.
        differences: what makes their scenes differ (empty when they are the same scenes).
        notes: what could not be compared (not recorded by one of them), and the code each ran.
    """

    cells: tuple[CellComparison, ...]
    differences: tuple[str, ...] = ()
    notes: tuple[str, ...] = field(default=())

    @property
    def regressed(self) -> tuple[CellComparison, ...]:
        """The cells that regressed."""
        return tuple(c for c in self.cells if c.regressed)

    @property
    def exit_code(self) -> int:
        """0 when nothing regressed, 1 when a cell did."""
        return 1 if self.regressed else 0

    @property
    def message(self) -> str:
        """The regressions, each naming the scenes that now fail and their failed checks (empty when none)."""
        return "\n".join(c.regression() for c in self.regressed)

    def summary(self) -> str:
        """One line: how many cells were compared and which regressed."""
        if self.regressed:
            names = ", ".join(f"{c.skill}/{c.method}" for c in self.regressed)
            return f"REGRESSION: task success dropped in {len(self.regressed)} of {len(self.cells)} " \
                   f"(skill, method): {names}"
        better = [f"{c.skill}/{c.method}" for c in self.cells if c.now_passing]
        return f"no regression in {len(self.cells)} (skill, method)" + (
            f"; scenes that failed in OLD pass in NEW in {', '.join(better)}" if better else "")

    def text(self) -> str:
        """Everything for a person: the notes, each cell's table, the regressions and the summary."""
        parts = [f"note: {n}" for n in self.notes]
        if self.differences:
            parts.append("compared anyway (--allow-different), though they differ: " + "; ".join(self.differences))
        parts += [c.table() for c in self.cells]
        if self.regressed:
            parts.append(self.message)
        parts.append(self.summary())
        return "\n\n".join(parts)


def _flat(data: Any, prefix: str) -> dict[str, Any]:
    if not isinstance(data, Mapping):
        return {prefix: data}
    out: dict[str, Any] = {}
    for k, v in data.items():
        out.update(_flat(v, f"{prefix} {k}" if prefix else str(k)))
    return out


def _provenance_notes(old: Results, new: Results) -> list[str]:
    """What else differs between the two, for the record: the code each ran and the data it learned from."""
    if not old.provenance or not new.provenance:
        return []

    def code(p: Mapping[str, Any]) -> dict[str, Any]:
        env = p.get("environment") or {}
        git = env.get("git") if isinstance(env.get("git"), Mapping) else {}
        out = {"mccb": env.get("mccb"), "mccb commit": str(git.get("commit") or "")[:12] or None}
        out.update(env.get("packages") if isinstance(env.get("packages"), Mapping) else {})
        return out

    def data(p: Mapping[str, Any]) -> dict[str, Any]:
        flat = _flat(p.get("data") or {}, "")
        return {k: (v[:12] if k.endswith("sha256") and isinstance(v, str) else v) for k, v in flat.items()}

    notes = []
    for what, get in (("code", code), ("data", data)):
        a, b = get(old.provenance), get(new.provenance)
        changed = [f"{k} {a.get(k) or '?'} vs {b.get(k) or '?'}" for k in dict.fromkeys([*a, *b])
                   if a.get(k) != b.get(k)]
        if changed:
            notes.append(f"the {what} differs: " + "; ".join(changed))
    return notes


def compare(old: Results, new: Results, *, allow_different: bool = False) -> Comparison:
    """Compare ``new`` with ``old`` (see the module doc).

    Raises:
        NotComparableError: they are not of the same scenes, limits, robot, skills and methods (each
            difference named), unless ``allow_different``; or they have no cell in common.
    """
    diffs, notes = differences(old.identity, new.identity)
    # what changes the scenes of a cell both hold (other skills or methods beside it do not)
    scene_diffs = differences(replace(old.identity, cells=()), replace(new.identity, cells=()))[0]
    if diffs and not allow_different:
        raise NotComparableError(f"{old.where} and {new.where} are not comparable: {'; '.join(diffs)} "
                                 "(--allow-different compares them anyway)")
    common = [p for p in old.cells if p in new.cells]
    if not common:
        raise NotComparableError(f"{old.where} and {new.where} have no skill and method in common")
    cells = []
    for skill, method in common:
        a, b = old.cells[(skill, method)], new.cells[(skill, method)]
        sa, sb = CellSummary.of(a), CellSummary.of(b)
        same = not scene_diffs and _same_scenes(a, b)
        if not scene_diffs and not same:
            notes.append(f"{skill}/{method}: the scenes are laid out differently (demonstrations from another "
                         "file lay the nominal scene out where they show it): compared by success rate")
        if same:
            failing = tuple(k for k, (x, y) in enumerate(zip(sa.passed, sb.passed)) if x and not y)
            passing = tuple(k for k, (x, y) in enumerate(zip(sa.passed, sb.passed)) if y and not x)
        else:
            failing, passing = tuple(k for k, y in enumerate(sb.passed) if not y), ()
        cells.append(CellComparison(skill, method, sa, sb, b, same, failing, passing))
    return Comparison(tuple(cells), tuple(diffs), tuple(notes + _provenance_notes(old, new)))
