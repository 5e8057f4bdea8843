"""Which balancing objective carries over to new situations? (issue 11)

Runs every balance of :data:`mccb.balancing.BALANCES` next to the four fixed
weightings, the ProMP and the DMP on LASA (25 shapes), picking, pressing and
pushing, under

* the paper's protocol (``train``): fit on all N demonstrations, reproduce each
  one under its own start, goal (and via) points;
* nested leave-one-out (``loo``): for each k, fit on the N - 1 others -- every
  alpha selection, including its own inner leave-one-out, sees only those
  N - 1 -- and reproduce demonstration k.

Preprocessing and scoring are those of ``mccb evaluate``
(:mod:`mccb.evaluation.protocol`): the fixed weightings, "paper", ProMP and DMP
rows reproduce its tables. Prints mean and median SSE per method, dataset and
protocol, and the fit time of each balance on RAIL picking (6 demonstrations x
100 nodes, median of 3, BLAS pinned to one thread).

Usage::

    nice python scripts/balance_study.py [--out DIR] [--workers 2] [--datasets lasa,picking,...]

``--out`` keeps the per-demonstration SSEs and every alpha (``sse.csv``,
``alphas.csv``) for a closer look.

Round 2 (:data:`STUDY`, study-only): ensembles of reproductions (a convex
combination of feasible reproductions meets every start, goal and via point
exactly; :class:`Ensemble` asserts it on every reproduction), a larger covariance
ridge, paper-k over K in {4, 5, 6}, and bagging (``ens-bag``: the mean reproduction
of the paper's MCCB fitted on each leave-one-out subset of the training fold,
the library's default of round 2, :mod:`mccb.ensemble` at K = 5).

Round 3 (issue 11, the sim's RAIL picking lift): bagging at K = 6 and 7
(``ens-bag-k6``, ``ens-bag-k7``) and bagging with K chosen by the members' own
held-out error among 4..8 or 3..7 (``ens-cvk``, ``ens-cvk37``). ``ens-cvk`` is the
library's default now (``MCCB(weights="ensemble")``, ``n_components="auto"``:
:mod:`mccb.components`), row ``ensemble``; the two are separate implementations of
one estimator and must agree. The full table::

    V=paper,$(python -c "import sys; sys.path.insert(0, 'scripts'); import balance_study as b; print(','.join(b.STUDY))")
    nice -n 19 python scripts/balance_study.py --workers 1 --protocols loo,train --variants $V --out /tmp/bal2
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from mccb.balancing import BALANCES, DEFAULT_BALANCE, BalanceProblem
from mccb.ensemble import ENSEMBLE
from mccb.evaluation.protocol import (
    DATASETS,
    N_COMPONENTS,
    constraints_of,
    fit_methods,
    load_demonstrations,
    skills_of,
    via_nodes_of,
)
from mccb.model import MCCB, _balancing_nodes

FIXED = ("cartesian", "tangent", "laplacian", "uniform")
BASELINES = ("promp", "dmp")
#: Alpha objectives on the paper's encoding (5 components per coordinate).
VARIANTS = tuple(BALANCES)
ROWS = (*FIXED, *VARIANTS, ENSEMBLE, "paper-k")


#: Study-only variant (not in the library: too slow to fit, ~100 trial GMM fits):
#: each coordinate's GMM size by leave-one-out likelihood, then the paper's alpha.
K_VARIANT = "paper-k"
K_CANDIDATES = (2, 3, 4, 5, 6)


def select_components(train: np.ndarray, coords, candidates=K_CANDIDATES, max_iter: int = 30) -> tuple[int, ...]:
    """Per coordinate, the GMM size whose GMR best predicts a held-out training demonstration.

    Score of K: sum over j of the Gaussian log density of demonstration j's rows
    :math:`A_c X_d^j` under the GMR mean and covariance fitted on the others.
    """
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    from mccb.gmr import GaussianMixtureRegression

    warnings.filterwarnings("ignore", category=ConvergenceWarning)  # trial fits stop at max_iter on purpose
    N, T, n = train.shape
    chosen = []
    for coord in coords:
        A = coord.operator(T)
        Y = np.stack([np.asarray(A @ X) for X in train])
        t_rows = np.arange(A.shape[0]) / (T - 1)
        scores = []
        for K in candidates:
            score = 0.0
            for j in range(N):
                rest = np.delete(Y, j, axis=0).reshape(-1, n)
                g = GaussianMixtureRegression(n_components=K, random_state=0, max_iter=max_iter)
                pred = g.fit(np.tile(t_rows, N - 1), rest).predict(t_rows)
                L = np.linalg.cholesky(pred.covariance)
                z = np.linalg.solve(L, (Y[j] - pred.mean)[..., None])[..., 0]
                score += -0.5 * np.sum(z**2) - np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)))
            scores.append(score)
        chosen.append(int(candidates[int(np.argmax(scores))]))
    return tuple(chosen)


def fit_paper_k(train: np.ndarray, via_nodes, candidates=K_CANDIDATES) -> tuple[MCCB, tuple[int, ...]]:
    """The paper's balance on an encoding whose GMM sizes (among ``candidates``) were chosen on ``train`` alone."""
    from mccb.balancing import scaling_factors
    from mccb.model import Encoding, encode

    model = MCCB(n_components=N_COMPONENTS, weights="cartesian", random_state=0).fit(train, via_nodes=list(via_nodes))
    coords = model._coordinates()
    Ks = select_components(train, coords, candidates)
    parts = [encode(train, [c], K, 1e-6, 0) for c, K in zip(coords, Ks)]
    model.encoding_ = Encoding(costs=tuple(p.costs[0] for p in parts), gmms=tuple(p.gmms[0] for p in parts))
    model.beta_ = scaling_factors(model.encoding_.costs, train)
    model._init_solvers()
    nodes = _balancing_nodes(via_nodes, train.shape[1])
    problem = BalanceProblem(train, nodes, model._equality, model.beta_, lambda d: None, int(model.alpha_resolution))
    return model.with_weights(problem.result("paper").alpha / model.beta_), Ks


