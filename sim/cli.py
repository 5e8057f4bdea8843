"""Command line of the simulator: ``mccb sim track|demonstrate``, ``mccb run``, ``mccb benchmark sim``.

:func:`main` receives the arguments *including* the command word, as
``mccb.cli`` delegates them (``["sim", "track", "x.npy", "--skill", "picking"]``).
Commands are registered in :data:`COMMANDS` (command word -> parser builder and
handler), so adding ``mccb run`` or ``mccb benchmark`` means adding one entry.

Exit codes: 0 the task succeeded; 1 the rollout ran and the task failed (the report says
why); 2 bad input (unreadable, NaN or ill-shaped trajectory, via node out of range,
unknown skill or camera, bad robot file) or a request that cannot run (no OpenGL for
``--video``), with a one-line message on stderr and no traceback.

``mccb run`` exits 0 when the job ran (its report gives the success rate) and
2 for bad input; ``mccb benchmark sim`` likewise.

Example::

    mccb sim track reproduction.npy --skill picking --via-nodes 31,64 \\
        --video out.mp4 --report out.json --camera side
    mccb sim demonstrate pressing --out pressing_demos.mat
    mccb run picking --scenes 10 --out runs/picking
    mccb benchmark sim --scenes 10 --out bench/
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from sim.exceptions import InvalidInputError, InvalidViaNodesError, SimError

SKILL_NAMES = ("picking", "pressing", "pushing")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises instead of exiting, so :func:`main` returns codes."""

    def error(self, message: str):  # type: ignore[override]
        raise InvalidInputError(f"{self.prog}: {message}")


def _via_nodes(text: str) -> list[int]:
    parts = [p.strip() for p in text.split(",") if p.strip()]
    try:
        return [int(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"via nodes must be comma-separated integers, got {text!r}") from None


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


# -- executor options (mccb run, mccb benchmark sim) -- begin ---------------------------
def _add_executor_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="processes of the local pool (default: every core; 1 runs in this process); "
                             "with --executor ray and no --address, the CPUs of the local Ray instance")
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="where the scenes run: a local process pool (default) or Ray "
                             '(pip install "mccb[ray]"); the results are the same')
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="the Ray cluster to run on, e.g. auto or HOST:6379 (after `ray start --head` "
                             "there); default: start a local Ray instance")
# -- executor options -- end ----------------------------------------------------------


def build_sim_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mccb sim", description="Track trajectories with a Panda in MuJoCo.")
    sub = parser.add_subparsers(dest="subcommand", metavar="SUBCOMMAND", parser_class=_Parser)
    track = sub.add_parser(
        "track", help="track a (T, 3) trajectory in a skill's scene and validate it",
        description="Track TRAJ.npy, a (T, 3) tool-centre trajectory in the skill's frame (metres), "
                    "with the Panda in the skill's scene (props laid out from the trajectory), then report "
                    "via points and task success. Exit 0 success, 1 task failed, 2 bad input.",
    )
    track.add_argument("trajectory", metavar="TRAJ.npy", help="NumPy .npy file holding a (T, 3) array")
    track.add_argument("--skill", required=True, help="one of: " + ", ".join(SKILL_NAMES))
    track.add_argument("--via-nodes", type=_via_nodes, default=None, metavar="N,M",
                       help="via node indices (picking: the two magnets, e.g. 31,64)")
    track.add_argument("--duration", type=_positive_float, default=None, metavar="S",
                       help="seconds to traverse the trajectory (default: from its length at 0.12 m/s)")
    track.add_argument("--video", default=None, metavar="OUT.mp4", help="write an MP4 of the rollout")
    track.add_argument("--report", default=None, metavar="OUT.json", help="write the JSON report")
    track.add_argument("--camera", default="front", metavar="NAME", help="video camera: front, side or top")
    track.add_argument("--robot-xml", default=None, metavar="PATH",
                       help="Panda MJCF to use instead of the embedded model (e.g. Menagerie's panda.xml)")
    track.add_argument("--via-tolerance", type=_positive_float, default=0.01, metavar="M",
                       help="via point hit tolerance in metres (default 0.01)")
    track.add_argument("--fps", type=int, default=30, help="video frames per second (default 30)")
    track.add_argument("--width", type=int, default=640, help="video width in pixels (default 640)")
    track.add_argument("--height", type=int, default=480, help="video height in pixels (default 480)")
    track.set_defaults(handler=run_track)

    demo = sub.add_parser(
        "demonstrate", help="record demonstrations of a skill with the sim demonstrator",
        description="Record N kinesthetic-style demonstrations of SKILL in the sim (randomised start and "
                    "props, minimum-jerk motion with human-like variation, tracked by the arm) and save them "
                    "in the RAIL .mat format or as .npz.",
    )
    demo.add_argument("skill", metavar="SKILL", help="one of: " + ", ".join(SKILL_NAMES))
    demo.add_argument("--out", required=True, metavar="FILE", help="output file, .mat (RAIL format) or .npz")
    demo.add_argument("--n-demos", type=int, default=6, help="number of demonstrations (default 6)")
    demo.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    demo.add_argument("--force", action="store_true", help="overwrite an existing output file")
    demo.set_defaults(handler=run_demonstrate)
    return parser


