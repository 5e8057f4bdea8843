"""``mccb evaluate``, callable with the arguments after ``evaluate`` (kept for scripts and tests).

The command itself lives in :mod:`mccb.commands.evaluate`; this is ``mccb.cli.main(["evaluate", *argv])``.
"""

from __future__ import annotations

import sys
from typing import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mccb evaluate`` with the arguments after ``evaluate``; returns the exit code."""
    from mccb.cli import main as mccb_main

    return mccb_main(["evaluate", *(sys.argv[1:] if argv is None else argv)])
