"""Tests of the ProMP and DMP baselines (mccb.baselines)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mccb.baselines import DMPBaseline, ProMPBaseline, constraint_error
from mccb.exceptions import InvalidInputError, NotFittedError

T = 100
PROMP_TOL = 1e-5  # ProMP constraint error, in units of the data (scale ~1)


def _sine_demos(N: int = 6, T: int = T, n: int = 3, seed: int = 0) -> np.ndarray:
    """N noisy, sine-like, time-aligned point-to-point curves in n-D."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, T)
    demos = []
    for _ in range(N):
        a, b, c = 1.0 + 0.1 * rng.standard_normal(3)
        curve = [t * a, 0.5 * b * np.sin(np.pi * t), 0.3 * c * np.sin(2 * np.pi * t) + 0.2 * t]
        X = np.stack(curve[:n], axis=1) + 0.02 * rng.standard_normal(n)
        # smooth, low-frequency noise on top
        X = X + 0.01 * np.outer(np.sin(3 * np.pi * t + rng.uniform(0, np.pi)), rng.standard_normal(n))
        demos.append(X)
    return np.array(demos)


@pytest.fixture(scope="module")
def D() -> np.ndarray:
    return _sine_demos()


@pytest.fixture(scope="module")
def promp(D: np.ndarray) -> ProMPBaseline:
    return ProMPBaseline().fit(D)


@pytest.fixture(scope="module")
def dmp(D: np.ndarray) -> DMPBaseline:
    return DMPBaseline().fit(D)


def _rms(A: np.ndarray, B: np.ndarray) -> float:
    return float(np.sqrt(((A - B) ** 2).sum(axis=1).mean()))


# ---------------------------------------------------------------- constraint_error


def test_constraint_error_hand_worked() -> None:
    X = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 0.0]])
    # start off by (0, 0.1) -> 0.1; goal off by (3, 4) - (3, 0) -> 4; via node 1 off by (1, 1) -> sqrt 2
    assert constraint_error(X, [0.0, 0.1], [3.0, 0.0]) == pytest.approx(0.1)
    assert constraint_error(X, [0.0, 0.1], [3.0, 4.0]) == pytest.approx(4.0)
    assert constraint_error(X, [0.0, 0.0], [3.0, 0.0], {1: [0.0, 0.0]}) == pytest.approx(np.sqrt(2.0))
    assert constraint_error(X, [0.0, 0.0], [3.0, 0.0], {2: [2.0, 0.0]}) == 0.0


def test_constraint_error_rejects_bad_input() -> None:
    X = np.zeros((5, 2))
    with pytest.raises(InvalidInputError, match=r"outside \[0, 4\]"):
        constraint_error(X, [0, 0], [0, 0], {5: [0, 0]})
    with pytest.raises(InvalidInputError, match="start must be a point of dimension 2"):
        constraint_error(X, [0, 0, 0], [0, 0])
    with pytest.raises(InvalidInputError, match="NaN"):
        constraint_error(np.full((5, 2), np.nan), [0, 0], [0, 0])


# ---------------------------------------------------------------- ProMP


def test_promp_meets_start_goal_via(D: np.ndarray, promp: ProMPBaseline) -> None:
    start = D.mean(axis=0)[0] + np.array([0.1, -0.05, 0.08])
    goal = D.mean(axis=0)[-1] + np.array([-0.1, 0.1, 0.0])
    via = {30: D.mean(axis=0)[30] + 0.05, 70: D.mean(axis=0)[70] - 0.05}
    X = promp.reproduce(start, goal, via)
    assert X.shape == (T, 3)
    assert np.all(np.isfinite(X))
    assert constraint_error(X, start, goal, via) < PROMP_TOL


def test_promp_2d_seven_demos_lasa_like() -> None:
    D2 = _sine_demos(N=7, n=2, seed=3)
    model = ProMPBaseline().fit(D2)
    start, goal = D2[0, 0] + 0.1, D2[0, -1] - 0.1
    X = model.reproduce(start, goal, {50: D2[0, 50]})
    assert X.shape == (T, 2)
    assert constraint_error(X, start, goal, {50: D2[0, 50]}) < PROMP_TOL
    assert model.weight_cov_.shape == (2 * 20, 2 * 20)
    # regularised: full rank although the sample covariance has rank <= N - 1 = 6
    assert np.linalg.matrix_rank(model.weight_cov_) == 40