def _bar(desc: str):
    from tqdm import tqdm

    return lambda total: tqdm(total=total, desc=desc, unit="scene", file=sys.stderr, leave=False)


def run_demonstrate(args: argparse.Namespace) -> int:
    _import_simulator()
    from sim.demonstrator import Demonstrator
    from tqdm import tqdm

    out = Path(args.out)
    if out.suffix.lower() not in (".mat", ".npz"):
        raise InvalidInputError(f"--out must end in .mat or .npz, got {out.name!r}")
    if out.exists() and not args.force:
        raise InvalidInputError(f"{out} exists; choose another --out or pass --force to overwrite it")
    demonstrator = Demonstrator(args.skill, n_demos=args.n_demos, seed=args.seed)
    with tqdm(total=args.n_demos, desc=f"demonstrating {args.skill}", unit="demo", file=sys.stderr,
              leave=False) as bar:
        demos = demonstrator.demonstrate(progress=lambda m: bar.write(m, file=sys.stderr),
                                         on_demo=lambda _j: bar.update(1))
    path = demos.save_mat(out) if out.suffix.lower() == ".mat" else demos.save_npz(out)
    print(f"{args.skill}: {len(demos.positions)} demonstrations ({demos.attempts} attempts) -> {path}")
    return 0


def build_run_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="mccb run",
        description="The main job: take demonstrations of SKILL (the embedded ones by default), learn it with "
                    "MCCB, reproduce it in K new randomised scenes, track each with the Panda in MuJoCo, and "
                    "write report.json, skill.npz and a video into --out.",
    )
    parser.add_argument("skill", metavar="SKILL", help="one of: " + ", ".join(SKILL_NAMES))
    parser.add_argument("--demos", default=None, metavar="FILE",
                        help="demonstrations to learn from: RAIL .mat (e.g. ../shared/data/rail/"
                             "subject_5_picking.mat) or .npz (default: the embedded demonstrations)")
    parser.add_argument("--scenes", type=int, default=10, metavar="K", help="new scenes (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the new scenes (default 0)")
    parser.add_argument("--out", default=None, metavar="DIR", help="output folder (default runs/SKILL)")
    parser.add_argument("--video", choices=("first", "all", "none"), default="first",
                        help="which scenes to film (default: the first)")
    parser.add_argument("--camera", default="front", help="video camera: front, side or top")
    parser.add_argument("--force", action="store_true", help="replace an earlier run in --out")
    _add_executor_options(parser)  # --workers, --executor, --address (pool / Ray; see mccb.parallel)
    parser.set_defaults(handler=run_job)
    return parser