# --------------------------------------------------------------------------
# Study-only variants, round 2 (issue 11): ensembles of reproductions, covariance
# ridge, restricted paper-k. Each is a function (train, via_nodes, cache) -> reproducer;
# ``cache`` shares the fitted members of one training fold between variants (a fresh
# dict for the fit-time measurement, so each time counts every fit its variant needs).
# --------------------------------------------------------------------------

#: Largest constraint error an ensemble may make (metres / LASA units), checked on every reproduction.
CONSTRAINT_TOL = 1e-8


class Ensemble:
    """The convex combination :math:`X = \\sum_m c_m X_r^{(m)}` of members' reproductions.

    Each member meets the start, goal and via points exactly, so their convex
    combination does too (the constraints are affine); :meth:`reproduce` checks it.
    """

    def __init__(self, members, coefs=None):
        self.members = list(members)
        c = np.full(len(self.members), 1.0 / len(self.members)) if coefs is None else np.asarray(coefs, float)
        assert np.all(c >= 0) and abs(c.sum() - 1.0) < 1e-12, c
        self.coefs = c

    def reproduce(self, start, goal, via=None):
        X = sum(c * m.reproduce(start, goal, via) for c, m in zip(self.coefs, self.members))
        err = max(np.max(np.abs(X[0] - start)), np.max(np.abs(X[-1] - goal)),
                  max((np.max(np.abs(X[k] - v)) for k, v in (via or {}).items()), default=0.0))
        assert err < CONSTRAINT_TOL, f"ensemble constraint error {err:.3g}"
        return X


def _paper_model(train, via_nodes, cache, K=N_COMPONENTS, reg=1e-6):
    """MCCB(weights="paper") with K components and ridge ``reg``, fitted once per fold."""
    key = ("paper", K, reg)
    if key not in cache:
        cache[key] = MCCB(n_components=K, weights="paper", reg_covar=reg, random_state=0).fit(
            train, via_nodes=list(via_nodes))
    return cache[key]


def _with_alpha(train, via_nodes, alpha, K=N_COMPONENTS):
    """MCCB on ``train`` with the given preferential weights: w = alpha / beta of this encoding."""
    base = MCCB(n_components=K, weights="cartesian", random_state=0).fit(train, via_nodes=list(via_nodes))
    return base.with_weights(np.asarray(alpha) / base.beta_)


def _uniform_of(model):
    return model.with_weights("uniform")