def test_promp_reproduces_shape(D: np.ndarray, promp: ProMPBaseline) -> None:
    for k in range(len(D)):
        Xd = D[k]
        X = promp.reproduce(Xd[0], Xd[-1])
        line = np.linspace(Xd[0], Xd[-1], T)
        assert _rms(X, Xd) < 0.25 * _rms(line, Xd)


def test_promp_via_repeating_the_start_is_accepted(D: np.ndarray, promp: ProMPBaseline) -> None:
    start, goal = D[0, 0], D[0, -1]
    X = promp.reproduce(start, goal, {0: start})
    assert constraint_error(X, start, goal, {0: start}) < PROMP_TOL


# ---------------------------------------------------------------- DMP


def test_dmp_starts_at_start_ends_near_goal(D: np.ndarray, dmp: DMPBaseline) -> None:
    start = D.mean(axis=0)[0] + np.array([0.1, -0.05, 0.08])
    goal = D.mean(axis=0)[-1] + np.array([-0.1, 0.1, 0.0])
    X = dmp.reproduce(start, goal)
    assert X.shape == (T, 3)
    np.testing.assert_array_equal(X[0], start)
    assert np.linalg.norm(X[-1] - goal) < 0.01  # ~1 % of the data scale


def test_dmp_ignores_via(D: np.ndarray, dmp: DMPBaseline) -> None:
    start, goal = D[0, 0], D[0, -1]
    via = {50: D[0, 50] + 1.0}
    np.testing.assert_array_equal(dmp.reproduce(start, goal, via), dmp.reproduce(start, goal))
    # scored, not enforced
    assert constraint_error(dmp.reproduce(start, goal, via), start, goal, via) > 0.5


def test_dmp_reproduces_shape(D: np.ndarray, dmp: DMPBaseline) -> None:
    mean = D.mean(axis=0)
    X = dmp.reproduce(mean[0], mean[-1])
    line = np.linspace(mean[0], mean[-1], T)
    assert _rms(X, mean) < 0.25 * _rms(line, mean)
    for k in range(len(D)):
        X = dmp.reproduce(D[k, 0], D[k, -1])
        line = np.linspace(D[k, 0], D[k, -1], T)
        assert _rms(X, D[k]) < 0.5 * _rms(line, D[k])


def test_dmp_mean_equals_average_of_weights(D: np.ndarray, dmp: DMPBaseline) -> None:
    """Imitating the mean demo == averaging per-demo weights (linearity, see docstring)."""
    per_demo = [DMPBaseline().fit(np.stack([X, X])).dmp_.get_weights() for X in D]
    np.testing.assert_allclose(np.mean(per_demo, axis=0), dmp.dmp_.get_weights(), rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("n_nodes", [7, 10, 22, 100])
def test_dmp_returns_exactly_T_nodes(n_nodes: int) -> None:
    # movement_primitives' open_loop yields T + 1 steps for some T (7, 10, 22, ...)
    D_ = _sine_demos(N=3, T=n_nodes)
    X = DMPBaseline(n_weights_per_dim=5).fit(D_).reproduce(D_[0, 0], D_[0, -1])
    assert X.shape == (n_nodes, 3)


# ---------------------------------------------------------------- shared behaviour


@pytest.mark.parametrize("cls", [ProMPBaseline, DMPBaseline])
def test_deterministic(cls: type, D: np.ndarray) -> None:
    start, goal, via = D[1, 0] + 0.03, D[1, -1] - 0.02, {40: D[1, 40]}
    a = cls().fit(D).reproduce(start, goal, via)
    b = cls().fit(D.copy()).reproduce(start, goal, via)
    model = cls().fit(D)
    c1, c2 = model.reproduce(start, goal, via), model.reproduce(start, goal, via)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(c1, c2)
    np.testing.assert_array_equal(a, c1)


@pytest.mark.parametrize("cls", [ProMPBaseline, DMPBaseline])
def test_fit_returns_self_and_does_not_mutate(cls: type, D: np.ndarray) -> None:
    D_copy = D.copy()
    model = cls()
    assert model.fit(D_copy) is model
    np.testing.assert_array_equal(D_copy, D)
    assert model.n_nodes_ == T and model.n_dims_ == 3


@pytest.mark.parametrize("cls", [ProMPBaseline, DMPBaseline])
def test_reproduce_before_fit(cls: type) -> None:
    with pytest.raises(NotFittedError, match="not fitted"):
        cls().reproduce(np.zeros(3), np.ones(3))


def _bad_fit_inputs() -> list[tuple[str, np.ndarray, str]]:
    D = _sine_demos()
    nan = D.copy()
    nan[2, 10, 1] = np.nan
    inf = D.copy()
    inf[0, 0, 0] = np.inf
    return [
        ("nan", nan, "NaN or inf"),
        ("inf", inf, "NaN or inf"),
        ("2d", D[0], r"an \(N, T, n\) array"),
        ("one demo", D[:1], "at least two demonstrations"),
        ("too short", D[:, :2], "at least 3 nodes"),
        ("not numeric", np.array([[["a"]]]), "numeric"),
    ]


@pytest.mark.parametrize("cls", [ProMPBaseline, DMPBaseline])
@pytest.mark.parametrize("name,data,message", _bad_fit_inputs(), ids=[c[0] for c in _bad_fit_inputs()])
def test_fit_rejects_bad_input(cls: type, name: str, data: np.ndarray, message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        cls().fit(data)


@pytest.mark.parametrize("cls", [ProMPBaseline, DMPBaseline])
@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"start": np.zeros(2)}, "start must be a point of dimension 3"),
        ({"goal": np.zeros(4)}, "goal must be a point of dimension 3"),
        ({"start": np.array([0.0, np.nan, 0.0])}, "start must be finite"),
        ({"goal": np.array([0.0, np.inf, 0.0])}, "goal must be finite"),
        ({"via": {100: np.zeros(3)}}, r"via node 100 is outside \[0, 99\]"),
        ({"via": {-1: np.zeros(3)}}, r"via node -1 is outside \[0, 99\]"),
        ({"via": {50: np.zeros(2)}}, "via point at node 50 must be a point of dimension 3"),
        ({"via": {50: np.array([np.nan, 0, 0])}}, "via point at node 50 must be finite"),
        ({"via": {2.5: np.zeros(3)}}, "a via node must be an integer index"),
        ({"via": [np.zeros(3)]}, "via points must be a dict"),
        ({"via": {0: np.ones(3)}}, "node 0 is given two different points"),
    ],
)
def test_reproduce_rejects_bad_input(cls: type, D: np.ndarray, kwargs: dict, message: str) -> None:
    model = cls().fit(D)
    args = {"start": D[0, 0], "goal": D[0, -1], "via": None, **kwargs}
    with pytest.raises(InvalidInputError, match=message):
        model.reproduce(**args)


