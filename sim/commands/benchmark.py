"""``mccb benchmark sim``: success rate of every method on every skill in K new scenes."""

from __future__ import annotations

import argparse
import os
import sys

from mccb.cli import echo
from mccb.commands import options
from mccb.methods import METHODS
from mccb.output import RunFolder
from mccb.progress import format_seconds, progress
from sim.commands import (add_executor, add_gate, add_limits, add_robot, executor_of, import_simulator, rollout_of,
                          skill_names)

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run", "FILES", "CELLS"]

HELP = "success rate of every method on every skill in K new scenes"
DESCRIPTION = ("For each skill and method (the five MCCB weightings, ProMP, DMP) learn from the demonstrations, "
               "reproduce in K new scenes, track in MuJoCo, and tabulate task success and via-point hits "
               "(benchmark.csv, benchmark.md, benchmark.json in --out). Exit 0 when it ran (a measurement: failed "
               "scenes are in the tables), 2 for bad input; with --baseline DIR, 1 when a scene that passed in DIR "
               "fails now.")
FILES = ("benchmark.csv", "benchmark.md", "benchmark.json", "report.html")
#: The per-cell files (scene reports, the first failing scene's video and trace, each cell's page).
CELLS = "cells/*/*/*"


def add_arguments(p: argparse.ArgumentParser) -> None:
    import_simulator()
    options.add_list(p, "--skills", skill_names(), "skill")
    options.add_list(p, "--methods", list(METHODS), "method")
    p.add_argument("--scenes", type=options.positive_int, default=10, metavar="K",
                   help="new scenes per skill (default 10)")
    options.add_seed(p, help="seed of the scenes (default 0)")
    p.add_argument("--source", choices=("embedded", "rail"), default="embedded",
                   help="demonstrations: the embedded ones, or the RAIL recordings (see --rail-dir)")
    options.add_rail_dir(p)
    add_executor(p)
    options.add_out(p, help="output folder")
    add_robot(p)
    add_limits(p)
    add_gate(p, "benchmark folder (mccb benchmark sim)")


def run(args: argparse.Namespace) -> int:
    from sim.jobs.benchmark import (BenchmarkConfig, estimate_seconds, markdown_table,  # deferred: mccb --help
                                    validate)
    from sim.jobs.benchmark import run as run_benchmark  # benchmark, then the tables and report.html
    from sim.jobs.provenance import job_provenance
    from sim.jobs.regression import check_junit, gate, load_baseline, planned_identity
    from sim.report.junit import write_junit

    n_tasks = len(args.skills) * len(args.methods) * args.scenes
    config = BenchmarkConfig(skills=args.skills, methods=args.methods, n_scenes=args.scenes, seed=args.seed,
                             source=args.source, rail_dir=args.rail_dir, rollout=rollout_of(args),
                             executor=executor_of(args, n_tasks))
    validate(config)
    junit = None if args.junit is None else check_junit(args.junit, out=args.out, force=args.force)
    baseline = None
    if args.baseline is not None:  # read and checked before anything runs
        planned = job_provenance(seed=config.seed, n_scenes=config.n_scenes, placement=config.placement,
                                 rollout=config.rollout)
        baseline = load_baseline(args.baseline, out=args.out, planned=planned_identity(planned, config.pairs),
                                 allow_different=args.allow_different)
    workers = config.executor.workers or min(2, os.cpu_count() or 1)
    echo(f"mccb benchmark sim: {len(config.skills)} skill(s) x {len(config.methods)} method(s) x {config.n_scenes} "
         f"scene(s) = {config.scenes()} rollouts on {workers} worker(s), about "
         f"{format_seconds(estimate_seconds(config, workers))}", file=sys.stderr)
    # the cells' files (cells/<skill>/<method>/...): any found there count as an earlier run's, so they
    # are replaced only with --force, never silently
    with RunFolder(args.out, args.force, planned=FILES, patterns=(CELLS,), command="mccb benchmark sim") as out:
        # The workers write the cells (cells/<skill>/<method>/) into the staging folder; it is
        # moved into --out and recorded in the manifest only when everything is written.
        with out.staging() as staging, progress(len(config.pairs), "benchmark", "cell") as bar:
            result = run_benchmark(staging, config, on_done=lambda r: bar.update(1))
    echo(markdown_table(result.rows))
    echo(f"wall time {result.wall_s:.1f} s; wrote {out.path('benchmark.csv')}, {out.path('benchmark.md')} and "
         f"{out.path('benchmark.json')}")
    if junit is not None:
        write_junit(junit, result.cases(), suite="mccb benchmark sim", properties=result.provenance,
                    time_s=result.wall_s)
        echo(f"wrote {junit}")
    echo(f"report: {out.path('report.html')}")
    if baseline is not None:
        comparison = gate(baseline, out.out, allow_different=args.allow_different)
        echo(comparison.text())
        return comparison.exit_code  # 1: a scene that passed in the baseline fails now
    return 0