def _top_grid(train, via_nodes, cache, m=5, K=N_COMPONENTS):
    """The m grid alphas (and the uniform point) of least training SSE, as models."""
    from mccb.balancing import simplex_grid

    base = _paper_model(train, via_nodes, cache, K)
    nodes = _balancing_nodes(via_nodes, train.shape[1])
    problem = BalanceProblem(train, nodes, base._equality, base.beta_, lambda d: None, int(base.alpha_resolution))
    grid = np.vstack([simplex_grid(len(base.beta_), int(base.alpha_resolution)), problem.uniform_alpha])
    err = np.array([np.sum(problem.training_errors(a)) for a in grid])
    return [base.with_weights(a / base.beta_) for a in grid[np.argsort(err)[:m]]], np.sort(err)[:m]


def _paper_k(train, via_nodes, cache, candidates):
    key = ("paper-k", tuple(candidates))
    if key not in cache:
        cache[key] = fit_paper_k(train, via_nodes, candidates)[0]
    return cache[key]


STUDY: dict = {
    # the paper's alpha and uniform weights, one encoding (K = 5), reproductions averaged
    "ens-pu": lambda D, v, c: Ensemble([_paper_model(D, v, c), _uniform_of(_paper_model(D, v, c))]),
    # the 5 best grid alphas of the paper's search, reproductions averaged
    "ens-top5": lambda D, v, c: Ensemble(_top_grid(D, v, c, 5)[0]),
    # the paper's MCCB at K = 3..7 components, reproductions averaged
    "ens-k37": lambda D, v, c: Ensemble([_paper_model(D, v, c, K) for K in (3, 4, 5, 6, 7)]),
    "ens-k456": lambda D, v, c: Ensemble([_paper_model(D, v, c, K) for K in (4, 5, 6)]),
    # the paper's MCCB with a larger covariance ridge (GMM and GMR, relative to each axis' variance)
    "reg-1e-4": lambda D, v, c: _paper_model(D, v, c, reg=1e-4),
    "reg-1e-3": lambda D, v, c: _paper_model(D, v, c, reg=1e-3),
    "reg-1e-2": lambda D, v, c: _paper_model(D, v, c, reg=1e-2),
    # paper-k with K among {4, 5, 6} only
    "paper-k456": lambda D, v, c: _paper_k(D, v, c, (4, 5, 6)),
    # wider / other K ranges of the K ensemble
    "ens-k28": lambda D, v, c: Ensemble([_paper_model(D, v, c, K) for K in range(2, 9)]),
    "ens-k39": lambda D, v, c: Ensemble([_paper_model(D, v, c, K) for K in range(3, 10)]),
    # the K ensemble with a larger ridge
    "ens-k37-r1e-2": lambda D, v, c: Ensemble([_paper_model(D, v, c, K, 1e-2) for K in (3, 4, 5, 6, 7)]),
    "ens-k37-r1e-4": lambda D, v, c: Ensemble([_paper_model(D, v, c, K, 1e-4) for K in (3, 4, 5, 6, 7)]),
    # K ensemble and ridge ensemble together: K 3..7 at ridge 1e-6 and 1e-2
    "ens-k37-r2": lambda D, v, c: Ensemble([_paper_model(D, v, c, K, r) for K in (3, 4, 5, 6, 7)
                                            for r in (1e-6, 1e-2)]),
    # the K ensemble plus paper-k456
    "ens-k37-pk": lambda D, v, c: Ensemble([*(_paper_model(D, v, c, K) for K in (3, 4, 5, 6, 7)),
                                            _paper_k(D, v, c, (4, 5, 6))]),
    # bagging of reproductions: the paper's MCCB fitted on each leave-one-out subset of the training fold
    "ens-bag": lambda D, v, c: Ensemble([_paper_model(np.delete(D, j, axis=0), v, {}) for j in range(len(D))]),
    # bagging plus the model of the whole training fold
    "ens-bag-full": lambda D, v, c: Ensemble([_paper_model(D, v, c),
                                              *(_paper_model(np.delete(D, j, axis=0), v, {}) for j in range(len(D)))]),
    # bagging, every subset's encoding with the whole fold's paper alpha (w_j = alpha / beta_j): one alpha search
    "ens-bag-a": lambda D, v, c: Ensemble([_with_alpha(np.delete(D, j, axis=0), v, _paper_model(D, v, c).alpha_)
                                           for j in range(len(D))]),
    # bagging with diverse GMM sizes: subset j gets K = (4, 5, 6)[j mod 3]
    "ens-bag-k": lambda D, v, c: Ensemble([_paper_model(np.delete(D, j, axis=0), v, {}, (4, 5, 6)[j % 3])
                                           for j in range(len(D))]),
    # bagging with the K ensemble 4..6 inside each subset (3 N fits)
    "ens-bag-k456": lambda D, v, c: Ensemble([_paper_model(np.delete(D, j, axis=0), v, {}, K)
                                              for j in range(len(D)) for K in (4, 5, 6)]),
    # round 3 (issue 11, the sim's picking lift): bagging at a fixed larger GMM size
    "ens-bag-k6": lambda D, v, c: _bag(D, v, c, 6),
    "ens-bag-k7": lambda D, v, c: _bag(D, v, c, 7),
    # bagging with K chosen by the members' own cross-validation error (member j never saw demo j)
    "ens-cvk": lambda D, v, c: _bag_cv_k(D, v, c, (4, 5, 6, 7, 8)),
    "ens-cvk37": lambda D, v, c: _bag_cv_k(D, v, c, (3, 4, 5, 6, 7)),
}


