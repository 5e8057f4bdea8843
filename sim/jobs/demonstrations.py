"""Where a skill's demonstrations come from, and what they say about its scenes.

:func:`load_demonstrations` returns a :class:`DemonstrationSet`: the raw
demonstrations (skill frame, metres), their duration, the via nodes the skill
is learned and reproduced with, and the nominal scene layout around which new
scenes are drawn. Sources:

* ``None`` -- the embedded default demonstrations, recorded by
  :class:`sim.jobs.demonstrator.Demonstrator` (``scripts/make_demos.py``) and
  shipped in the package as ``sim/data/<skill>_demos.mat``;
* a RAIL-format ``.mat`` file (the paper's recordings among them: picking in
  the Panda base frame, pressing and pushing in the object's frame, which
  the skill's task frame maps into the arm's workspace);
* a ``.npz`` written by :meth:`Demonstrations.save_npz` (``positions`` (N, T, 3), ``times``
  (N, T)), or one array per demonstration for any lengths (:data:`NPZ_ENTRIES`).

Via nodes (of :data:`N_NODES`): the file's own ``via_nodes`` entry if it has
one, else what the skill class finds in the demonstrations' mean path
(:meth:`SkillLayout.infer_via_nodes`: the paper's picking nodes 31 and 64, for
pressing the node where the first press bottoms out, for pushing the node
where the mean path has come down behind the lid); a skill that cannot find
them says so.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
from scipy.io import loadmat

from mccb.datasets import load_rail
from mccb.ensemble import MIN_DEMONSTRATIONS as ENSEMBLE_MINIMUM
from mccb.files import NpzArchive
from mccb.preprocessing import preprocess
from mccb.validation import check_duration
from sim.exceptions import InvalidLayoutError, SimInputError
from sim.skills import N_NODES, SkillLayout, layout_class

__all__ = ["DemonstrationSet", "load_demonstrations", "embedded_path", "N_NODES", "infer_via_nodes",
           "MIN_DEMONSTRATIONS", "ENSEMBLE_DEMONSTRATIONS"]

#: Fewest demonstrations a skill is learned from. Measured on the embedded skills (4 new scenes each,
#: the default method): 2 demonstrations passed 25-75 % of the scenes (plans into the props at up to
#: 366 N), 3 passed 50-75 %, 4 passed 75-100 %, 6 pass every scene.
MIN_DEMONSTRATIONS = 3
#: Fewest demonstrations for the default method's leave-one-out ensemble (:mod:`mccb.ensemble`); with
#: fewer, it is the paper's single model, and ``mccb run`` says so.
ENSEMBLE_DEMONSTRATIONS = ENSEMBLE_MINIMUM


@dataclass
class DemonstrationSet:
    """Demonstrations of one skill and what the job needs to know about them.

    Attributes:
        skill: The skill name.
        raw: N arrays (T_i, 3), skill frame (m).
        D: (N, 100, 3) the same preprocessed as in the paper (:func:`mccb.preprocess`).
        duration: Mean demonstration duration (s).
        via_nodes: Via nodes of the learned skill (of :data:`N_NODES`).
        layout: Nominal scene: the skill's default for the embedded data, else
            laid out from the demonstrations' mean path.
        source: Where they came from (a path, or ``"embedded"``).
    """

    skill: str
    raw: list[np.ndarray]
    D: np.ndarray
    duration: float
    via_nodes: list[int]
    layout: SkillLayout
    source: str
    extra: dict = field(default_factory=dict)


def embedded_path(skill: str) -> Path:
    """Path of the embedded demonstrations of ``skill`` (inside the installed package)."""
    layout_class(skill)
    local = Path(__file__).resolve().parents[1] / "data" / f"{skill}_demos.mat"
    try:
        candidate = Path(str(resources.files("sim") / "data" / f"{skill}_demos.mat"))
    except (ModuleNotFoundError, TypeError):  # pragma: no cover
        candidate = local
    return candidate if candidate.is_file() else local


def _read(path: Path) -> tuple[list[np.ndarray], list[np.ndarray], list[int] | None]:
    """Positions, times and optional via nodes from a .mat (RAIL) or .npz file."""
    if not path.is_file():
        raise SimInputError(f"demonstrations file not found: {path}")
    if path.suffix.lower() == ".npz":
        return _read_npz(path)
    positions, times = load_rail(path, return_time=True)
    via = None
    try:
        m = loadmat(path, variable_names=["via_nodes"])
    except Exception:  # noqa: BLE001 - the optional entry; load_rail already validated the file
        m = {}
    if "via_nodes" in m:
        via = _whole_nodes(m["via_nodes"], path)
    return positions, times, via


#: The entries a demonstrations ``.npz`` may hold: ``positions`` (N, T, 3) and ``times`` (N, T) for
#: demonstrations of one length, or ``positions_<j>`` (T_j, 3) and ``times_<j>`` (T_j,) per demonstration
#: (j = 0 .. N-1) for any lengths; ``via_nodes`` and ``skill`` optional.
NPZ_ENTRIES = re.compile(r"(positions|times)(_\d{1,4})?|via_nodes|skill")


def _read_npz(path: Path) -> tuple[list[np.ndarray], list[np.ndarray], list[int] | None]:
    """Positions, times and via nodes of a demonstrations ``.npz`` (see :data:`NPZ_ENTRIES`), checked."""
    where = f"demonstrations file {path}"
    with NpzArchive(path, where, lambda name: NPZ_ENTRIES.fullmatch(name) is not None, error=SimInputError) as z:
        names = set(z.headers)
        if {"positions", "times"} <= names:
            pos, times = z.read("positions"), z.read("times")
            if pos.ndim != 3 or pos.shape[2:] != (3,) or times.shape != pos.shape[:2]:
                raise SimInputError(f"{where}: positions must be 3-D tool positions (N, T, 3), and times (N, T); got {pos.shape}, "
                                    f"{times.shape} (demonstrations of different lengths: save positions_0, "
                                    "positions_1, ... and times_0, times_1, ..., one array each)")
            positions, stamps = list(pos), list(times)
        else:
            count = sum(1 for n in names if n.startswith("positions_"))
            expected = {f"{k}_{j}" for j in range(count) for k in ("positions", "times")}
            have = {n for n in names if n.startswith(("positions_", "times_"))}
            if not count or have != expected:
                raise SimInputError(f"{where} must hold positions (N, T, 3) and times (N, T), or positions_0 .. "
                                    f"positions_<N-1> with times_0 .. times_<N-1>; it holds {', '.join(sorted(names))}")
            positions = [z.read(f"positions_{j}") for j in range(count)]
            stamps = [z.read(f"times_{j}") for j in range(count)]
        via_raw = z.read("via_nodes") if "via_nodes" in names else None
    for j, (p, t) in enumerate(zip(positions, stamps)):
        demo = f"{where}: demonstration {j + 1}"
        if p.ndim != 2 or p.shape[1:] != (3,) or t.shape != p.shape[:1]:
            raise SimInputError(f"{demo} must be 3-D tool positions (T, 3) with times (T,); got {p.shape} and {t.shape}")
        for name, a in (("positions", p), ("times", t)):
            if a.dtype.kind not in "iuf":
                raise SimInputError(f"{demo}: {name} must be numbers, got {a.dtype}")
            bad = np.argwhere(~np.isfinite(a))
            if len(bad):
                raise SimInputError(f"{demo}: {name} holds NaN or inf (first at sample {int(bad[0][0]) + 1}, "
                                    "counting from 1)")
        if len(t) < 2 or np.any(np.diff(t) <= 0):
            raise SimInputError(f"{demo}: its times must increase from sample to sample")
        check_duration(float(t[-1] - t[0]), demo, error=SimInputError)
    return ([np.asarray(p, float) for p in positions], [np.asarray(t, float) for t in stamps],
            None if via_raw is None else _whole_nodes(via_raw, path))


def _whole_nodes(values, path: Path) -> list[int]:
    """Via nodes stored in a file: whole numbers, never silently truncated (31.7 is not node 31)."""
    v = np.ravel(np.asarray(values))
    if v.dtype.kind not in "iuf" or not np.all(np.isfinite(v)) or np.any(v != np.round(v)):
        raise SimInputError(f"{path}: via_nodes must be whole node indices, got {v.tolist()}")
    return [int(x) for x in v]


def infer_via_nodes(skill: str, D: np.ndarray) -> list[int]:
    """The via nodes for preprocessed demonstrations D (N, 100, 3) without a ``via_nodes``
    entry: the skill class's :meth:`~sim.skills.base.SkillLayout.infer_via_nodes` of their mean."""
    return layout_class(skill).infer_via_nodes(np.asarray(D, float).mean(axis=0))


