"""``mccb compare OLD NEW``: has task success regressed between two runs or two benchmarks?

Reads two result folders (``mccb run``'s or ``mccb benchmark sim``'s), checks that they are of
the same scenes, limits, robot, skills and methods, and prints a table per (skill, method) of
the success rate, the via-hit rate and each check's worst value in OLD and NEW, then the
regressions (:mod:`sim.report.compare`). Exit 0 when nothing regressed, 1 when a scene that
passed in OLD fails in NEW (each named with its failed checks), 2 when the folders are not
comparable (each difference named) or not results at all.
"""

from __future__ import annotations

import argparse

from mccb.cli import echo

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]

HELP = "compare two runs or benchmarks: exit 1 when task success regressed"
DESCRIPTION = ("Compare the results in two folders written by mccb run (or two by mccb benchmark sim): a table per "
               "skill and method of success rate, via-hit rate and each check's worst value, OLD and NEW. With the "
               "same seed the scenes are the same, so a scene that passed in OLD and fails in NEW is a regression. "
               "Exit 0 when nothing regressed, 1 when task success dropped (naming the skill, method, the scenes "
               "that now fail and their failed checks), 2 when the two are not comparable (another seed, scene "
               "count, placement, limits, robot, skills or methods, each named) unless --allow-different, or when "
               "a folder is not a run or benchmark output.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("old", metavar="OLD", help="the earlier result folder (the baseline)")
    p.add_argument("new", metavar="NEW", help="the later result folder")
    p.add_argument("--allow-different", action="store_true",
                   help="compare even when the seed, scene count, limits, robot or skills differ (then a (skill, "
                        "method) regressed when its success rate dropped)")


def run(args: argparse.Namespace) -> int:
    from sim.report.compare import compare, read_results  # deferred: mccb --help stays fast (no MuJoCo)

    old, new = read_results(args.old, "OLD"), read_results(args.new, "NEW")
    comparison = compare(old, new, allow_different=args.allow_different)
    echo(comparison.text())
    return comparison.exit_code