def _members(D, v, cache, K):
    """The paper's MCCB on each leave-one-out subset of ``D`` at K components (cached per K)."""
    key = ("members", K)
    if key not in cache:
        cache[key] = [_paper_model(np.delete(D, j, axis=0), v, {}, K) for j in range(len(D))]
    return cache[key]


def _bag(D, v, cache, K):
    return Ensemble(_members(D, v, cache, K))


def _cv_error(D, v, members) -> float:
    """Mean SSE of member j reproducing demonstration j from its own start, goal and via points."""
    return float(np.mean([np.sum((m.reproduce(*constraints_of(D[j], v)) - D[j]) ** 2) for j, m in enumerate(members)]))


def _bag_cv_k(D, v, cache, candidates):
    errors = [_cv_error(D, v, _members(D, v, cache, K)) for K in candidates]
    return Ensemble(_members(D, v, cache, candidates[int(np.argmin(errors))]))


def fit_all(train: np.ndarray, via_nodes, variants=VARIANTS):
    """Every method fitted on ``train`` only; returns (reproducers, alphas of the balances)."""
    cache: dict = {}
    base = MCCB(n_components=N_COMPONENTS, weights="cartesian", random_state=0).fit(train, via_nodes=list(via_nodes))
    nodes = _balancing_nodes(via_nodes, train.shape[1])
    problem = BalanceProblem(train, nodes, base._equality, base.beta_, base._encoder(base._coordinates()),
                             int(base.alpha_resolution))
    fitted = {m: base.with_weights(m) for m in FIXED}
    alphas = {}
    for v in variants:
        if v in STUDY:
            fitted[v] = STUDY[v](train, via_nodes, cache)
            continue
        if v == ENSEMBLE:  # the library's default (mccb.ensemble; the study's "ens-bag")
            fitted[v] = MCCB(weights=ENSEMBLE, random_state=0).fit(  # its default size: "auto" (mccb.components)
                train, via_nodes=list(via_nodes))
            alphas[v] = np.asarray(fitted[v].alpha_)
            continue
        if v == K_VARIANT:
            fitted[v], Ks = fit_paper_k(train, via_nodes)
            alphas[v] = np.asarray(fitted[v].alpha_)
            alphas["components"] = np.asarray(Ks, dtype=float)
            continue
        alpha = problem.result(v).alpha
        alphas[v] = alpha
        fitted[v] = base.with_weights(alpha / base.beta_)
    fitted.update(fit_methods(train, BASELINES, via_nodes)[0])
    return fitted, alphas


def nested_loo(D: np.ndarray, via_nodes, variants=VARIANTS):
    """Per-fold alphas and held-out reproductions: fold k is fitted on ``np.delete(D, k)`` only."""
    reps: dict[str, np.ndarray] = {}
    alphas: list[dict[str, np.ndarray]] = []
    for k in range(D.shape[0]):
        fitted, a = fit_all(np.delete(D, k, axis=0), via_nodes, variants)
        alphas.append(a)
        start, goal, via = constraints_of(D[k], via_nodes)
        for m, model in fitted.items():
            reps.setdefault(m, np.empty_like(D))[k] = model.reproduce(start, goal, via)
    return reps, alphas