@pytest.mark.parametrize("cls", [ProMPBaseline, DMPBaseline])
def test_bad_hyper_parameters(cls: type, D: np.ndarray) -> None:
    with pytest.raises(InvalidInputError, match="n_weights_per_dim must be at least 2"):
        cls(n_weights_per_dim=1).fit(D)
    with pytest.raises(InvalidInputError, match="n_weights_per_dim must be an integer"):
        cls(n_weights_per_dim=2.5).fit(D)


def test_invalid_input_error_is_value_error() -> None:
    with pytest.raises(ValueError):
        ProMPBaseline().fit(np.zeros((1, 10, 3)))


# ---------------------------------------------------------------- realistic 3-D data


@pytest.fixture(scope="module")
def rail_picking() -> np.ndarray:
    """Picking demonstrations (the package's, RAIL format) resampled to T nodes."""
    from mccb.datasets import load_rail
    from mccb.preprocessing import resample

    from conftest import EMBEDDED_PICKING

    return np.array([resample(X, T) for X in load_rail(EMBEDDED_PICKING)])


def test_rail_picking(rail_picking: np.ndarray) -> None:
    D = rail_picking
    assert D.shape == (6, T, 3)
    promp, dmp = ProMPBaseline().fit(D), DMPBaseline().fit(D)
    for k in range(len(D)):
        Xd = D[k]
        via = {50: Xd[50]}
        line = np.linspace(Xd[0], Xd[-1], T)
        Xp = promp.reproduce(Xd[0], Xd[-1], via)
        assert constraint_error(Xp, Xd[0], Xd[-1], via) < 1e-6  # metres
        assert _rms(Xp, Xd) < 0.1 * _rms(line, Xd)
        Xm = dmp.reproduce(Xd[0], Xd[-1], via)
        np.testing.assert_array_equal(Xm[0], Xd[0])
        assert np.linalg.norm(Xm[-1] - Xd[-1]) < 0.005  # 5 mm
        # the DMP replays the *mean* shape, so it is looser on a single demo
        # (measured ratios 0.34-0.54)
        assert _rms(Xm, Xd) < 0.7 * _rms(line, Xd)
    mean = D.mean(axis=0)
    Xm = dmp.reproduce(mean[0], mean[-1])
    assert _rms(Xm, mean) < 0.1 * _rms(np.linspace(mean[0], mean[-1], T), mean)  # measured 0.07
