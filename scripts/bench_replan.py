"""Benchmark of re-planning from an executed prefix (mccb.replanning) on RAIL picking.

A reproduction through demonstration 0's start, goal and magnets (nodes 31 and 64) is re-planned at
a random executed node in the first half of the motion (10 to 49), the second magnet moved 5 cm in a
random horizontal direction and, every other time, the goal 2 cm too: what ``mccb stress``'s
``mid_move`` asks of ``mccb-online``. Each re-plan is solved twice, side by side in this run:

* by :class:`mccb.replanning.MCCBReplanner` (one banded factorisation per member, made once, its
  leading block reused for every executed node; the members batched into one LAPACK solve);
* by the full re-solve it replaces, :func:`mccb.replanning.full_replan`
  (``model.reproduce`` with the executed nodes as via points: every member factorises anew).

Both for the default model (``MCCB()``: the leave-one-out ensemble at its chosen GMM size) and one
model (``weights="paper"``). Prints median, p99 and max per re-plan in wall-clock time and in the
thread's CPU time (``time.thread_time``: what the call computes, without the time the scheduler gave
other processes, which dominates the tails of a loaded machine), the ratio of the medians, the
largest difference between the two answers, and the load average. Targets (the default model):
median under 1 ms, p99 under 2 ms. BLAS is pinned to one thread.

Usage: ``python scripts/bench_replan.py [--rail-dir DIR] [--trials N]``. Exits 1 if a target is missed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

import mccb
from mccb.replanning import MCCBReplanner, full_replan

VIA = (31, 64)


def trials(D: np.ndarray, n: int, seed: int = 0) -> list[tuple[int, np.ndarray, dict]]:
    """``n`` re-plans: (executed node, goal, via points), the second magnet moved 5 cm."""
    rng = np.random.default_rng(seed)
    goal, via = D[0, -1], {v: D[0, v] for v in VIA}
    out = []
    for i in range(n):
        angle = rng.uniform(0.0, 2.0 * np.pi)
        moved = dict(via)
        moved[64] = via[64] + 0.05 * np.array([np.cos(angle), np.sin(angle), 0.0])
        new_goal = goal + (0.02 * np.array([np.sin(angle), np.cos(angle), 0.0]) if i % 2 else 0.0)
        out.append((int(rng.integers(10, 50)), new_goal, moved))
    return out


def measure(model: mccb.MCCB, D: np.ndarray, n: int) -> dict:
    t0 = time.perf_counter()
    planner = MCCBReplanner(model)
    X = planner.plan(D[0, 0], D[0, -1], {v: D[0, v] for v in VIA})
    planner.replan(X, 10, D[0, -1], {v: D[0, v] for v in VIA})  # the factorisation, made once
    setup = time.perf_counter() - t0
    fast, full, fast_cpu, full_cpu, diff = [], [], [], [], 0.0
    for k, goal, via in trials(D, n):  # interleaved, so both see the same machine
        c0, t0 = time.thread_time(), time.perf_counter()
        Y = planner.replan(X, k, goal, via)
        fast.append(time.perf_counter() - t0)
        fast_cpu.append(time.thread_time() - c0)
        c0, t0 = time.thread_time(), time.perf_counter()
        Z = full_replan(model, X, k, goal, via)
        full.append(time.perf_counter() - t0)
        full_cpu.append(time.thread_time() - c0)
        diff = max(diff, float(np.max(np.abs(Y - Z))))
    return {"fast": np.array(fast) * 1e3, "full": np.array(full) * 1e3, "fast_cpu": np.array(fast_cpu) * 1e3,
            "full_cpu": np.array(full_cpu) * 1e3, "diff": diff, "setup_ms": setup * 1e3,
            "members": planner.n_members}


def line(name: str, ms: np.ndarray) -> str:
    return (f"  {name:<34}: median {np.median(ms):7.3f} ms, p99 {np.percentile(ms, 99):7.3f} ms, "
            f"max {np.max(ms):7.3f} ms")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail-dir", default=None, help="folder with subject_5_picking.mat")
    parser.add_argument("--trials", type=int, default=500, help="re-plans per model (default 500)")
    args = parser.parse_args()
    threadpool_limits(1)
    D = mccb.preprocess(mccb.datasets.load_rail(mccb.datasets.rail_path("picking", args.rail_dir)), n_nodes=100)
    load_before = os.getloadavg()
    models = {"default MCCB() (ensemble)": mccb.MCCB(random_state=0).fit(D, via_nodes=list(VIA)),
              "one model (weights='paper')": mccb.MCCB(weights="paper", random_state=0).fit(D, via_nodes=list(VIA))}
    results = {name: measure(model, D, args.trials) for name, model in models.items()}
    load_after = os.getloadavg()
    print(f"re-planning benchmark: RAIL picking, 100 nodes, {args.trials} re-plans at nodes 10-49, "
          "the second magnet moved 5 cm")
    for name, r in results.items():
        print(f"{name}: {r['members']} member(s), factorised once in {r['setup_ms']:.1f} ms")
        print(line("re-plan (mccb.replanning)", r["fast"]))
        print(line("full re-solve (model.reproduce)", r["full"]))
        print(line("  the same, CPU time of the thread", r["fast_cpu"]))
        print(line("  full re-solve, CPU time", r["full_cpu"]))
        print(f"  {'speed-up (medians)':<34}: {np.median(r['full']) / np.median(r['fast']):7.1f} x; "
              f"max |difference| {r['diff']:.2e} m")
    default = results["default MCCB() (ensemble)"]["fast"]
    ok = np.median(default) < 1.0 and np.percentile(default, 99) < 2.0
    print(f"load average {load_before[0]:.2f} at the start, {load_after[0]:.2f} at the end "
          f"({os.cpu_count()} cores)")
    print("targets (default model: median < 1 ms, p99 < 2 ms):", "met" if ok else "MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
