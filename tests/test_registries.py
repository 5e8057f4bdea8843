"""The method and metric tables: every registered method honours the Reproducer interface,
and a new baseline and a new metric are one class/function and one registry line each."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from mccb import methods, scoring
from mccb.exceptions import InvalidInputError
from mccb.methods import CONSTRAINTS, METHODS, Reproducer, fit_methods, make_method, register_method


@pytest.fixture(scope="module")
def fitted(synthetic_demos):
    """Every registered method fitted once on the synthetic demonstrations, via node 30."""
    return fit_methods(synthetic_demos, list(METHODS), [30])[0]


@pytest.mark.parametrize("name", list(METHODS))
def test_every_method_meets_what_it_declares(name, fitted, synthetic_demos):
    """Independent check of each declared constraint on a reproduction to new points."""
    spec = METHODS[name]
    model = fitted[name]
    assert isinstance(model, Reproducer)
    assert spec.enforces <= CONSTRAINTS and spec.enforces == methods.enforces(model)
    assert spec.label and spec.name == name
    D = synthetic_demos
    start, goal, via = D[0, 0] + 0.05, D[0, -1] - 0.05, {30: D[0, 30] + np.array([0.0, 0.1, 0.0])}
    X = model.reproduce(start, goal, via)
    assert X.shape == D.shape[1:] and np.all(np.isfinite(X))
    scale = np.ptp(D)
    tol = 1e-4 * scale  # the ProMP meets its points to obs_std (1e-6 of the data scale) times the prior's miss
    if "start" in spec.enforces:
        assert np.linalg.norm(X[0] - start) < tol
    if "goal" in spec.enforces:
        assert np.linalg.norm(X[-1] - goal) < tol
    if "via" in spec.enforces:
        assert np.linalg.norm(X[30] - via[30]) < tol
    if "bounds" in spec.enforces:
        floor = float(np.min(X[:, 2])) + 0.02
        Xb = model.reproduce(start + [0, 0, 0.03], goal + [0, 0, 0.03], {30: via[30] + [0, 0, 0.03]},
                             lower=[-np.inf, -np.inf, floor])
        assert np.min(Xb[:, 2]) >= floor - 1e-6


def test_unknown_method_and_duplicate_registration_are_refused():
    with pytest.raises(InvalidInputError, match="choose from cartesian"):
        make_method("nope")
    with pytest.raises(InvalidInputError, match="already registered"):
        register_method("dmp", lambda: None, enforces=set())
    with pytest.raises(InvalidInputError, match="unknown constraint"):
        register_method("bad", lambda: None, enforces={"teleport"})
    assert "bad" not in METHODS


# ---------------------------------------------------------------- a toy baseline and metric
class StraightLine:
    """Toy baseline: the straight line from start to goal, at the demonstrations' node count."""

    enforces = frozenset({"start", "goal"})

    def fit(self, D, via_nodes=None):
        self.n_nodes_ = np.asarray(D).shape[1]
        return self

    def reproduce(self, start, goal, via=None):
        s = np.linspace(0.0, 1.0, self.n_nodes_)[:, None]
        return (1 - s) * np.asarray(start, float) + s * np.asarray(goal, float)


def path_length(X, Y):
    """Toy metric: |length(X) - length(Y)|."""
    length = lambda Z: float(np.sum(np.linalg.norm(np.diff(Z, axis=0), axis=1)))  # noqa: E731
    return abs(length(X) - length(Y))


@pytest.fixture
def toy_registered():
    register_method("straight", StraightLine, "Straight line")
    scoring.register_metric(scoring.Metric("path_length", "path length gap", path_length))
    yield
    methods.unregister_method("straight")
    scoring.unregister_metric("path_length")


def test_a_new_baseline_and_metric_run_through_mccb_evaluate(toy_registered, tmp_path: Path):
    from mccb.cli import main

    out = tmp_path / "results"
    rc = main(["evaluate", "lasa", "--shapes", "Sshape", "--methods", "cartesian,straight", "--out", str(out),
               "--workers", "1", "--no-plots", "--quiet"])
    assert rc == 0
    with open(out / "per_demo.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["method"] for r in rows} == {"cartesian", "straight"}
    assert {r["metric"] for r in rows} == {"sse", "dtwd", "fd", "sea", "constraint_error", "path_length"}
    straight = [float(r["value"]) for r in rows if r["method"] == "straight" and r["metric"] == "constraint_error"]
    assert max(straight) < 1e-12  # it declares start and goal, and meets them
    with open(out / "summary.csv", newline="") as fh:
        summary = list(csv.DictReader(fh))
    assert any(r["method"] == "straight" and r["metric"] == "path_length" for r in summary)
    md = (out / "summary.md").read_text()
    assert "| Straight line |" in md and "path length gap" in md


def test_sea_applies_to_2d_only():
    assert "sea" in [m.name for m in scoring.metrics_for(2)]
    assert "sea" not in [m.name for m in scoring.metrics_for(3)]
