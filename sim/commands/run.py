"""``mccb run SKILL``: the main job (demonstrations -> learned skill -> new scenes -> validation).

Writes ``skill.npz``, the videos and, last, ``report.json`` into ``--out`` (a
:class:`mccb.output.RunFolder`: locked while the run writes, an earlier run replaced
only with ``--force`` and only its own files, this run's files removed again if it
fails or is interrupted).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mccb.commands import options
from mccb.output import check_input_file
from mccb.cli import echo
from sim.commands import (CAMERA_HELP, add_executor, add_limits, add_robot, add_skill, check_camera, executor_of,
                          import_simulator, progress_bar, rollout_of)

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]

HELP = "demonstrate, learn, reproduce and validate a skill in the sim"
DESCRIPTION = ("The main job: take demonstrations of SKILL (the embedded ones by default), learn it with MCCB, "
               "reproduce it in K new randomised scenes, track each with the Panda in MuJoCo, and write "
               "report.json, skill.npz and a video into --out. Exit 0 when every scene passed its verdict, 1 when "
               "one failed (the table names the failed checks), 2 for bad input, 130 when interrupted.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_skill(p)
    p.add_argument("--demos", default=None, metavar="FILE",
                   help="demonstrations to learn from: RAIL .mat (e.g. ../shared/data/rail/subject_5_picking.mat) "
                        "or .npz (default: the embedded demonstrations)")
    p.add_argument("--scenes", type=options.positive_int, default=10, metavar="K", help="new scenes (default 10)")
    options.add_seed(p, help="seed of the new scenes (default 0)")
    options.add_out(p, required=False, help="output folder (default runs/SKILL)")
    p.add_argument("--video", choices=("first", "all", "none"), default="first",
                   help="which scenes to film (default: the first)")
    p.add_argument("--camera", default=None, metavar="NAME|POSE", help=CAMERA_HELP)
    add_robot(p)
    add_limits(p)
    add_executor(p)


def run(args: argparse.Namespace) -> int:
    import_simulator()
    if args.camera is not None:  # None: the skill's default_camera
        check_camera(args.camera)
    if args.demos is not None:
        check_input_file(args.demos, "--demos")
    from sim.jobs.run import RunConfig, run_skill, summary_table  # deferred: mccb --help stays fast

    config = RunConfig(args.skill, demos=args.demos, n_scenes=args.scenes, seed=args.seed, out=args.out,
                       video=args.video, force=args.force, rollout=rollout_of(args),
                       executor=executor_of(args, args.scenes))
    result = run_skill(config, progress=lambda m: print(m, file=sys.stderr), bar=progress_bar(f"{args.skill}: scenes"))
    echo(summary_table(result.report))
    files = ["report.json", "skill.npz", *result.report["videos"]]
    echo(f"wrote {', '.join(str(Path(result.out) / f) for f in files)}")
    echo(f"report: {result.html}")
    return 0 if result.success_rate == 1.0 else 1  # a failed verdict in any scene
