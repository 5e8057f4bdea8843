"""``mccb sim track TRAJ.npy --skill SKILL``: track a trajectory with the Panda and validate it.

Exit 0 the task succeeded; 1 the rollout ran and the task failed (the report says why);
2 bad input or environment (unreadable, NaN or ill-shaped trajectory, via node out of
range, unknown skill or camera, bad robot file, an output path that cannot be written,
a rollout too long to fit in memory, no OpenGL for ``--video``).

``--report`` and ``--video`` are checked before the rollout starts (folder exists and is
writable, not a folder, not an input, an existing file only with ``--force``) and written
under temporary names, renamed when complete: the video first (its container checked
complete), the report last; when either cannot be written (a full disk), neither is kept.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys

import numpy as np

from mccb.cli import echo
from mccb.commands import options
from mccb.files import read_npy
from mccb.progress import progress
from mccb.output import atomic_path, check_input_file, check_output_file
from mccb.validation import MAX_NODES
from sim.commands import CAMERA_HELP, add_limits, add_robot, add_skill, check_camera, import_simulator, rollout_of
from sim.exceptions import InvalidTrajectoryError, SimInputError

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run", "load_trajectory", "TickBar"]

HELP = "track a (T, 3) trajectory in a skill's scene and validate it"
DESCRIPTION = ("Track TRAJ.npy, a (T, 3) tool-centre trajectory in the skill's frame (metres), with the Panda in "
               "the skill's scene (props laid out from the trajectory), then report via points and task success. "
               "Exit 0 success, 1 task failed, 2 bad input.")

def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("trajectory", metavar="TRAJ.npy", help="NumPy .npy file holding a (T, 3) array")
    add_skill(p, "--skill", required=True)
    options.add_via_nodes(p, help="via node indices (picking: the two magnets, e.g. 31,64)")
    p.add_argument("--duration", type=options.positive_float, default=None, metavar="S",
                   help="seconds to traverse the trajectory (default: from its length at 0.12 m/s)")
    p.add_argument("--video", default=None, metavar="OUT.mp4", help="write an MP4 of the rollout")
    p.add_argument("--report", default=None, metavar="OUT.json", help="write the JSON report")
    p.add_argument("--force", action="store_true", help="replace an existing --report or --video file")
    p.add_argument("--camera", default=None, metavar="NAME|POSE", help=CAMERA_HELP)
    p.add_argument("--robot-xml", default=None, metavar="PATH",
                   help="deprecated: the older spelling of --robot PATH (still works for a release)")
    add_robot(p)
    add_limits(p)
    p.add_argument("--via-tolerance", type=options.positive_float, default=None, metavar="M",
                   help="via point hit tolerance in metres (default 0.01, or the --limits file's)")
    p.add_argument("--fps", type=options.positive_int, default=30, help="video frames per second (default 30)")
    p.add_argument("--width", type=options.positive_int, default=640, help="video width in pixels (default 640)")
    p.add_argument("--height", type=options.positive_int, default=480, help="video height in pixels (default 480)")


class TickBar:
    """Progress over a rollout's control ticks on stderr (:func:`mccb.progress.progress`), an ``on_tick`` listener."""

    def __init__(self, skill: str):
        self.desc, self.bar = f"{skill}: rollout", None

    def __call__(self, k: int, t: float, rollout) -> None:
        if self.bar is None:
            self.bar = progress(len(rollout.times) - 1, self.desc, "tick")
        if k:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def load_trajectory(path: str) -> np.ndarray:
    """The ``(T, 3)`` array of a ``.npy`` file: its header checked against the file before it is read
    (:func:`mccb.files.read_npy`), real numbers only; the message says what is wrong with the file."""
    X = read_npy(path, "trajectory file", finite=False, error=InvalidTrajectoryError)  # shape: validate_trajectory
    if len(X) > MAX_NODES:
        raise InvalidTrajectoryError(f"trajectory file {path} holds {len(X)} nodes, more than the {MAX_NODES} mccb "
                                     "tracks")
    return X


