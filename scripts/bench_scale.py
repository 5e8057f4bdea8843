"""How the MCCB pipeline grows with the number of nodes T (100 to 10,000), with references.

Six demonstrations of RAIL picking, resampled to T nodes by :func:`mccb.preprocess`
(which also aligns them by DTW and smooths them), via nodes at the paper's
31/99 and 64/99 of the way. For each T it prints the median time and the peak
memory (tracemalloc: every numpy allocation) of

* ``preprocess`` (resample, DTW-align, smooth);
* ``fit(weights="paper")``: one model (GMMs, beta, the alpha search), the model the
  solver rows below use;
* ``fit(weights="auto")``: the default, the leave-one-out ensemble of
  :mod:`mccb.ensemble` at the GMM size its members choose (:mod:`mccb.components`:
  |K| N paper fits on at most 100 nodes, then N + 1 at T), with the time of its
  choice of K and of its encodings alone (EM and GMR, no alpha search) within it,
  and at T = 10,000 the same fit on two processes;
* ``reproduce`` with new via nodes (the banded factorisation included);
* ``reproduce`` with bounds: a lower bound lifting the path between the picks by
  1 cm and ``max_step`` at 0.8 of the free path's largest step
  (:class:`mccb.solvers.BoundedSolver`, certified optimality gap),

and the log-log slope of each between consecutive sizes and from 100 to 10,000.
References measured in the same run: the previous DTW (anti-diagonal tables,
quadratic in time and memory) where it fits in memory, the cvxpy/Clarabel path
at T = 1,000 (a cached, compiled problem), and a fresh cvxpy problem per call at
T = 100 against :meth:`mccb.MCCB.reproduce_batch`. It also checks that the
multiscale DTW paths equal the exact ones at 1,000 and 3,000 nodes.

Usage: ``python scripts/bench_scale.py [--rail-dir DIR] [--sizes 100,1000,3000,10000]``.
Exits 1 if a target is missed. Timings on a shared machine drift; the load
average is printed at the start and the end, and the CPU time of this process
beside the wall time of preprocess and fit (on a busy machine the wall time
includes the time the process waited for a core).
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import statistics
import sys
import time
import tracemalloc

import numpy as np
from scipy.spatial.distance import cdist

import mccb
import mccb.model
from mccb import metrics
from mccb.constraints import Bounds
from mccb.parallel import LocalExecutor
from mccb.preprocessing import moving_average, resample
from mccb.solvers import ConvexSolver
from mccb.threads import single_threaded

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_core import fresh_cvxpy_reproduction  # noqa: E402  (the reference of bench_core.py)

STAGES = ("preprocess", "fit", "fit_ensemble", "reproduce", "bounded")


CPU: dict[int, dict[str, float]] = {}  # T -> stage -> median CPU seconds of this process


def timed(fn, repeat: int, cpu_key: tuple[int, str] | None = None) -> tuple[float, object]:
    times, cpus, out = [], [], None
    for _ in range(repeat):
        gc.collect()
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    if cpu_key is not None:
        CPU.setdefault(cpu_key[0], {})[cpu_key[1]] = statistics.median(cpus)
    return statistics.median(times), out


class Attributed:
    """Seconds spent in named functions of :mod:`mccb.model` while the block runs (wrapped in place).

    ``fit_subsets`` as :mod:`mccb.model` calls it directly is the choice of K (its |K| N fits);
    ``encode_many`` is every model's encoding (the GMMs' EM, GMR at every row, the cost terms); its
    count is the encodings, one per set of demonstrations it is given.
    """

    def __init__(self, *names: str) -> None:
        self.names, self.seconds, self.calls = names, dict.fromkeys(names, 0.0), dict.fromkeys(names, 0)

    def __enter__(self) -> "Attributed":
        self._saved = {n: getattr(mccb.model, n) for n in self.names}
        for n, fn in self._saved.items():
            def timed_call(*args, _n=n, _fn=fn, **kwargs):
                t0 = time.perf_counter()
                try:
                    return _fn(*args, **kwargs)
                finally:
                    self.seconds[_n] += time.perf_counter() - t0
                    self.calls[_n] += len(args[0]) if _n == "encode_many" else 1
            setattr(mccb.model, n, timed_call)
        return self

    def __exit__(self, *exc) -> None:
        for n, fn in self._saved.items():
            setattr(mccb.model, n, fn)


def peak_memory(fn) -> float:
    """Peak bytes allocated (tracemalloc) while fn runs, beyond what was allocated before."""
    gc.collect()
    tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    fn()
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    return float(peak)


def old_dtw_path(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """The previous implementation: two (T+1)^2 tables, anti-diagonal loop, Python backtrack."""
    D = metrics._accumulate(cdist(X, Y), np.add)
    i, j = D.shape[0] - 1, D.shape[1] - 1
    steps = [(i - 1, j - 1)]
    while i > 1 or j > 1:
        move = int(np.argmin((D[i - 1, j - 1], D[i - 1, j], D[i, j - 1])))
        i, j = (i - 1, j - 1) if move == 0 else (i - 1, j) if move == 1 else (i, j - 1)
        steps.append((i - 1, j - 1))
    return np.asarray(steps[::-1])


def old_preprocess(raw, T: int) -> np.ndarray:
    R = [resample(X, T) for X in raw]
    out = [R[0]]
    for X in R[1:]:
        path = old_dtw_path(R[0], X)
        acc = np.zeros((T, X.shape[1]))
        np.add.at(acc, path[:, 0], X[path[:, 1]])
        out.append(acc / np.bincount(path[:, 0], minlength=T)[:, None])
    return np.stack([moving_average(X) for X in out])


def slope(xs, ys) -> float:
    return math.log(ys[-1] / ys[0]) / math.log(xs[-1] / xs[0])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail-dir", default=None, help="folder with subject_5_picking.mat")
    parser.add_argument("--sizes", default="100,1000,3000,10000", help="comma-separated node counts")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    load0 = os.getloadavg()
    raw = mccb.datasets.load_rail(mccb.datasets.rail_path("picking", args.rail_dir))
    print(f"mccb scale benchmark: RAIL picking, {len(raw)} demos x T nodes x 3-D; "
          f"load average {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} (1, 5, 15 min) on {os.cpu_count()} CPUs")

    times = {s: [] for s in STAGES}
    mems = {s: [] for s in STAGES}
    notes: list[str] = []
    ref_lines: list[str] = []
    ratios: dict[str, float] = {}
    ens_parts: dict[int, tuple[float, float, int]] = {}  # T -> the default's fit: choice of K s, encodings s, count
    for T in sizes:
        rep = 5 if T <= 1000 else 3 if T <= 3000 else 1
        via_nodes = [round(31 * (T - 1) / 99), round(64 * (T - 1) / 99)]
        t_pre, D = timed(lambda: mccb.preprocess(raw, n_nodes=T), rep, (T, "preprocess"))
        m_pre = peak_memory(lambda: mccb.preprocess(raw, n_nodes=T))
        fit = lambda: mccb.MCCB(weights="paper", random_state=0).fit(D, via_nodes=via_nodes)  # noqa: E731
        t_fit, model = timed(fit, max(1, rep // 2), (T, "fit"))
        m_fit = peak_memory(fit)
        fit_ens = lambda: mccb.MCCB(weights="auto", random_state=0).fit(D, via_nodes=via_nodes)  # noqa: E731
        with Attributed("fit_subsets", "encode_many") as parts:
            t_ens, ens = timed(fit_ens, 1, (T, "fit_ensemble"))
        n_choice = len(ens.component_search_.candidates) * len(D)
        notes.append(f"T={T}: the default's fit {t_ens:.3f} s: its choice of K ({n_choice} fits "
                     f"on at most 100 nodes) {parts.seconds['fit_subsets']:.3f} s; its {parts.calls['encode_many']} "
                     f"encodings alone (EM, GMR; no alpha search) {parts.seconds['encode_many']:.3f} s")
        ens_parts[T] = (parts.seconds["fit_subsets"], parts.seconds["encode_many"], parts.calls["encode_many"])
        if T == 10000:
            with LocalExecutor(2) as pool:
                t_pool, _ = timed(lambda: mccb.MCCB(weights="auto", random_state=0).fit(
                    D, via_nodes=via_nodes, executor=pool), 1)
            ref_lines.append(f"  fit(weights='auto') on two processes (executor=LocalExecutor(2)), T=10000: "
                             f"{t_pool:.3f} s against {t_ens:.3f} s in one")
        m_ens = peak_memory(fit_ens)
        start, goal = D[0, 0], D[0, -1]
        new_via = {round(0.5 * (T - 1)): D[1, round(0.5 * (T - 1))]}

        def cold():
            model._equality._factors.clear()  # new via nodes: factorise again
            return model.reproduce(start, goal, new_via)

        t_rep, free = timed(cold, 20 if T <= 1000 else 5)
        m_rep = peak_memory(cold)
        via = {k: D[0, k] for k in via_nodes}
        free = model.reproduce(start, goal, via)
        lower = np.full((T, 3), -np.inf)
        lower[int(0.4 * T) : int(0.56 * T), 2] = free[int(0.4 * T) : int(0.56 * T), 2] + 0.01
        step = float(np.max(np.linalg.norm(np.diff(free, axis=0), axis=1))) * 0.8
        bounded = lambda: model.reproduce(start, goal, via, lower=lower, max_step=step)  # noqa: E731
        bounded()  # index sets built once per constraint structure
        t_bnd, Xb = timed(bounded, 3 if T <= 3000 else 1)
        report = model.last_solve_report
        m_bnd = peak_memory(bounded)
        for s, t, mem in zip(STAGES, (t_pre, t_fit, t_ens, t_rep, t_bnd), (m_pre, m_fit, m_ens, m_rep, m_bnd)):
            times[s].append(t)
            mems[s].append(mem)
        notes.append(f"T={T}: alpha search {model.alpha_search_.n_evaluations} evaluations; bounded: "
                     f"{report.iterations} iterations, certified gap {report.relative_gap:.1e}, "
                     f"largest violation {report.max_violation:.1e} m")

        # references
        if T <= 3000:
            t_old, D_old = timed(lambda: old_preprocess(raw, T), 1 if T > 100 else 5)
            m_old = peak_memory(lambda: old_preprocess(raw, T))
            same = float(np.max(np.abs(D_old - D)))
            ref_lines.append(f"  previous DTW preprocess, T={T:>6}: {t_old * 1e3:10.1f} ms  {m_old / 2**20:8.1f} MiB  "
                             f"({t_old / t_pre:.1f}x the time of today's; max |difference| {same:.1e} m)")
        if T in (1000, 3000):
            R = np.stack([resample(X, T) for X in raw])
            _, exact = metrics._windowed_dtw(R[0], R[1:], *metrics._full_window(T, T, len(R) - 1), want_path=True)
            _, fast = metrics.multiscale_dtw_ranges(R[0], R[1:])
            n_same = sum(np.array_equal(exact[b], fast[b]) for b in range(len(R) - 1))
            ref_lines.append(f"  multiscale DTW paths equal to exact DTW, T={T}: {n_same}/{len(R) - 1}")
        if T == 1000:
            cvx = ConvexSolver(model.encoding_.costs, model.weights_)
            points = model.constraints(start, goal, via)
            bnds = Bounds.from_user(lower, None, step, T, 3)
            cvx.solve(points, bnds)  # compile once
            pairs = [(timed(lambda: cvx.solve(points, bnds), 1), timed(bounded, 1)) for _ in range(7)]  # interleaved
            t_cvx = statistics.median(p[0][0] for p in pairs)
            t_ours = statistics.median(p[1][0] for p in pairs)
            Xc = pairs[0][0][1]
            J = lambda X: float(model.cost(X) @ model.weights_)  # noqa: E731
            ratios["bounded"] = t_cvx / t_ours
            ref_lines.append(f"  cvxpy/Clarabel bounded reproduce (compiled), T=1000: {t_cvx * 1e3:.1f} ms; "
                             f"BoundedSolver {t_ours * 1e3:.1f} ms (7 interleaved runs each) -> "
                             f"{ratios['bounded']:.1f}x faster (target >= 10x); "
                             f"objective {J(Xb):.6f} vs cvxpy {J(Xc):.6f}")
        if T == 100:
            rng = np.random.default_rng(0)
            B = 1000
            pick = lambda k: D[rng.integers(0, len(D), B), k] + 0.005 * rng.normal(size=(B, 3))  # noqa: E731
            starts, goals, vias = pick(0), pick(T - 1), {k: pick(k) for k in via_nodes}
            model.reproduce_batch(starts, goals, vias)
            t_batch, _ = timed(lambda: model.reproduce_batch(starts, goals, vias), 5)
            with single_threaded():
                t_fresh, _ = timed(lambda: fresh_cvxpy_reproduction(model, starts[0], goals[0],
                                                                    {k: v[0] for k, v in vias.items()}), 10)
            ratios["batch"] = t_fresh / (t_batch / B)
            ref_lines.append(f"  reproduce_batch, T=100, B={B}: {t_batch / B * 1e6:.2f} us per trajectory; fresh "
                             f"cvxpy problem per call {t_fresh * 1e3:.2f} ms -> {ratios['batch']:.0f}x (target >= 1000x)")
        print(f"  T={T:>6} done: preprocess {t_pre:.3f} s (CPU {CPU[T]['preprocess']:.3f} s), fit {t_fit:.3f} s "
              f"(CPU {CPU[T]['fit']:.3f} s), ensemble fit {t_ens:.3f} s, reproduce {t_rep * 1e3:.2f} ms, "
              f"bounded {t_bnd * 1e3:.1f} ms", flush=True)

    print()
    head = "".join(f"{'T=' + format(T, ','):>20}" for T in sizes)
    print(f"  {'stage':<12}{head}   slopes (consecutive; 100->10,000)")
    ok = True
    for s in STAGES:
        for kind, vals, unit, scale in (("time", times[s], "s", 1.0), ("memory", mems[s], "MiB", 2.0**-20)):
            cells = "".join(f"{v * scale:>16.4g} {unit:<3}" for v in vals)
            pair = [math.log(b / a) / math.log(y / x) for a, b, x, y in zip(vals, vals[1:], sizes, sizes[1:])]
            overall = slope(sizes, vals) if len(sizes) > 1 else float("nan")
            ok &= overall <= 1.1
            print(f"  {s + ' ' + kind:<18}{cells}   {', '.join(f'{p:.2f}' for p in pair)}; {overall:.2f}")
    print()
    for line in notes:
        print("  " + line)
    print("\n references, same run:")
    for line in ref_lines:
        print(line)
    if 10000 in sizes:
        k = sizes.index(10000)
        pre_ok, fit_ok = times["preprocess"][k] < 1.0, times["fit"][k] < 2.0
        ens_ok = times["fit_ensemble"][k] < 2.0
        ok &= pre_ok and fit_ok and ens_ok
        print(f"\n  T=10,000: preprocess {times['preprocess'][k]:.3f} s (target < 1 s: {'met' if pre_ok else 'MISSED'}), "
              f"fit(weights='paper') {times['fit'][k]:.3f} s (target < 2 s: {'met' if fit_ok else 'MISSED'}), "
              f"fit(weights='auto'), the ensemble, {times['fit_ensemble'][k]:.3f} s "
              f"(target < 2 s: {'met' if ens_ok else 'MISSED'})")
        if not ens_ok and 100 in sizes:
            k0 = sizes.index(100)
            print(f"  the 2 s at T=10,000 is below the default's own cost at T=100 in this run "
                  f"({times['fit_ensemble'][k0]:.3f} s, of which its choice of K, the same at any T, "
                  f"{ens_parts[100][0]:.3f} s); at T=10,000 its {ens_parts[10000][2]} encodings alone, with no alpha search, "
                  f"took {ens_parts[10000][1]:.3f} s")
    ok &= ratios.get("bounded", 10) >= 10 and ratios.get("batch", 1000) >= 1000
    load1 = os.getloadavg()
    print(f"  load average at the end {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    print("  targets (slopes <= 1.1 overall, T=10,000 times, ratios):", "met" if ok else "MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
