"""Do two versions of mccb write the same files? Run the same commands with both and compare every byte.

A change that is not meant to change behaviour (a restructuring, a speed-up that keeps every bit)
must leave every report, table, figure, video and model file a command writes the same, apart from
timings. This script checks that: it takes a git revision (``--base``, default the last commit that
declared an output change in ``tests/output_changes.md``), unpacks it into a temporary folder, runs
:data:`COMMANDS` once with that tree's code and once with this tree's (the same interpreter and
installed dependencies, each tree first on ``PYTHONPATH``), each in a fresh folder, and compares the
files they wrote byte for byte. Timings are the one thing allowed to differ: the JSON keys and text
patterns in :data:`TIMING_JSON_KEYS` and :data:`TIMING_PATTERNS` are masked first. So is the one
environment fact that differs between the two trees, not their code: the git commit a result
records (:data:`ENVIRONMENT_JSON_KEYS`; the baseline's tree is unpacked without its repository,
so it records none, and this one records its checkout's).

Usage::

    .venv/bin/python scripts/compare_outputs.py                 # against the declared baseline
    .venv/bin/python scripts/compare_outputs.py --base 8e90d53 --full

Exit 0 when every file is the same, 1 when one differs (each difference printed), 2 on bad usage.
``--full`` adds a small ``mccb benchmark sim`` and ``mccb evaluate`` to the default set
(``tests/test_same_outputs.py`` runs the default set).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import re
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

__all__ = ["COMMANDS", "FULL_COMMANDS", "TIMING_JSON_KEYS", "ENVIRONMENT_JSON_KEYS", "baseline_revision", "export_tree",
           "run_commands", "compare_folders",
           "main"]

ROOT = Path(__file__).resolve().parents[1]
#: The file whose last commit is the declared output baseline (see its head).
CHANGES_FILE = "tests/output_changes.md"

#: Commands run in a fresh folder, in order (each an ``mccb`` argument list): the main job, then the
#: three-step path from a scene to a tracked reproduction, filmed.
COMMANDS: tuple[tuple[str, ...], ...] = (
    ("run", "pressing", "--scenes", "2", "--seed", "3", "--video", "first", "--workers", "1", "--out", "run"),
    ("sim", "scene", "pressing", "--seed", "7", "--out", "scene.json"),
    ("reproduce", "run/skill.npz", "--targets", "scene.json", "--out", "traj.npy"),
    ("sim", "track", "traj.npy", "--skill", "pressing", "--via-nodes", "@via", "--report", "traj.json",
     "--video", "traj.mp4", "--fps", "5"),
)
#: More of every command's outputs, for a change that touches them (slower).
FULL_COMMANDS: tuple[tuple[str, ...], ...] = COMMANDS + (
    ("benchmark", "sim", "--skills", "pressing", "--methods", "mccb,dmp", "--scenes", "1", "--workers", "2",
     "--out", "bench"),
    ("evaluate", "lasa", "--shapes", "Sshape", "--methods", "uniform,mccb", "--out", "eval"),
)
#: JSON keys whose values are wall times.
TIMING_JSON_KEYS = frozenset({"timings_s", "wall_time_s", "seconds"})
#: JSON keys whose values are the environment, not the code: the git checkout a result was computed
#: in (``provenance.environment.git``, :func:`mccb.provenance.git_state`: commit and dirty flag).
ENVIRONMENT_JSON_KEYS = frozenset({"git"})
#: Text written with a wall time in it: the pattern, and what it is replaced by.
TIMING_PATTERNS: tuple[tuple[re.Pattern[str], str], ...] = (
    (re.compile(r"[Ww]all time:? [0-9.]+ s"), "wall time <t> s"),
    (re.compile(r"total [0-9.]+ s"), "total <t> s"),
    (re.compile(r"(\"|')?(total|learn|load|reproduce|simulate|demonstrate|wall_time_s|seconds)(\"|')?: [0-9.]+"),
     r"\2: <t>"),
)


def baseline_revision(root: Path = ROOT) -> str:
    """The last commit that declared an output change (the last one to edit :data:`CHANGES_FILE`)."""
    out = subprocess.run(["git", "-C", str(root), "log", "-1", "--format=%H", "--", CHANGES_FILE],
                         capture_output=True, text=True, check=False)
    rev = out.stdout.strip()
    if out.returncode != 0 or not rev:
        raise SystemExit(f"compare_outputs: cannot find the commit of {CHANGES_FILE} in {root}: "
                         f"{out.stderr.strip() or 'no such commit'} (a git clone with its history is needed)")
    return rev


def export_tree(rev: str, dest: Path, root: Path = ROOT) -> Path:
    """The files of revision ``rev`` unpacked into ``dest`` (``git archive``; no worktree is left behind)."""
    out = subprocess.run(["git", "-C", str(root), "archive", "--format=tar", rev], capture_output=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"compare_outputs: git archive {rev} failed: {out.stderr.decode(errors='replace').strip()}")
    dest.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(out.stdout)) as tar:
        tar.extractall(dest, filter="data")
    return dest


def _via_nodes(work: Path) -> str:
    data = json.loads((work / "scene.json").read_text())
    return ",".join(str(v["node"]) for v in data.get("via", [])) or ""


def run_commands(tree: Path, work: Path, commands=COMMANDS, env: dict | None = None) -> None:
    """Run ``commands`` in ``work`` with the code of ``tree`` (first on ``PYTHONPATH``)."""
    work.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, **(env or {}), "PYTHONPATH": str(tree), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    env.pop("PYTHONSAFEPATH", None)
    for argv in commands:
        argv = [_via_nodes(work) if a == "@via" else a for a in argv]
        if "--via-nodes" in argv and argv[argv.index("--via-nodes") + 1] == "":
            i = argv.index("--via-nodes")
            argv = argv[:i] + argv[i + 2:]
        proc = subprocess.run([sys.executable, "-c", "import sys; from mccb.cli import main; sys.exit(main())",
                               *argv], cwd=work, env=env, capture_output=True, text=True, check=False)
        if proc.returncode not in (0, 1):  # 1: a scene failed its verdict, still a result to compare
            raise SystemExit(f"compare_outputs: `mccb {' '.join(argv)}` with {tree} exited {proc.returncode}:\n"
                             f"{proc.stderr[-2000:]}")


def _mask_json(value):
    if isinstance(value, dict):
        return {k: ("<t>" if k in TIMING_JSON_KEYS else "<env>" if k in ENVIRONMENT_JSON_KEYS else _mask_json(v))
                for k, v in value.items()}
    if isinstance(value, list):
        return [_mask_json(v) for v in value]
    return value


def _normalised(path: Path, trees: tuple[Path | None, ...] = ()) -> bytes:
    data = path.read_bytes()
    for tree in trees:  # the trees' own files (the robot model's path) are named by where they lie
        if tree is not None:
            data = data.replace(str(tree).encode(), b"<tree>")
    if path.suffix == ".json":
        try:
            return json.dumps(_mask_json(json.loads(data)), sort_keys=False, indent=1).encode()
        except ValueError:
            return data
    if path.suffix in (".html", ".md", ".csv", ".txt"):
        text = data.decode("utf-8", errors="surrogateescape")
        for pattern, repl in TIMING_PATTERNS:
            text = pattern.sub(repl, text)
        return text.encode("utf-8", errors="surrogateescape")
    return data


def _files(folder: Path) -> dict[str, Path]:
    return {p.relative_to(folder).as_posix(): p for p in sorted(folder.rglob("*"))
            if p.is_file() and ".mccb" not in p.name}


def compare_folders(a: Path, b: Path, trees: tuple[Path | None, Path | None] = (None, None)) -> list[str]:
    """The differences between the files under ``a`` and ``b`` (empty when every file is the same).

    ``trees``: the source trees that wrote them, whose paths in the files are masked.
    """
    fa, fb = _files(a), _files(b)
    problems = [f"only in {a.name}: {n}" for n in sorted(set(fa) - set(fb))]
    problems += [f"only in {b.name}: {n}" for n in sorted(set(fb) - set(fa))]
    for name in sorted(set(fa) & set(fb)):
        if _normalised(fa[name], trees) != _normalised(fb[name], trees):
            problems.append(f"differs: {name}")
    return problems


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", default=None, help="git revision to compare with (default: the declared baseline)")
    p.add_argument("--full", action="store_true", help="also a small benchmark and evaluation")
    p.add_argument("--keep", default=None, metavar="DIR", help="keep both runs' files in DIR")
    args = p.parse_args(argv)
    rev = args.base or baseline_revision()
    commands = FULL_COMMANDS if args.full else COMMANDS
    with tempfile.TemporaryDirectory(prefix="mccb-compare-") as tmp:
        top = Path(args.keep) if args.keep else Path(tmp)
        base_tree = export_tree(rev, Path(tmp) / "tree")
        print(f"base {rev[:12]}: running {len(commands)} commands", flush=True)
        run_commands(base_tree, top / "base", commands)
        print("this tree: running the same commands", flush=True)
        run_commands(ROOT, top / "this", commands)
        problems = compare_folders(top / "base", top / "this", (base_tree, ROOT))
    n = len(_files(top / "this")) if args.keep else None
    for line in problems:
        print(line)
    print(f"{'the same' if not problems else f'{len(problems)} difference(s)'} against {rev[:12]}"
          + (f" ({n} files)" if n else ""))
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
