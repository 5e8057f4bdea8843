"""Option builders shared by every command: the same name, type, check and message everywhere.

Each ``add_*`` adds one option (or a pair) to an :class:`argparse.ArgumentParser`;
the ``*_type`` helpers are argparse ``type=`` callables that reject a bad value at
parse time, so the error names the option and nothing is written.

>>> import argparse
>>> from mccb.cli import Parser
>>> p = Parser(prog="demo")
>>> add_via_nodes(p)
>>> p.parse_args(["--via-nodes", "31,64"]).via_nodes
[31, 64]
"""

from __future__ import annotations

import argparse
import math
import os
from typing import Callable, Sequence

__all__ = ["positive_int", "nonnegative_int", "positive_float", "comma_list", "via_nodes_type",
           "add_out", "add_rail_dir", "add_workers", "add_seed", "add_via_nodes", "add_list", "cap_workers"]


def _int(text: str) -> int:
    try:
        value = float(text) if any(c in text for c in ".eE") else int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if isinstance(value, float):
        if not math.isfinite(value) or value != int(value):
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}")
        value = int(value)
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer of at least 1, got {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    """An integer >= 0 (seeds)."""
    value = _int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer of at least 0, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def comma_list(choices: Sequence[str] | Callable[[], Sequence[str]] | None = None,
               what: str = "item") -> Callable[[str], list[str]]:
    """A ``type=`` for ``a,b,c``: non-empty, no repeats, each one of ``choices`` (if given)."""

    def parse(text: str) -> list[str]:
        items = [s.strip() for s in text.split(",") if s.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"give at least one {what}")
        allowed = list(choices() if callable(choices) else choices) if choices is not None else None
        if allowed is not None:
            bad = [s for s in items if s not in allowed]
            if bad:
                raise argparse.ArgumentTypeError(f"unknown {what}(s) {', '.join(bad)}; choose from "
                                                 f"{', '.join(allowed)}")
        repeated = sorted({s for s in items if items.count(s) > 1})
        if repeated:
            raise argparse.ArgumentTypeError(f"{what}(s) given twice: {', '.join(repeated)}")
        return items

    return parse


def via_nodes_type(text: str) -> list[int]:
    """Comma-separated node indices (integers >= 0), e.g. ``31,64``."""
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if not parts:
        raise argparse.ArgumentTypeError("via nodes must be comma-separated integers, got nothing")
    try:
        nodes = [int(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"via nodes must be comma-separated integers, got {text!r}") from None
    negative = [n for n in nodes if n < 0]
    if negative:
        raise argparse.ArgumentTypeError(f"via nodes are node indices (0 or more), got {text!r}")
    return nodes


def add_out(parser: argparse.ArgumentParser, *, required: bool = True, default: str | None = None,
            metavar: str = "DIR", help: str = "output folder (created if missing)",
            force_help: str = "replace the files of an earlier run in --out (and only those)") -> None:
    """``--out`` and ``--force``."""
    parser.add_argument("--out", required=required, default=default, metavar=metavar, help=help)
    parser.add_argument("--force", action="store_true", help=force_help)


def add_rail_dir(parser: argparse.ArgumentParser) -> None:
    """``--rail-dir``: the folder of the RAIL recordings."""
    from mccb.datasets import RAIL_DIR_ENV, RAIL_SKILLS  # deferred: mccb --help stays fast (no numpy)

    parser.add_argument("--rail-dir", metavar="DIR", default=None,
                        help=f"folder holding subject_5_{{{','.join(RAIL_SKILLS)}}}.mat (default: ${RAIL_DIR_ENV}, "
                        "else ../shared/data/rail beside the project)")


def add_workers(parser: argparse.ArgumentParser, default: int | None = None, unit: str = "task") -> None:
    """``--workers N`` (>= 1); commands cap it at the number of tasks (:func:`cap_workers`)."""
    shown = "min(2, CPU count)" if default is None else str(default)
    parser.add_argument("--workers", type=positive_int, default=default, metavar="N",
                        help=f"worker processes, one {unit} each, never more than there are (default {shown}); "
                        "results are identical for any N")


def cap_workers(workers: int | None, n_tasks: int, default: int = 2) -> int:
    """``workers`` (or ``default``), at most ``n_tasks`` and at least 1.

    >>> cap_workers(1000, 1)
    1
    """
    if workers is None:
        workers = min(default, os.cpu_count() or 1)
    return max(1, min(int(workers), int(n_tasks)))


def add_seed(parser: argparse.ArgumentParser, help: str = "random seed (default 0)") -> None:
    """``--seed`` (an integer >= 0, checked when parsing)."""
    parser.add_argument("--seed", type=nonnegative_int, default=0, metavar="N", help=help)


def add_via_nodes(parser: argparse.ArgumentParser, help: str = "via node indices, e.g. 31,64",
                  default: list[int] | None = None) -> None:
    """``--via-nodes N,M`` (a value starting with ``-`` is taken as the value, then rejected)."""
    action = parser.add_argument("--via-nodes", type=via_nodes_type, default=default, metavar="N,M", help=help)
    action.dash_values = True  # type: ignore[attr-defined]  # read by mccb.cli.Parser


def add_list(parser: argparse.ArgumentParser, flag: str, choices: Sequence[str] | Callable[[], Sequence[str]],
             what: str, default: Sequence[str] | None = None, help: str = "") -> None:
    """A comma-list option (``--skills a,b``) checked against ``choices`` when parsing."""
    names = list(choices() if callable(choices) else choices)
    shown = ",".join(default) if default is not None else ",".join(names)
    action = parser.add_argument(flag, type=comma_list(names, what), default=list(default or names),
                                 metavar="LIST", help=f"{help or 'comma-separated ' + what + 's'}: "
                                 f"any of {','.join(names)} (default {shown})")
    action.dash_values = True  # type: ignore[attr-defined]
