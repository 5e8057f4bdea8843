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

Usage: ``python scripts/bench_core.py [--rail-dir DIR]``. Exits 1 if a target is missed.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import cvxpy as cp
import numpy as np
from threadpoolctl import threadpool_limits

import mccb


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
    args = parser.parse_args()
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
    print("  targets:", "met" if ok else "MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
