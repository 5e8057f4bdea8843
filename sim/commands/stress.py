"""``mccb stress SKILL``: how far a skill is from failing, axis by axis, and re-planning when a prop moves.

Writes ``stress.json``, ``stress.html`` (with a figure per axis) and per level ``axes/AXIS/LEVEL/METHOD/
scene_XX.json`` into ``--out`` (a :class:`mccb.output.RunFolder`), the first failure of each axis
filmed beside its JSON. Exit 0 when the sweep ran and the first method passed the nominal level of
every axis, 1 when it did not, 2 for bad input (an unknown axis or method, a level outside its range),
130 when interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from mccb.cli import echo
from mccb.commands import options
from mccb.output import check_input_file
from sim.commands import (add_executor, add_junit, add_limits, add_robot, add_skill, executor_of, import_simulator,
                          progress_bar, rollout_of)

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run", "parse_levels"]

HELP = "how far a skill is from failing: sweep placement, perception, moved props, physics and control rate"
DESCRIPTION = ("Vary one axis at a time from the nominal scenes (placement, start, perception_noise, latency, "
               "mid_move, friction, mass, servo_gain, control_rate), run every method in K scenes per level in "
               "MuJoCo, and write success against level with 95% Wilson intervals and each method's margin "
               "(stress.json, stress.html in --out). NAME-online methods re-plan from the executed prefix when a "
               "perceived prop moves. Exit 0 when the first method passed every axis's nominal level, 1 when not, "
               "2 for bad input.")
DEFAULT_METHODS = "mccb-online,mccb,dmp-online,promp-online"


def parse_levels(text: str) -> tuple[str, list[float]]:
    """``AXIS=v1,v2,...`` -> ``(AXIS, [v1, v2, ...])`` (the axis and the ranges are checked later)."""
    name, sep, values = text.partition("=")
    if not sep or not name.strip() or not values.strip():
        raise argparse.ArgumentTypeError(f"expected AXIS=v1,v2,..., got {text!r}")
    try:
        return name.strip(), [float(v) for v in values.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"the levels of {name.strip()} must be numbers, got {values!r}") from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    import_simulator()
    from sim.jobs.axes import axis_names  # deferred: mccb --help stays fast (no MuJoCo)
    from sim.jobs.stress import stress_methods

    add_skill(p)
    p.add_argument("--axes", type=options.comma_list(axis_names(), "axis"), default=None, metavar="LIST",
                   help=f"the axes to sweep, any of {','.join(axis_names())} (default: those --levels names, "
                        "else all)")
    action = p.add_argument("--levels", type=parse_levels, action="append", default=[], metavar="AXIS=V1,V2,...",
                            help="levels of an axis instead of its defaults, from nominal outward (repeatable), "
                                 "e.g. mid_move=0,0.05,0.1")
    action.dash_values = True  # type: ignore[attr-defined]  # read by mccb.cli.Parser
    p.add_argument("--scenes", type=options.positive_int, default=10, metavar="K",
                   help="scenes per level (default 10)")
    methods = p.add_argument("--methods", type=options.comma_list(stress_methods, "method"),
                             default=DEFAULT_METHODS.split(","), metavar="LIST",
                             help=f"methods: any of the method table's (open loop) and NAME-online (re-planning) "
                                  f"(default {DEFAULT_METHODS})")
    methods.dash_values = True  # type: ignore[attr-defined]
    options.add_seed(p, help="seed of the scenes and the moves (default 0)")
    p.add_argument("--demos", default=None, metavar="FILE",
                   help="demonstrations to learn from: RAIL .mat or .npz (default: the embedded demonstrations)")
    p.add_argument("--video", choices=("first", "none"), default="first",
                   help="film the first failure of each axis (default) or nothing")
    options.add_out(p, required=False, help="output folder (default runs/SKILL-stress)")
    add_robot(p)
    add_limits(p)
    add_executor(p, unit="rollout")
    add_junit(p, name="scene_XX[AXIS=LEVEL]")


def _margins_table(summary: dict) -> str:
    from sim.report.stress import margin_text  # deferred: mccb --help stays fast (no MuJoCo)

    methods = summary["methods"]
    width = max(len(m) for m in methods) + 2
    rows = ["axis".ljust(18) + "".join(m.rjust(width) for m in methods)]
    for name, axis in summary["axes"].items():
        cells = []
        for m in methods:
            cells.append(margin_text(axis["methods"][m]["margin"], axis["levels"], axis["unit"]).rjust(width))
        rows.append(name.ljust(18) + "".join(cells))
    return "\n".join(rows)


def run(args: argparse.Namespace) -> int:
    import_simulator()
    if args.demos is not None:
        check_input_file(args.demos, "--demos")
    from sim.jobs.regression import check_junit  # deferred: mccb --help stays fast
    from sim.jobs.stress import StressConfig, run_stress
    from sim.report.junit import write_junit

    levels = dict(args.levels)
    axes = args.axes if args.axes is not None else (list(levels) or None)
    n_rollouts = args.scenes * len(args.methods) * 5 * (len(axes) if axes else 9)
    config = StressConfig(args.skill, demos=args.demos, **({} if axes is None else {"axes": tuple(axes)}),
                          levels=levels, n_scenes=args.scenes, methods=tuple(args.methods), seed=args.seed,
                          out=args.out, video=args.video, force=args.force, rollout=rollout_of(args),
                          executor=executor_of(args, n_rollouts))
    junit = None if args.junit is None else check_junit(args.junit, out=config.out_dir, force=args.force)
    result = run_stress(config, bar=progress_bar(f"{args.skill}: stress", unit="rollout"),
                        progress=lambda m: print(m, file=sys.stderr))
    summary = result.summary
    echo(_margins_table(summary))
    run_info = summary["run"]
    replan = summary["replan_ms"]
    if replan.get("n"):
        echo(f"re-planning ({replan['method']}): {replan['n']} re-plans, median {replan['median']:.3g} ms, "
             f"p99 {replan['p99']:.3g} ms, max {replan['max']:.3g} ms")
    load = run_info["load_average"]
    echo(f"{run_info['rollouts']} rollouts in {run_info['wall_s']:.1f} s on {run_info['workers']} worker(s) "
         f"({os.cpu_count()} cores; load average {load[0]:.2f} at the start, {load[1]:.2f} at the end)")
    echo(f"wrote {Path(result.out) / 'stress.json'}")
    if junit is not None:
        write_junit(junit, result.cases, suite=f"mccb stress {args.skill}", properties=summary["provenance"],
                    time_s=run_info["wall_s"])
        echo(f"wrote {junit}")
    echo(f"report: {result.html}")
    first = summary["methods"][0]
    nominal_ok = all(axis["methods"][first]["margin"] is not None for axis in summary["axes"].values())
    return 0 if nominal_ok else 1