def run_job(args: argparse.Namespace) -> int:
    _, scene, skills = _import_simulator()
    skills.layout_class(args.skill)
    if args.camera not in scene.CAMERAS:
        raise InvalidInputError(f"unknown camera {args.camera!r}; choose from {', '.join(scene.CAMERAS)}")
    from sim.pipeline import run_skill, summary_table

    result = run_skill(args.skill, demos=args.demos, n_scenes=args.scenes, seed=args.seed, out=args.out,
                       video=args.video, force=args.force, camera=args.camera,
                       progress=lambda m: print(m, file=sys.stderr), bar=_bar(f"{args.skill}: scenes"),
                       workers=args.workers, executor=args.executor, address=args.address)
    print(summary_table(result.report))
    files = ["report.json", "skill.npz", *result.report["videos"]]
    print(f"wrote {', '.join(str(result.out / f) for f in files)}")
    return 0


def build_benchmark_parser() -> argparse.ArgumentParser:
    from sim.benchmark import METHODS

    parser = _Parser(prog="mccb benchmark", description="Benchmarks in the sim.")
    sub = parser.add_subparsers(dest="subcommand", metavar="SUBCOMMAND", parser_class=_Parser)
    b = sub.add_parser(
        "sim", help="success rate of every method on every skill in K new scenes",
        description="For each skill and method (the five MCCB weightings, ProMP, DMP) learn from the "
                    "demonstrations, reproduce in K new scenes, track in MuJoCo, and tabulate task success and "
                    "via-point hits (benchmark.csv, benchmark.md in --out).",
    )
    b.add_argument("--skills", default="picking,pressing,pushing", help="comma-separated skills")
    b.add_argument("--methods", default=",".join(METHODS), help="comma-separated methods")
    b.add_argument("--scenes", type=int, default=10, metavar="K", help="new scenes per skill (default 10)")
    b.add_argument("--seed", type=int, default=0, help="seed of the scenes (default 0)")
    b.add_argument("--source", choices=("embedded", "rail"), default="embedded",
                   help="demonstrations: the embedded ones, or the RAIL recordings (see --rail-dir)")
    b.add_argument("--rail-dir", default=None, help="folder of subject_5_<skill>.mat (default ../shared/data/rail "
                                                     "or $MCCB_RAIL_DIR)")
    _add_executor_options(b)  # --workers, --executor, --address (pool / Ray; see mccb.parallel)
    b.add_argument("--out", required=True, metavar="DIR", help="output folder")
    b.add_argument("--force", action="store_true", help="replace an earlier benchmark in --out")
    b.set_defaults(handler=run_benchmark)
    return parser


def run_benchmark(args: argparse.Namespace) -> int:
    _import_simulator()
    from tqdm import tqdm

    from sim.benchmark import markdown_table, run, validate
    from sim.pipeline import prepare_output

    skills = [s for s in args.skills.split(",") if s]
    methods = [m for m in args.methods.split(",") if m]
    validate(skills, methods, args.scenes, args.source, args.rail_dir, args.workers, args.executor, args.address)
    out = prepare_output(Path(args.out), args.force, ["benchmark.csv", "benchmark.md"])
    with tqdm(total=len(skills) * len(methods), desc="benchmark", unit="method", file=sys.stderr,
              leave=False) as bar:
        rows, wall = run(out, skills=skills, methods=methods, n_scenes=args.scenes, seed=args.seed,
                         source=args.source, rail_dir=args.rail_dir, workers=args.workers,
                         executor=args.executor, address=args.address, on_done=lambda r: bar.update(1))
    print(markdown_table(rows))
    print(f"wall time {wall:.1f} s; wrote {out / 'benchmark.csv'} and {out / 'benchmark.md'}")
    return 0