def run(args: argparse.Namespace) -> int:
    api, _, _ = import_simulator()
    from sim.control.trajectory import default_duration  # deferred: mccb --help stays fast (no MuJoCo)
    from sim.jobs.budget import check_budget  # deferred: as above
    from sim.robot.adapters import resolve_robot  # deferred: as above

    if args.robot_xml is not None:  # one way to name the robot: --robot
        if args.robot is not None:
            raise SimInputError("give --robot or --robot-xml, not both")
        echo("mccb sim track: warning: --robot-xml is deprecated; use --robot PATH", file=sys.stderr)
        check_input_file(args.robot_xml, "--robot-xml")
        args.robot = args.robot_xml
    elif args.camera is not None:  # None: the skill's default_camera
        check_camera(args.camera)
    settings = rollout_of(args, fps=args.fps, width=args.width, height=args.height)
    if args.via_tolerance is not None:
        settings = settings.with_via_tolerance(args.via_tolerance)
    if args.robot is not None:  # a bad robot name or file fails before anything is checked or run
        resolve_robot(args.robot).locate()
    X = load_trajectory(args.trajectory)
    inputs = [args.trajectory, args.robot, args.limits]
    video = report = None
    if args.video is not None:
        video = check_output_file(args.video, "--video", force=args.force, suffixes=(".mp4",), inputs=inputs)
    if args.report is not None:
        report = check_output_file(args.report, "--report", force=args.force, inputs=[*inputs, args.video])
    if args.duration is not None:
        check_budget(args.duration)
    elif np.ndim(X) == 2 and np.shape(X)[1:] == (3,) and np.all(np.isfinite(X)) and len(X) >= 2:
        check_budget(default_duration(np.asarray(X, float)), what="the trajectory's length at 0.12 m/s")

    with contextlib.ExitStack() as stack:
        # both written under temporary names and renamed when complete: the video first (checked
        # complete, sim.report.video.check_mp4), the report last; if either fails, neither is kept
        report_tmp = stack.enter_context(atomic_path(report)) if report is not None else None
        video_tmp = stack.enter_context(atomic_path(video)) if video is not None else None
        with contextlib.closing(TickBar(args.skill)) as progress:
            result = api.track(X, skill=args.skill, via_nodes=args.via_nodes, duration=args.duration,
                               settings=settings, video=video_tmp, on_tick=progress)
        rep = result.report
        if video is not None:
            rep["video"] = str(args.video)
        if report_tmp is not None:
            report_tmp.write_text(json.dumps(rep, indent=2) + "\n")
    _print_summary(rep, args)
    return 0 if rep["success"] else 1


def _print_summary(rep: dict, args: argparse.Namespace) -> None:
    from sim.verdict.checks import format_failed  # deferred: mccb --help stays fast (no MuJoCo)

    lines = [f"skill {rep['skill']}: {'SUCCESS' if rep['success'] else 'FAILED'}"]
    if not rep["success"]:  # each failed check on one line: name, value, limit (sim.verdict.checks)
        lines.append(format_failed(rep, indent="  failed "))
    lines.append(f"  task: {json.dumps(rep['task'])}")
    for v in rep["via_points"]:
        lines.append(f"  via node {v['node']}: closest {v['min_distance_m']:.4f} m -> "
                     f"{'hit' if v['hit'] else 'MISSED'}")
    goal = rep["goal_error_m"]
    worst = rep.get("max_tracking_error_m")
    lines.append(f"  goal error {'n/a' if goal is None else f'{goal:.4f} m'}, tracking RMSE "
                 f"{rep['tracking_rmse_m']:.4f} m (largest {'n/a' if worst is None else f'{worst:.4f} m'}: the "
                 f"tracking_error check), max joint limit violation {rep['max_joint_limit_violation']:.4f} rad")
    if rep["unreachable_nodes"]:
        lines.append(f"  unreachable nodes: {rep['unreachable_nodes']}")
    if rep["physics_warnings"] or rep["unstable"]:
        lines.append(f"  physics warnings: {rep['physics_warnings']} unstable={rep['unstable']}")
    if args.report:
        lines.append(f"  report: {args.report}")
    if args.video:
        lines.append(f"  video: {args.video}")
    echo("\n".join(lines))
