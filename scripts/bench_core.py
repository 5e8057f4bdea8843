"""Benchmark of the MCCB core on RAIL picking (6 demos, 100 nodes, 3-D, via nodes 31 and 64).

Prints, measured side by side in this run:

* one equality-constrained reproduction (the banded KKT solve of
  ``MCCB.reproduce``) against the same QP solved by a fresh cvxpy problem per
  call (build + solve, as a user would without mccb); target: >= 100x faster;
* ``fit`` with the paper's balance (``weights="paper"``: GMMs, beta, the alpha
  search), with the default (``weights="auto"``, :data:`mccb.balancing.DEFAULT_BALANCE`,
  its GMM size chosen among 4 to 8 by its leave-one-out members, :mod:`mccb.components`),
  the default at the paper's fixed size (``n_components=5``), and the default with its
  leave-one-out models on a two-process pool (``executor=LocalExecutor(2)``);
  target: < 1 s each. BLAS is pinned to one thread per process.

With ``--reference DIR`` (a checkout of earlier code, e.g. ``git worktree add /tmp/ref 8e90d53``)
it also times the default fit of each RAIL skill (6 demos, 100 nodes; picking with via nodes 31
and 64) with that code and with this one, in fresh processes, in interleaved rounds (the order
alternating), and prints both, their ratio, the paper's model in the same processes and how
far the held-out errors of the choice of K differ. Target: the default fit <= 1 s.

Every run prints the machine's load average at its start and end (the machine is shared: its
absolute timings drift 2x, the ratios much less).

Usage: ``python scripts/bench_core.py [--rail-dir DIR] [--reference DIR] [--rounds R]``. Exits 1
if a target is missed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import cvxpy as cp
import numpy as np
from threadpoolctl import threadpool_limits

import mccb


ROOT = Path(__file__).resolve().parents[1]
SKILLS = {"picking": [31, 64], "pressing": [], "pushing": []}

#: Run in a fresh process on the code on PYTHONPATH: times the default fit and the paper's model.
WORKER = r"""
import json, sys, time
import mccb
from mccb.threads import single_threaded
skill, via, reps, rail_dir = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3]), sys.argv[4] or None
D = mccb.preprocess(mccb.datasets.load_rail(mccb.datasets.rail_path(skill, rail_dir)), n_nodes=100)
with single_threaded():
    mccb.MCCB(random_state=0).fit(D, via_nodes=via)  # warm-up: imports, caches, compiled kernels
    out = {"default": [], "paper": []}
    for _ in range(reps):
        t0 = time.perf_counter()
        model = mccb.MCCB(random_state=0).fit(D, via_nodes=via)
        out["default"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        mccb.MCCB(n_components=5, weights="paper", random_state=0).fit(D, via_nodes=via)
        out["paper"].append(time.perf_counter() - t0)
out["K"] = int(model.n_components_)
out["errors"] = [float(e) for e in model.component_search_.errors]
out["alpha"] = [float(a) for a in model.alpha_]
print(json.dumps(out))
"""


def run_worker(code: Path, skill: str, reps: int, rail_dir: str | None) -> dict:
    """The default fit of ``skill`` timed by :data:`WORKER` on the code in ``code`` (fresh process)."""
    env = dict(os.environ, PYTHONPATH=str(code))
    done = subprocess.run([sys.executable, "-c", WORKER, skill, json.dumps(SKILLS[skill]), str(reps), rail_dir or ""],
                          env=env, capture_output=True, text=True, check=True, cwd=code)
    return json.loads(done.stdout.strip().splitlines()[-1])


def compare_with_reference(reference: Path, rounds: int, reps: int, rail_dir: str | None) -> bool:
    """Interleaved rounds of the default fit on the reference code and on this one; prints the
    medians, their ratio and the agreement of the results. Returns whether the 1 s target is met."""
    print(f"default fit against the reference {reference} ({rounds} rounds of {reps} fits per code and "
          f"skill, in fresh processes, the order alternating)")
    met = True
    for skill in SKILLS:
        runs: dict[str, list[dict]] = {"reference": [], "this": []}
        for r in range(rounds):
            order = [("reference", reference), ("this", ROOT)]
            for name, code in (order if r % 2 == 0 else order[::-1]):
                runs[name].append(run_worker(code, skill, reps, rail_dir))
        med = {name: statistics.median([t for run in rs for t in run["default"]]) for name, rs in runs.items()}
        paper = statistics.median([t for run in runs["this"] for t in run["paper"]])
        old, new = runs["reference"][0], runs["this"][0]
        drift = max(abs(a - b) / abs(b) for a, b in zip(new["errors"], old["errors"]))
        same_alpha = new["alpha"] == old["alpha"]
        print(f"  {skill:9s}: reference {med['reference']:6.3f} s, this {med['this']:6.3f} s "
              f"({med['reference'] / med['this']:4.2f}x faster; target <= 1 s); the paper's model {paper:.3f} s "
              f"(the default {med['this'] / paper:.1f}x it)")
        print(f"             K {new['K']} (reference {old['K']}), held-out SSE of the choice of K "
              f"{[round(e, 6) for e in new['errors']]}, largest relative difference {drift:.1e}; "
              f"alpha {'identical' if same_alpha else 'DIFFERENT'}")
        met = met and med["this"] <= 1.0
    return met


def fresh_cvxpy_reproduction(model: mccb.MCCB, start, goal, via) -> np.ndarray:
    """The same problem, eqs. (12)-(16), built and solved from scratch with cvxpy."""
    T, n = model.n_nodes_, model.n_dims_
    x = cp.Variable(T * n)
    cost = sum(w * cp.sum_squares(c.M @ x - c.m) for w, c in zip(model.weights_, model.encoding_.costs) if w > 0)
    constraints = [x[0:n] == start, x[(T - 1) * n :] == goal]
    constraints += [x[k * n : (k + 1) * n] == p for k, p in via.items()]
    cp.Problem(cp.Minimize(cost), constraints).solve(solver="CLARABEL")
    return np.asarray(x.value).reshape(T, n)


def timed(fn, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail-dir", default=None, help="folder with subject_5_picking.mat")
    parser.add_argument("--reference", type=Path, default=None, help="a checkout of earlier code to time against")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds against --reference")
    parser.add_argument("--reps", type=int, default=3, help="fits per process against --reference")
    args = parser.parse_args()
    print(f"load average at the start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    raw = mccb.datasets.load_rail(mccb.datasets.rail_path("picking", args.rail_dir))
    D = mccb.preprocess(raw, n_nodes=100)
    via_nodes = [31, 64]

    threadpool_limits(1)
    fit_time, model = timed(lambda: mccb.MCCB(weights="paper", random_state=0).fit(D, via_nodes=via_nodes), 5)
    auto_time, auto = timed(lambda: mccb.MCCB(weights="auto", random_state=0).fit(D, via_nodes=via_nodes), 5)
    k5_time, _ = timed(lambda: mccb.MCCB(n_components=5, random_state=0).fit(D, via_nodes=via_nodes), 5)
    from mccb.parallel import LocalExecutor

    with LocalExecutor(2) as pool:
        pool_time, _ = timed(lambda: mccb.MCCB(random_state=0).fit(D, via_nodes=via_nodes, executor=pool), 5)
    start, goal, via = D[0, 0], D[0, -1], {k: D[0, k] for k in via_nodes}
    model.reproduce(start, goal, via)  # warm caches
    kkt_time, X_kkt = timed(lambda: model.reproduce(start, goal, via), 200)
    def cold():
        model._equality._factors.clear()  # as the first call with new via nodes: factorise again
        return model.reproduce(start, goal, via)

    cold_time, _ = timed(cold, 200)
    cvx_time, X_cvx = timed(lambda: fresh_cvxpy_reproduction(model, start, goal, via), 10)
    ratio = cvx_time / kkt_time
    cold_ratio = cvx_time / cold_time
    agree = float(np.max(np.abs(X_kkt - X_cvx)))

    print("mccb core benchmark: RAIL picking, 6 demos x 100 nodes x 3-D, via nodes 31 and 64")
    print(f"  reproduce (banded KKT)        : {kkt_time * 1e3:9.3f} ms  (median of 200)")
    print(f"  reproduce, new via nodes      : {cold_time * 1e3:9.3f} ms  (factorisation included)")
    print(f"  fresh cvxpy problem per call  : {cvx_time * 1e3:9.3f} ms  (median of 10)")
    print(f"  speed-up                      : {ratio:9.1f} x   (target >= 100 x); {cold_ratio:.1f} x with the factorisation")
    print(f"  max |KKT - cvxpy|             : {agree:9.2e} m")
    print(f"  fit(weights='paper')          : {fit_time:9.3f} s   (median of 5, target < 1 s)")
    print(f"    alpha = {np.round(model.alpha_, 4).tolist()}, beta = {np.round(model.beta_, 4).tolist()}, "
          f"{model.alpha_search_.n_evaluations} evaluations")
    search = auto.component_search_
    print(f"  fit(weights='auto')           : {auto_time:9.3f} s   (median of 5, target < 1 s; "
          f"balance {mccb.balancing.DEFAULT_BALANCE!r}, {auto_time / fit_time:.2f} x the paper's)")
    print(f"    K = {auto.n_components_} of {list(search.candidates)} (held-out SSE "
          f"{np.round(search.errors, 4).tolist()}), alpha = {np.round(auto.alpha_, 4).tolist()}")
    print(f"  fit(n_components=5)           : {k5_time:9.3f} s   (the default at the paper's K: N + 1 fits)")
    print(f"  fit(weights='auto'), 2 procs  : {pool_time:9.3f} s   (executor=LocalExecutor(2): "
          f"{auto_time / pool_time:.2f} x faster than in one process)")
    ok = min(ratio, cold_ratio) >= 100 and fit_time < 1.0 and auto_time < 1.0
    if args.reference is not None:
        ok = compare_with_reference(args.reference.resolve(), args.rounds, args.reps, args.rail_dir) and ok
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("  targets:", "met" if ok else "MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
