"""Benchmark of ``mccb evaluate all`` (the paper's evaluation: LASA's 25 shapes and the 3 RAIL
skills, every method) against earlier code, and whether its tables changed.

Runs ``mccb evaluate all --out DIR --quiet`` (two worker processes, the command's default) on this
checkout and on ``--reference DIR`` (a checkout of earlier code, e.g. ``git worktree add /tmp/ref
8e90d53``), in interleaved rounds (the order alternating), each in a fresh process, and prints
every wall time, the medians, their ratio, the machine's load average at the start and end, and
whether the two runs' ``summary.csv`` and ``per_demo.csv`` agree (identical files, or the largest
relative difference of their numbers). Target: at most 15 s.

Usage: ``python scripts/bench_evaluate.py --reference DIR [--rounds R] [--rail-dir DIR]``; without
``--reference`` only this checkout is timed. Exits 1 if the target is missed.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 15.0


def run_evaluation(code: Path, out: Path, rail_dir: str | None) -> float:
    """Wall seconds of ``mccb evaluate all`` on the code in ``code`` (a fresh process)."""
    env = dict(os.environ, PYTHONPATH=str(code))
    argv = [sys.executable, "-c", "import sys; from mccb.cli import main; sys.exit(main())", "evaluate", "all",
            "--out", str(out), "--quiet", "--force"]
    if rail_dir:
        argv += ["--rail-dir", rail_dir]
    t0 = time.perf_counter()
    subprocess.run(argv, env=env, check=True, cwd=code, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def table_difference(a: Path, b: Path) -> str:
    """'identical', or per metric (a column named ``metric``, else the whole table) the largest
    relative difference between the numbers of two CSV files (the constraint error, a few ulps of
    the positions, as an absolute difference)."""
    if a.read_bytes() == b.read_bytes():
        return "identical"
    rows_a, rows_b = list(csv.DictReader(a.open())), list(csv.DictReader(b.open()))
    if len(rows_a) != len(rows_b):
        return f"{len(rows_a)} rows against {len(rows_b)}"
    worst: dict[str, float] = {}
    for ra, rb in zip(rows_a, rows_b):
        metric = ra.get("metric", "all")
        for key, x in ra.items():
            y = rb[key]
            if x == y:
                worst.setdefault(metric, 0.0)
                continue
            try:
                fx, fy = float(x), float(y)
            except ValueError:
                return f"row {ra} against {rb}"
            scale = 1.0 if metric == "constraint_error" else max(abs(fx), abs(fy))
            worst[metric] = max(worst.get(metric, 0.0), abs(fx - fy) / scale)
    return "; ".join(f"{m} {'absolute' if m == 'constraint_error' else 'relative'} {v:.1e}"
                     for m, v in worst.items())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=Path, default=None, help="a checkout of earlier code to time against")
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds")
    parser.add_argument("--rail-dir", default=None, help="folder of the RAIL recordings")
    args = parser.parse_args()
    print(f"load average at the start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    codes = {"this": ROOT}
    if args.reference is not None:
        codes = {"reference": args.reference.resolve(), "this": ROOT}
    times: dict[str, list[float]] = {name: [] for name in codes}
    with tempfile.TemporaryDirectory() as tmp:
        outs = {name: Path(tmp) / name for name in codes}
        for r in range(args.rounds):
            order = list(codes.items()) if r % 2 == 0 else list(codes.items())[::-1]
            for name, code in order:
                seconds = run_evaluation(code, outs[name], args.rail_dir)
                times[name].append(seconds)
                print(f"  round {r + 1}, {name:9s}: {seconds:6.1f} s (load {os.getloadavg()[0]:.2f})")
        med = {name: statistics.median(ts) for name, ts in times.items()}
        print("mccb evaluate all (25 LASA shapes + 3 RAIL skills, every method, 2 workers):")
        for name in codes:
            print(f"  {name:9s}: median {med[name]:6.1f} s of {', '.join(f'{t:.1f}' for t in times[name])}")
        if "reference" in codes:
            print(f"  ratio    : {med['reference'] / med['this']:.2f}x faster")
            for table in ("summary.csv", "per_demo.csv", "weights.csv"):
                print(f"  {table:12s}: {table_difference(outs['this'] / table, outs['reference'] / table)}")
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    ok = med["this"] <= TARGET_S
    print(f"  target (<= {TARGET_S:.0f} s):", "met" if ok else "MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
