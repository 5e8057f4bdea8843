"""The simulator's commands through ``mccb``: ``mccb sim track|demonstrate``, ``mccb run``, ``mccb benchmark sim``.

The commands live in :mod:`sim.commands` and reach ``mccb`` through the ``mccb.commands``
entry points; :func:`main` is ``mccb.cli.main`` (the arguments *include* the command
word, e.g. ``["sim", "track", "x.npy", "--skill", "picking"]``), kept for scripts.

Example::

    mccb sim track reproduction.npy --skill picking --via-nodes 31,64 \\
        --video out.mp4 --report out.json --camera side
    mccb sim demonstrate pressing --out pressing_demos.mat
    mccb run picking --scenes 10 --out runs/picking
    mccb benchmark sim --scenes 10 --out bench/
"""

from __future__ import annotations

import sys
from typing import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run an ``mccb`` command; ``argv`` starts with the command word (e.g. ``"sim"``)."""
    from mccb.cli import main as mccb_main

    return mccb_main(list(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(["sim", *sys.argv[1:]]))
