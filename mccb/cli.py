"""The ``mccb`` command line.

Sub-commands of the core (``evaluate``) live in :mod:`mccb`; sub-commands that
need MuJoCo (``sim``, ``run``, ``benchmark``) are delegated to :mod:`sim.cli`,
imported only when one of them is called, so the core never imports MuJoCo.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

SIM_COMMANDS = ("sim", "run", "benchmark")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mccb",
        description="Multi-Coordinate Cost Balancing: learn point-to-point skills from demonstrations.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.add_parser("evaluate", help="reproduce the paper's experiments (Section IV)", add_help=False)
    sub.add_parser("sim", help="track a trajectory with a Panda in MuJoCo (mccb sim track --help)", add_help=False)
    sub.add_parser("run", help="demonstrate, learn, reproduce and validate a skill in the sim", add_help=False)
    sub.add_parser("benchmark", help="success-rate benchmark in the sim (mccb benchmark sim)", add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run a command with numerical libraries (BLAS, OpenMP) at one thread, as in every worker
    process (:mod:`mccb.parallel`): the same numbers, and no oversubscription, on a busy machine."""
    from mccb.parallel import single_threaded

    with single_threaded():
        return _dispatch(argv)


def _dispatch(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0
    command, rest = argv[0], argv[1:]
    if command == "evaluate":
        from mccb.evaluation.cli import main as evaluate_main

        return evaluate_main(rest)
    if command in SIM_COMMANDS:
        from sim.cli import main as sim_main

        return sim_main(argv)
    parser.print_usage(sys.stderr)
    print(f"mccb: error: unknown command {command!r}; choose from evaluate, sim, run, benchmark", file=sys.stderr)
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
