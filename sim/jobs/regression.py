"""A job gated on an earlier result: ``--baseline DIR`` and ``--junit FILE`` of ``mccb run`` and ``mccb benchmark sim``.

Both are checked before the job starts, so a mistake costs no simulation:
:func:`load_baseline` reads the baseline folder (:func:`sim.report.compare.read_results`) and
checks that the job about to run is of the same scenes -- the same seed, scene count,
placement, limits, robot, skills and methods (:func:`sim.report.compare.differences`) -- and
:func:`check_junit` checks the JUnit file's name and folder. After the job, the same
comparison as ``mccb compare BASELINE OUT`` (:func:`gate`) decides the exit code: 0 when no
scene that passed in the baseline fails now, 1 when one does. With the same seed the scenes
are the same, so such a scene is a regression, not another draw.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable

from mccb.output import check_output_file
from sim.exceptions import NotComparableError, SimInputError
from sim.report.compare import Comparison, Identity, Results, compare, differences, read_results

__all__ = ["load_baseline", "check_junit", "gate", "planned_identity"]

def _same_folder(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def load_baseline(path: str | os.PathLike, *, out: str | os.PathLike, planned: Identity,
                  allow_different: bool = False) -> Results:
    """The baseline's results, read before the job, once the job is known to be comparable with it.

    Args:
        path: the baseline folder (``--baseline``).
        out: the job's output folder, which must not be the baseline (``--force`` would replace it).
        planned: the job's scenes, limits, robot and cells (:meth:`Identity.of` its provenance).
        allow_different: accept a baseline of other scenes (compared by success rate).

    Raises:
        ResultsFolderError: the folder is no run or benchmark output, or a file in it is missing or malformed.
        NotComparableError: the job would run other scenes, limits or robots (each named).
    """
    if _same_folder(Path(path), Path(out)):
        raise SimInputError(f"--baseline {path} is the output folder of this run, which would replace it; "
                            "give the run another --out")
    baseline = read_results(path, "--baseline")
    diffs, _ = differences(baseline.identity, planned)
    if diffs and not allow_different:
        raise NotComparableError(f"this run would not be comparable with --baseline {path}: {'; '.join(diffs)} "
                                 "(use the baseline's settings, or --allow-different)")
    return baseline


def check_junit(path: str | os.PathLike, *, out: str | os.PathLike, force: bool = False) -> Path:
    """Check ``--junit FILE`` before the job: an ``.xml`` name whose folder exists or is the job's output folder."""
    p = Path(path).expanduser()
    if p.suffix.lower() != ".xml":
        raise SimInputError(f"--junit {path}: the file name must end in .xml")
    if p.parent.resolve() == Path(out).expanduser().resolve() and not p.parent.exists():
        return p  # inside the output folder the job makes
    return check_output_file(p, "--junit", force=force, suffixes=(".xml",))


def gate(baseline: Results, out: str | os.PathLike, *, allow_different: bool = False) -> Comparison:
    """Compare the job's output folder with the baseline (what ``mccb compare`` does)."""
    return compare(baseline, read_results(out, "this run"), allow_different=allow_different)


def planned_identity(provenance: dict[str, Any], cells: Iterable[tuple[str, str]]) -> Identity:
    """The identity of a job about to run, from its provenance (:func:`sim.jobs.provenance.job_provenance`)."""
    return Identity.of(provenance, tuple(cells))
