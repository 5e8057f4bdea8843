"""A new user's first hour, timed: the main job, the default fit, the paper's evaluation, the test line.

Prints each figure with the machine's load average before and after it and the target it is held to
(issue 23), and exits 1 when one is missed:

====================================  ==========  =================================================
figure                                target      what runs
====================================  ==========  =================================================
``mccb run picking``                  12 s        the Quick start's main job, as printed (10 scenes,
                                                  the first filmed), in a fresh folder
``MCCB().fit`` on a RAIL skill        1 s         the default fit, 6 demonstrations at 100 nodes,
                                                  each skill; the paper's single model beside it
``mccb evaluate all``                 15 s        Section IV's tables: LASA and the RAIL skills
the README's test line                8 min       ``python -m pytest -q -n 2`` (``--tests`` only)
====================================  ==========  =================================================

The targets are for a quiet two-core machine: on a shared one the absolute figures drift (the load
average says how busy it was). Each command runs in a fresh process, as a user runs it, so the times
include imports and, on the first run after installing, numba compiling the banded kernels once
(``--cold`` clears that cache first and reports the first run separately).

Usage::

    MUJOCO_GL=egl .venv/bin/python scripts/bench_first_hour.py [--repeats 2] [--tests] [--cold]

Without the RAIL recordings (``MCCB_RAIL_DIR``, ``../shared/data/rail``) the fit is timed on the
package's own demonstrations of the same skills, and ``evaluate`` on LASA only (both said in the output).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SKILLS = ("picking", "pressing", "pushing")
TARGETS = {"run": 12.0, "fit": 1.0, "evaluate": 15.0, "tests": 480.0}

FIT = r"""
import json, sys, time
import mccb
from mccb.threads import single_threaded
path, via = sys.argv[1], [int(v) for v in sys.argv[2].split(",") if v]
raw = mccb.datasets.load_rail(path)
D = mccb.preprocess(raw, n_nodes=100)
out = {}
with single_threaded():
    mccb.MCCB(n_components=5, weights="paper").fit(D, via_nodes=via)  # the kernels loaded, not timed
    for name, make in (("paper", lambda: mccb.MCCB(n_components=5, weights="paper")), ("default", mccb.MCCB)):
        t = time.perf_counter()
        make().fit(D, via_nodes=via)
        out[name] = time.perf_counter() - t
print(json.dumps(out))
"""


def load() -> str:
    return "load %.2f %.2f %.2f" % os.getloadavg()


def mccb_command() -> list[str]:
    exe = Path(sys.executable).parent / "mccb"
    return [str(exe)] if exe.is_file() else [sys.executable, "-c", "import sys; from mccb.cli import main; "
                                             "sys.exit(main())"]


def timed(argv: list[str], cwd: Path, env: dict) -> float:
    t = time.perf_counter()
    proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode not in (0, 1):
        raise SystemExit(f"bench_first_hour: {' '.join(argv)} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    return wall


def rail_folder() -> Path | None:
    env = os.environ.get("MCCB_RAIL_DIR", "").strip()
    folder = Path(env).expanduser() if env else ROOT.parent / "shared" / "data" / "rail"
    return folder if all((folder / f"subject_5_{s}.mat").is_file() for s in SKILLS) else None


def clear_numba_cache() -> int:
    """Remove numba's cached kernels of the installed mccb (the first run after installing compiles them)."""
    import mccb

    removed = 0
    for p in Path(mccb.__file__).parent.rglob("__pycache__/*.nb[ic]"):
        p.unlink()
        removed += 1
    return removed


def report(name: str, walls: list[float], target: float, before: str, after: str, note: str = "") -> bool:
    med = statistics.median(walls)
    ok = med <= target
    runs = ", ".join(f"{w:.1f}" for w in walls)
    print(f"{name}: median {med:.2f} s (runs {runs}) against the target {target:g} s: {'met' if ok else 'MISSED'}"
          f"{note}  [{before} -> {after}]", flush=True)
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=2, help="runs of each command (default 2)")
    ap.add_argument("--tests", action="store_true", help="also time the README's test line (several minutes)")
    ap.add_argument("--cold", action="store_true", help="clear numba's kernel cache before the first run")
    args = ap.parse_args()
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    rail = rail_folder()
    results = []
    print(f"bench_first_hour: {load()}, {os.cpu_count()} cores, python {sys.version.split()[0]}", flush=True)
    with tempfile.TemporaryDirectory(prefix="first-hour-") as tmp:
        work = Path(tmp)
        if args.cold:
            n = clear_numba_cache()
            before = load()
            wall = timed([*mccb_command(), "run", "picking", "--out", str(work / "cold")], work, env)
            print(f"mccb run picking, first run after clearing numba's cache ({n} files): {wall:.1f} s "
                  f"(the kernels compile once per install)  [{before} -> {load()}]", flush=True)
        # 1. the main job, as the Quick start prints it
        before, walls = load(), []
        for r in range(args.repeats):
            out = work / f"run{r}"
            walls.append(timed([*mccb_command(), "run", "picking", "--out", str(out)], work, env))
        timings = json.loads((work / "run0" / "report.json").read_text())["timings_s"]
        results.append(report("mccb run picking", walls, TARGETS["run"], before, load(),
                              f"; the first run's own split: {timings}"))
        # 2. the default fit, one process per skill
        for skill in SKILLS:
            if rail is not None:
                path, source = rail / f"subject_5_{skill}.mat", "RAIL"
            else:
                path, source = ROOT / "sim" / "data" / f"{skill}_demos.mat", "the package's own (no RAIL here)"
            via = {"picking": "31,64"}.get(skill, "")
            before = load()
            fits = []
            for _ in range(args.repeats):
                proc = subprocess.run([sys.executable, "-c", FIT, str(path), via], env=env, capture_output=True,
                                      text=True, check=True)
                fits.append(json.loads(proc.stdout.strip().splitlines()[-1]))
            results.append(report(f"MCCB().fit on {skill} ({source})", [f["default"] for f in fits], TARGETS["fit"],
                                  before, load(), f"; the paper's model {statistics.median(f['paper'] for f in fits):.3f} s"))
        # 3. the paper's evaluation
        before, walls = load(), []
        dataset = "all" if rail is not None else "lasa"
        for r in range(args.repeats):
            walls.append(timed([*mccb_command(), "evaluate", dataset, "--quiet", "--out", str(work / f"eval{r}")],
                               work, env))
        results.append(report(f"mccb evaluate {dataset}", walls, TARGETS["evaluate"], before, load()))
        # 4. the test line
        if args.tests:
            before = load()
            wall = timed([sys.executable, "-m", "pytest", "-q", "-n", "2", "-p", "no:cacheprovider"], ROOT, env)
            results.append(report("the README's test line", [wall], TARGETS["tests"], before, load()))
    print(f"{sum(results)} of {len(results)} targets met", flush=True)
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