def _load_trajectory(path: str) -> np.ndarray:
    p = Path(path)
    if not p.is_file():
        raise InvalidInputError(f"trajectory file {path!r} does not exist")
    try:
        X = np.load(p, allow_pickle=False)
    except Exception as exc:
        raise InvalidInputError(f"cannot read {path!r} as a .npy array: {exc}") from None
    if not isinstance(X, np.ndarray):
        raise InvalidInputError(f"{path!r} holds several arrays (.npz); give a .npy with one (T, 3) array")
    return X


def _import_simulator():
    """Import the MuJoCo side, turning a broken environment into a clear :class:`SimError`."""
    try:
        from sim import api, scene, skills
    except (ImportError, RuntimeError) as exc:  # e.g. an invalid MUJOCO_GL for dm_control
        raise SimError(f"cannot load MuJoCo / dm_control / mink: {exc}") from None
    return api, scene, skills


def run_track(args: argparse.Namespace) -> int:
    api, scene, skills = _import_simulator()
    CAMERAS, layout_class, track = scene.CAMERAS, skills.layout_class, api.track

    layout_class(args.skill)
    if args.robot_xml is None and args.camera not in CAMERAS:
        raise InvalidInputError(f"unknown camera {args.camera!r}; choose from {', '.join(CAMERAS)}")
    X = _load_trajectory(args.trajectory)

    result = track(
        X, skill=args.skill, via_nodes=args.via_nodes, duration=args.duration, video=args.video,
        report=args.report, camera=args.camera, robot_xml=args.robot_xml, via_tolerance=args.via_tolerance,
        fps=args.fps, width=args.width, height=args.height,
    )
    rep = result.report
    try:
        _print_summary(rep, args)
    except BrokenPipeError:  # e.g. piped into `head`: the exit code still tells the outcome
        sys.stdout = open(os.devnull, "w")
    return 0 if rep["success"] else 1


def _print_summary(rep: dict, args: argparse.Namespace) -> None:
    print(f"skill {rep['skill']}: {'SUCCESS' if rep['success'] else 'FAILED'}")
    print(f"  task: {json.dumps(rep['task'])}")
    for v in rep["via_points"]:
        print(f"  via node {v['node']}: closest {v['min_distance_m']:.4f} m -> {'hit' if v['hit'] else 'MISSED'}")
    print(f"  goal error {rep['goal_error_m']:.4f} m, tracking RMSE {rep['tracking_rmse_m']:.4f} m, "
          f"max joint limit violation {rep['max_joint_limit_violation']:.4f} rad")
    if rep["unreachable_nodes"]:
        print(f"  unreachable nodes: {rep['unreachable_nodes']}")
    if rep["physics_warnings"] or rep["unstable"]:
        print(f"  physics warnings: {rep['physics_warnings']} unstable={rep['unstable']}")
    if args.report:
        print(f"  report: {args.report}")
    if args.video:
        print(f"  video: {args.video}")


#: Command word -> builder of its parser (each sub-parser sets ``handler``).
COMMANDS: dict[str, Callable[[], argparse.ArgumentParser]] = {
    "sim": build_sim_parser,
    "run": build_run_parser,
    "benchmark": build_benchmark_parser,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run a sim command; ``argv`` starts with the command word (e.g. ``"sim"``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        word = argv[0] if argv else ""
        print(f"mccb: error: command {word!r} is not available in this version "
              f"(available: {', '.join(COMMANDS)})", file=sys.stderr)
        return 2
    parser = COMMANDS[argv[0]]()
    try:
        args = parser.parse_args(argv[1:])
        if getattr(args, "handler", None) is None:
            parser.print_help()
            return 2
        return int(args.handler(args))
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except (InvalidInputError, InvalidViaNodesError, ValueError) as exc:
        print(f"mccb {argv[0]}: error: {exc}", file=sys.stderr)
        return 2
    except SimError as exc:  # e.g. no OpenGL backend for --video
        print(f"mccb {argv[0]}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(["sim", *sys.argv[1:]]))