def load_demonstrations(skill: str, path: str | Path | None = None) -> DemonstrationSet:
    """Load a skill's demonstrations (see the module doc).

    Raises:
        SimInputError: an unknown skill (the message lists the valid ones),
            a missing or malformed file, demonstrations that are not 3-D, or
            demonstrations whose scene cannot be laid out in the arm's
            workspace (the message names the point).
    """
    cls = layout_class(skill)
    source = "embedded" if path is None else str(path)
    file = embedded_path(skill) if path is None else Path(path)
    if path is None and not file.is_file():
        raise SimInputError(f"the embedded {skill} demonstrations are missing ({file}); reinstall mccb or "
                                "regenerate them with scripts/make_demos.py")
    positions, times, via = _read(file)
    dims = {p.shape[1] for p in positions}
    if dims != {3}:
        raise SimInputError(f"{file}: {skill} demonstrations must be 3-D tool positions, got dimension "
                                f"{sorted(dims)}")
    if len(positions) < MIN_DEMONSTRATIONS:
        raise SimInputError(f"{file}: {len(positions)} demonstration(s); a skill needs at least {MIN_DEMONSTRATIONS} "
                            f"(the default method's leave-one-out ensemble {ENSEMBLE_DEMONSTRATIONS}): with two, the "
                            "learned plans drove the tool into the props at up to 366 N")
    duration = float(np.mean([t[-1] - t[0] for t in times]))
    D = preprocess(positions, n_nodes=N_NODES, align=True, smooth=True)
    if via is None:
        via = infer_via_nodes(skill, D)
    if any(not 0 < v < N_NODES - 1 for v in via):
        raise SimInputError(f"{file}: via nodes {via} must lie strictly inside [0, {N_NODES - 1}]")
    expected = cls.n_via
    if len(via) != expected:
        raise SimInputError(f"{file}: {skill} needs {expected} via node(s), the file gives {via}")
    if path is None:
        layout = cls()
    else:
        mean = D.mean(axis=0)
        try:
            layout = cls.from_trajectory(mean, via)
        except InvalidLayoutError as exc:
            raise SimInputError(
                f"{file}: the demonstrations' {skill} scene does not fit the arm's workspace: {exc}"
            ) from exc
    return DemonstrationSet(skill, positions, D, duration, list(via), layout, source)

