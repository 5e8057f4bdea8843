"""``mccb run SKILL``: the main job (demonstrations -> learned skill -> new scenes -> validation).

Writes ``skill.npz``, the videos and, last, ``report.json`` into ``--out`` (a
:class:`mccb.output.RunFolder`: locked while the run writes, an earlier run replaced
only with ``--force`` and only its own files, this run's files removed again if it
fails or is interrupted). ``--junit FILE`` writes the scenes' verdicts as JUnit XML;
``--baseline DIR`` compares the run with an earlier one (:mod:`sim.jobs.regression`) and
the exit code is then the comparison's.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mccb.commands import options
from mccb.output import check_input_file
from mccb.cli import echo
from sim.commands import (CAMERA_HELP, add_executor, add_gate, add_limits, add_robot, add_skill, check_camera,
                          executor_of, import_simulator, progress_bar, rollout_of)

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run"]

HELP = "demonstrate, learn, reproduce and validate a skill in the sim"
DESCRIPTION = ("The main job: take demonstrations of SKILL (the embedded ones by default), learn it with MCCB, "
               "reproduce it in K new randomised scenes, track each with the Panda in MuJoCo, and write "
               "report.json, skill.npz and a video into --out. Exit 0 when every scene passed its verdict, 1 when "
               "one failed (the table names the failed checks), 2 for bad input, 130 when interrupted. With "
               "--baseline DIR: 0 when no scene that passed in DIR fails now, 1 when one does (a regression).")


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
    add_gate(p)


def run(args: argparse.Namespace) -> int:
    import_simulator()
    if args.camera is not None:  # None: the skill's default_camera
        check_camera(args.camera)
    if args.demos is not None:
        check_input_file(args.demos, "--demos")
    from sim.jobs.provenance import job_provenance  # deferred: mccb --help stays fast
    from sim.jobs.regression import check_junit, gate, load_baseline, planned_identity
    from sim.jobs.run import RunConfig, run_skill, summary_table
    from sim.report.junit import SceneCases, write_junit

    config = RunConfig(args.skill, demos=args.demos, n_scenes=args.scenes, seed=args.seed, out=args.out,
                       video=args.video, force=args.force, rollout=rollout_of(args),
                       executor=executor_of(args, args.scenes))
    junit = None if args.junit is None else check_junit(args.junit, out=config.out_dir, force=args.force)
    baseline = None
    if args.baseline is not None:  # read and checked before anything runs
        planned = job_provenance(seed=config.seed, n_scenes=config.n_scenes, placement=config.placement,
                                 rollout=config.rollout)
        baseline = load_baseline(args.baseline, out=config.out_dir, planned=planned_identity(planned, [
            (args.skill, "mccb")]), allow_different=args.allow_different)
    result = run_skill(config, progress=lambda m: print(m, file=sys.stderr), bar=progress_bar(f"{args.skill}: scenes"))
    echo(summary_table(result.report))
    files = ["report.json", "skill.npz", *result.report["videos"]]
    echo(f"wrote {', '.join(str(Path(result.out) / f) for f in files)}")
    if junit is not None:
        reports = [s["report"] for s in result.report["scenes"]]
        write_junit(junit, [SceneCases(args.skill, "mccb", reports, result.scene_seconds)],
                    suite=f"mccb run {args.skill}", properties=result.report["provenance"],
                    time_s=result.report["timings_s"]["total"])
        echo(f"wrote {junit}")
    echo(f"report: {result.html}")
    if baseline is not None:
        comparison = gate(baseline, result.out, allow_different=args.allow_different)
        echo(comparison.text())
        return comparison.exit_code  # 1: a scene that passed in the baseline fails now
    return 0 if result.success_rate == 1.0 else 1  # a failed verdict in any scene
