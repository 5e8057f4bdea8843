"""``mccb sim scene SKILL [--seed S] [--scene K] [--out scene.json]``: a new scene's targets, as JSON.

Draws scene K of seed S around the skill's nominal scene -- the same scene ``mccb run
SKILL --seed S`` validates as its scene K (:func:`sim.jobs.planning.plan_scene`, the one
rule of every command that draws scenes; with ``--demos FILE``, around the scene of those
demonstrations, as ``mccb run --demos FILE`` does) -- and writes what a reproduction
must meet there: a targets file (:data:`mccb.commands.reproduce.TARGETS_SCHEMA`) with
the start, the goal, the via points at the demonstrations' via nodes, and the lower
bound ``z >= table + 2 cm`` (:data:`sim.jobs.planning.TABLE_CLEARANCE`). Extra keys record
the skill, seed, scene, demonstrations and the layout (prop positions, skill frame).
``mccb reproduce SKILL.npz --targets scene.json --out traj.npy`` turns it into a
trajectory, and ``mccb sim track traj.npy --skill SKILL`` checks that in the scene.

Without ``--out`` the JSON is printed. Exit 0 written; 2 bad input (unknown skill,
unreadable demonstrations, an output path that cannot be written).
"""

from __future__ import annotations

import argparse
import json

from mccb.cli import echo
from mccb.commands import options
from mccb.commands.reproduce import targets_to_json
from mccb.output import check_input_file, check_output_file, write_text
from sim.commands import add_skill, import_simulator

__all__ = ["HELP", "DESCRIPTION", "add_arguments", "run", "scene_targets"]

HELP = "draw a new scene of a skill by seed and write its start, goal and via targets as JSON"
DESCRIPTION = ("Draw scene K of seed S of SKILL (the same scene mccb run SKILL --seed S validates as scene K) and "
               "print or write (--out) its start, goal, via points and table bound as a targets JSON that "
               "mccb reproduce SKILL.npz --targets FILE.json reads. Exit 0 written, 2 bad input.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_skill(p)
    options.add_seed(p, help="seed of the new scenes, as mccb run --seed (default 0)")
    p.add_argument("--scene", type=options.nonnegative_int, default=0, metavar="K",
                   help="which scene of that seed (0, 1, ...; default 0), as scene_K of mccb run")
    p.add_argument("--demos", default=None, metavar="FILE",
                   help="draw around the scene of these demonstrations (RAIL .mat or .npz), as mccb run --demos; "
                        "default the embedded ones")
    options.add_out(p, required=False, metavar="FILE.json", help="write the targets here (default: print them)",
                    force_help="replace an existing --out file")


def scene_targets(skill: str, seed: int = 0, scene: int = 0, demos: str | None = None) -> dict:
    """The targets object of scene ``scene`` of ``seed`` (see the module doc)."""
    from sim.jobs.demonstrations import load_demonstrations  # deferred: mccb --help stays fast (no MuJoCo)
    from sim.jobs.planning import plan_scene  # deferred: as above

    data = load_demonstrations(skill, demos)
    planned = plan_scene(data, int(seed), int(scene))
    return targets_to_json(planned.start, planned.goal, list(zip(planned.via_nodes, planned.via)),
                           lower=planned.lower.tolist(), skill=skill, seed=int(seed), scene=int(scene),
                           demonstrations=data.source, frame="skill", layout=planned.layout.to_dict())


def run(args: argparse.Namespace) -> int:
    import_simulator()
    if args.demos is not None:
        check_input_file(args.demos, "--demos")
    out = None
    if args.out is not None:
        out = check_output_file(args.out, "--out", force=args.force, suffixes=(".json",), inputs=[args.demos])
    data = scene_targets(args.skill, args.seed, args.scene, args.demos)
    text = json.dumps(data, indent=1) + "\n"
    if out is None:
        echo(text.rstrip("\n"))
        return 0
    write_text(out, text)
    nodes = ",".join(str(v["node"]) for v in data["via"]) or "none"
    echo(f"wrote {args.out}: {args.skill} scene {args.scene} of seed {args.seed} (via nodes {nodes}); "
         f"mccb reproduce SKILL.npz --targets {args.out} --out traj.npy makes its trajectory")
    return 0
