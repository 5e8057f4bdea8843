"""``mccb reproduce SKILL.npz --start X,Y,Z --goal X,Y,Z [--via NODE:X,Y,Z ...] --out TRAJ.npy``.

From a saved skill (:meth:`mccb.MCCB.save`) to a trajectory, without Python: solve
eqs. (12)-(13) of the paper for a new start, goal and via points (met exactly), with
optional per-axis bounds and a largest step (eq. 13's inequalities, solved by cvxpy),
and write the ``(T, n)`` reproduction as a ``.npy`` file.

The constraints come from the command line, from a targets file (``--targets
FILE.json``), or both: a value given on the command line replaces the file's. A
targets file is a JSON object (schema :data:`TARGETS_SCHEMA`; any other key, such as
the scene a simulator drew it from, is ignored)::

    {"schema": "mccb.targets/1",
     "start": [x, y, z], "goal": [x, y, z],
     "via": [{"node": 31, "point": [x, y, z]}, ...],
     "lower": [null, null, 0.02],     # optional; null = unbounded on that axis
     "upper": [null, null, null],     # optional
     "max_step": 0.02}                # optional

Exit 0 when the trajectory is written; 2 for bad input (a malformed point, a via node
outside the skill's nodes, a missing or tampered skill file, constraints no trajectory
can meet, an output path that cannot be written), as one line ``mccb reproduce: error: ...``.
The output is checked before the solve (not a folder, not an input, an existing file
only with ``--force``) and written under a temporary name, renamed when complete.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from mccb.cli import echo
from mccb.commands import options
from mccb.exceptions import InvalidInputError
from mccb.files import Fields, numbers_field, read_json
from mccb.output import atomic_path, check_input_file, check_output_file
from mccb.validation import MAX_MAGNITUDE, MAX_NODES

__all__ = ["TARGETS_SCHEMA", "point_type", "via_type", "bound_type", "read_targets", "targets_to_json",
           "HELP", "add_arguments", "run"]

#: Schema name of a targets file (read by :func:`read_targets`, written by :func:`targets_to_json`).
TARGETS_SCHEMA = "mccb.targets/1"
#: Largest targets file read (a 100,000-node skill's via points fit in a few MiB).
MAX_TARGETS_BYTES = 16 * 1024 * 1024

HELP = "reproduce a saved skill under a new start, goal and via points, and save the trajectory"
DESCRIPTION = ("Load SKILL.npz (written by MCCB.save), solve the reproduction for --start, --goal and "
               "--via points (met exactly) with optional --lower/--upper bounds and --max-step, and write the "
               "(T, n) trajectory to --out as .npy. Constraints may come from --targets FILE.json; values on the "
               "command line replace the file's. Exit 0 written, 2 bad input.")


def _numbers(text: str, what: str, allow_inf: bool = False) -> list[float]:
    parts = [p.strip() for p in text.split(",")]
    if not text.strip() or any(not p for p in parts):
        raise argparse.ArgumentTypeError(f"{what} must be comma-separated numbers like 0.4,-0.2,0.3, got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be comma-separated numbers like 0.4,-0.2,0.3, "
                                         f"got {text!r}") from None
    bad = [p for p, v in zip(parts, values) if math.isnan(v) or (math.isinf(v) and not allow_inf)]
    if bad:
        extra = "" if not allow_inf else " (use inf or -inf for an unbounded axis)"
        raise argparse.ArgumentTypeError(f"{what} must be finite numbers, got {', '.join(bad)} in {text!r}{extra}")
    return values


def point_type(text: str) -> list[float]:
    """A point ``X,Y,Z`` (any number of finite coordinates; the skill's dimension is checked later)."""
    return _numbers(text, "a point")


def bound_type(text: str) -> list[float]:
    """A per-axis bound ``X,Y,Z``; ``inf``/``-inf`` leave an axis unbounded."""
    return _numbers(text, "a bound", allow_inf=True)


def via_type(text: str) -> tuple[int, list[float]]:
    """A via point ``NODE:X,Y,Z``, e.g. ``31:0.70,-0.05,0.16``."""
    node, sep, point = text.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"a via point is NODE:X,Y,Z (e.g. 31:0.7,-0.05,0.16), got {text!r}")
    try:
        n = int(node.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"a via point's node must be an integer, got {node!r} in {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"a via point's node is a node index (0 or more), got {n} in {text!r}")
    return n, _numbers(point, f"the via point at node {n}")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("skill", metavar="SKILL.npz",
                   help="a saved skill, as MCCB.save(...) writes it (e.g. a run's skill.npz)")
    p.add_argument("--targets", default=None, metavar="FILE.json",
                   help=f"start, goal, via points and bounds as JSON ({TARGETS_SCHEMA}; e.g. written by a "
                        "simulator's scene command); options given here replace its values")
    flags = [
        p.add_argument("--start", type=point_type, default=None, metavar="X,Y,Z", help="position of the first node"),
        p.add_argument("--goal", type=point_type, default=None, metavar="X,Y,Z", help="position of the last node"),
        p.add_argument("--via", type=via_type, action="append", default=None, metavar="NODE:X,Y,Z",
                       help="a point the trajectory passes through at node NODE (repeat for several)"),
        p.add_argument("--lower", type=bound_type, default=None, metavar="X,Y,Z",
                       help="lower bound per axis for every node (-inf: unbounded), e.g. -inf,-inf,0.02"),
        p.add_argument("--upper", type=bound_type, default=None, metavar="X,Y,Z",
                       help="upper bound per axis for every node (inf: unbounded)"),
    ]
    for action in flags:  # -0.2,0.1,0.3 is a value, not an option (mccb.cli.Parser)
        action.dash_values = True  # type: ignore[attr-defined]
    p.add_argument("--max-step", type=options.positive_float, default=None, metavar="S",
                   help="largest distance between consecutive nodes")
    options.add_out(p, metavar="TRAJ.npy", help="the trajectory to write: a (T, n) array in a .npy file",
                    force_help="replace an existing --out file")


# --------------------------------------------------------------------------- targets files
def targets_to_json(start, goal, via=(), *, lower=None, upper=None, max_step=None, **extra: Any) -> dict:
    """A targets object (:data:`TARGETS_SCHEMA`) ready for :func:`json.dumps`.

    ``via`` is ``{node: point}`` or (node, point) pairs; infinite bounds become ``null``.
    ``extra`` keys (e.g. where the targets come from) are kept as they are.

    >>> targets_to_json([0, 0], [1, 1], {5: [0.5, 0.2]}, lower=[-np.inf, 0.0])["lower"]
    [None, 0.0]
    """
    items = via.items() if isinstance(via, dict) else via

    def bound(b):
        return None if b is None else [None if not np.isfinite(v) else float(v) for v in np.asarray(b, float)]

    data = {"schema": TARGETS_SCHEMA,
            "start": np.asarray(start, float).tolist(), "goal": np.asarray(goal, float).tolist(),
            "via": [{"node": int(n), "point": np.asarray(pt, float).tolist()} for n, pt in items]}
    for key, value in (("lower", bound(lower)), ("upper", bound(upper)), ("max_step", max_step)):
        if value is not None:
            data[key] = float(value) if key == "max_step" else value
    return {**data, **{k: v for k, v in extra.items() if k not in data}}


def read_targets(path: str | Path) -> dict[str, Any]:
    """The constraints of a targets file: ``start``, ``goal``, ``via`` (list of (node, point)),
    ``lower``, ``upper`` (lists with ``-inf``/``inf`` for ``null``) and ``max_step``, each
    present only if the file has it.

    Raises:
        InvalidInputError: the file is missing, not a file, too large or nested too deep, not
            JSON, of another schema, or a field is malformed: not a list of finite real numbers,
            beyond :data:`mccb.validation.MAX_MAGNITUDE` (the message names the file and the field).
    """
    where = f"--targets {path}"
    data = read_json(path, "--targets", max_bytes=MAX_TARGETS_BYTES)
    fields = Fields(data, where, what=f"a targets object ({TARGETS_SCHEMA})")
    schema = data.get("schema")
    if schema != TARGETS_SCHEMA:
        raise InvalidInputError(f"{where} has schema {_shown(schema)}; this mccb reads {TARGETS_SCHEMA!r}")
    limit = {"minimum": -MAX_MAGNITUDE, "maximum": MAX_MAGNITUDE}
    found: dict[str, Any] = {}
    for key in ("start", "goal"):
        if key in fields:
            found[key] = fields.numbers(key, **limit)
    if "via" in fields:
        items = data["via"]
        if not isinstance(items, list):
            raise InvalidInputError(f"{where}: 'via' must be a list of {{\"node\": N, \"point\": [x, y, z]}}, "
                                    f"got {_shown(items)}")
        pairs = []
        for i, item in enumerate(items):
            if not isinstance(item, dict) or set(item) != {"node", "point"}:
                raise InvalidInputError(f"{where}: 'via[{i}]' must be {{\"node\": N, \"point\": [x, y, z]}}, "
                                        f"got {_shown(item)}")
            node = item["node"]
            if isinstance(node, bool) or not isinstance(node, int) or not 0 <= node <= MAX_NODES:
                raise InvalidInputError(f"{where}: 'via[{i}].node' must be a node index (an integer, 0 or more), "
                                        f"got {_shown(node)}")
            pairs.append((node, numbers_field(item["point"], f"via[{i}].point", where, **limit)))
        found["via"] = pairs
    for key, unbounded in (("lower", -math.inf), ("upper", math.inf)):
        if data.get(key) is not None:
            found[key] = fields.numbers(key, null=unbounded, **limit)
    if data.get("max_step") is not None:
        found["max_step"] = fields.number("max_step", above=0.0, maximum=MAX_MAGNITUDE)
    return found


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# --------------------------------------------------------------------------- the command
def _constraints(args: argparse.Namespace) -> dict[str, Any]:
    found = read_targets(args.targets) if args.targets is not None else {}
    found["_label"] = {k: f"{k!r} of {args.targets}" for k in found}  # where each value came from, for messages
    for key in ("start", "goal", "via", "lower", "upper", "max_step"):
        value = getattr(args, key)
        if value is not None:
            found[key] = value
            found["_label"][key] = f"--{key}"
    missing = [k for k in ("start", "goal") if k not in found]
    if missing:
        where = " (or in --targets)" if args.targets is None else f" (neither given nor in {args.targets})"
        raise InvalidInputError(f"give {' and '.join('--' + k for k in missing)}{where}")
    nodes = [n for n, _ in found.get("via", [])]
    twice = sorted({n for n in nodes if nodes.count(n) > 1})
    if twice:
        raise InvalidInputError(f"via node(s) given twice: {', '.join(map(str, twice))}")
    return found


def _check_dimension(found: dict[str, Any], n: int) -> None:
    """Every point and bound has the skill's dimension ``n`` (named by the option it came from)."""
    label = found["_label"]
    named = [(label["start"], found["start"]), (label["goal"], found["goal"])]
    named += [(f"the via point at node {node} ({label['via']})", p) for node, p in found.get("via", [])]
    named += [(label[k], found[k]) for k in ("lower", "upper") if k in found]
    for label, value in named:
        if len(value) != n:
            raise InvalidInputError(f"{label} has {len(value)} coordinate(s), but the skill is {n}-D; "
                                    f"give {n} comma-separated numbers")


def run(args: argparse.Namespace) -> int:
    from mccb.model import MCCB  # deferred: mccb --help stays fast (no scikit-learn)

    found = _constraints(args)  # parse everything the user gave before touching files
    skill = check_input_file(args.skill, "skill file")
    out = check_output_file(args.out, "--out", force=args.force, suffixes=(".npy",),
                            inputs=[args.skill, args.targets])
    model = MCCB.load(skill)
    T, n = model.n_nodes_, model.n_dims_
    _check_dimension(found, n)
    for node, _ in found.get("via", []):
        if not 0 <= node <= T - 1:
            raise InvalidInputError(f"via node {node} is outside this skill's nodes 0..{T - 1}")
    X = model.reproduce(found["start"], found["goal"], dict(found.get("via", [])), lower=found.get("lower"),
                        upper=found.get("upper"), max_step=found.get("max_step"))
    with atomic_path(out) as tmp:
        with open(tmp, "wb") as fh:
            np.save(fh, np.asarray(X, float), allow_pickle=False)
    points = model.constraints(found["start"], found["goal"], dict(found.get("via", [])))
    err = float(np.max(np.abs(X[points.nodes] - points.values)))
    via = ",".join(str(v) for v, _ in sorted(found.get("via", []))) or "none"
    bounded = [k for k in ("lower", "upper", "max_step") if k in found]
    echo(f"wrote {args.out}: ({T}, {n}) trajectory; via nodes {via}; largest start/goal/via error {err:.2g}"
         + (f"; with {', '.join(bounded)}" if bounded else ""))
    given, learned = sorted(n for n, _ in found.get("via", [])), sorted(int(v) for v in model.via_nodes_)
    if learned and given != learned:  # allowed (any node may be constrained), but rarely what was meant
        echo(f"mccb reproduce: note: the skill was learned with via nodes {','.join(map(str, learned))}; "
             f"these targets constrain {','.join(map(str, given)) or 'none'}", file=sys.stderr)
    return 0
