"""``mccb sim demonstrate SKILL --out FILE``: record demonstrations with the sim demonstrator."""

from __future__ import annotations

import argparse
import sys

from mccb.cli import echo
from mccb.commands import options
from mccb.output import atomic_path, check_output_file
from mccb.progress import progress
from sim.commands import add_robot, add_skill, import_simulator

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]

HELP = "record demonstrations of a skill with the sim demonstrator"
DESCRIPTION = ("Record N kinesthetic-style demonstrations of SKILL in the sim (randomised start and props, "
               "minimum-jerk motion with human-like variation, tracked by the arm) and save them in the RAIL "
               ".mat format or as .npz.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_skill(p)
    p.add_argument("--out", required=True, metavar="FILE", help="output file, .mat (RAIL format) or .npz")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    p.add_argument("--n-demos", type=options.positive_int, default=6, help="number of demonstrations (default 6)")
    options.add_seed(p)
    add_robot(p)


def run(args: argparse.Namespace) -> int:
    out = check_output_file(args.out, "--out", force=args.force, suffixes=(".mat", ".npz"))
    import_simulator()
    from sim.jobs.demonstrator import Demonstrator  # deferred: mccb --help stays fast (no MuJoCo)

    demonstrator = Demonstrator(args.skill, n_demos=args.n_demos, seed=args.seed, robot=args.robot)
    with progress(args.n_demos, f"demonstrating {args.skill}", "demo") as bar:
        demos = demonstrator.demonstrate(progress=lambda m: bar.write(m, file=sys.stderr),
                                         on_demo=lambda _j: bar.update(1))
    with atomic_path(out) as tmp:
        demos.save_mat(tmp) if out.suffix.lower() == ".mat" else demos.save_npz(tmp)
    echo(f"{args.skill}: {len(demos.positions)} demonstrations ({demos.attempts} attempts) -> {out}")
    return 0