def run_task(task: tuple[str, str, str, tuple[str, ...]]):
    dataset, skill, protocol, variants = task
    with threadpool_limits(1):
        D = load_demonstrations(dataset, skill)
        via_nodes = via_nodes_of(dataset)
        if protocol == "train":
            fitted, a = fit_all(D, via_nodes, variants)
            alphas = [a]
            reps = {m: np.stack([f.reproduce(*constraints_of(D[j], via_nodes)) for j in range(len(D))])
                    for m, f in fitted.items()}
        else:
            reps, alphas = nested_loo(D, via_nodes, variants)
        sse = {m: np.sum((reps[m] - D) ** 2, axis=(1, 2)) for m in reps}
    return task[:3], sse, alphas


def fit_times(variants=VARIANTS, repeat: int = 3) -> dict[str, float]:
    """Median fit time of each balance on RAIL picking, fresh models, one BLAS thread."""
    D = load_demonstrations("picking", "picking")
    out = {}
    with threadpool_limits(1):
        for v in ("cartesian", *variants):
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                if v in STUDY:
                    STUDY[v](D, (31, 64), {})
                else:
                    # the library's own defaults: K = 5 for an alpha objective, "auto" for the ensemble
                    MCCB(weights=v, random_state=0).fit(D, via_nodes=[31, 64])
                times.append(time.perf_counter() - t0)
            out[v] = statistics.median(times)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="folder for sse.csv and alphas.csv")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--datasets", default=",".join(DATASETS))
    ap.add_argument("--protocols", default="train,loo")
    ap.add_argument("--variants", default=",".join((*VARIANTS, ENSEMBLE)),
                    help=f"balances to run (default: all of the library's; {K_VARIANT!r} is study-only and slow; "
                         f"study-only: {', '.join(STUDY)})")
    ap.add_argument("--no-times", action="store_true", help="skip the fit-time measurement")
    args = ap.parse_args()
    datasets = [d for d in args.datasets.split(",") if d]
    protocols = [p for p in args.protocols.split(",") if p]
    variants = tuple(v for v in args.variants.split(",") if v)
    tasks = [(d, s, p, variants) for p in protocols for d in datasets for s in skills_of(d)]
    t0 = time.perf_counter()
    results = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for r in pool.map(run_task, tasks):
            results.append(r)
            print(f"  done {r[0]}", file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0

    sse: dict[tuple[str, str, str], list[float]] = {}
    for (d, s, p), per_method, _ in results:
        for m, e in per_method.items():
            sse.setdefault((d, p, m), []).extend(float(x) for x in e)

    print(f"Balance study: mean / median SSE per method (default balance: {DEFAULT_BALANCE!r}); wall {wall:.0f} s")
    for p in protocols:
        print(f"\n## protocol {p}\n")
        print("| method | " + " | ".join(datasets) + " |")
        print("|---|" + "---:|" * len(datasets))
        order = (*ROWS, *STUDY, *BASELINES)
        rows = [m for m in order if all((d, p, m) in sse for d in datasets)]
        for m in rows:
            cells = []
            for d in datasets:
                v = np.array(sse[(d, p, m)])
                best = min(np.mean(sse[(d, p, x)]) for x in rows)
                mark = "**" if np.mean(v) == best else ""
                cells.append(f"{mark}{np.mean(v):.4g}{mark} / {np.median(v):.4g}")
            print(f"| {m} | " + " | ".join(cells) + " |")

    times = {} if args.no_times else fit_times(tuple(v for v in variants if v != K_VARIANT))
    print("\nfit time on RAIL picking (6 x 100 x 3, via nodes 31, 64; median of 3, one BLAS thread):")
    for v, t in times.items():
        print(f"  {v:14s} {t:7.3f} s")

    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        with open(args.out / "sse.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["dataset", "skill", "protocol", "method", "demo", "sse"])
            for (d, s, p), per_method, _ in results:
                for m, e in per_method.items():
                    for j, x in enumerate(e):
                        w.writerow([d, s, p, m, j, f"{x:.10g}"])
        with open(args.out / "alphas.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["dataset", "skill", "protocol", "fold", "balance", "alpha_c", "alpha_g", "alpha_l"])
            for (d, s, p), _, alphas in results:
                for k, a in enumerate(alphas):
                    for v, x in a.items():
                        w.writerow([d, s, p, k if p == "loo" else "", v, *[f"{y:.6g}" for y in x]])
    return 0


if __name__ == "__main__":
    sys.exit(main())
