"""Tests for :mod:`mccb.metrics`.

Three kinds of checks: small cases worked out by hand, cross-checks against
independent implementations (the ``similaritymeasures`` package and brute-force
code written here in a different way), and rejection of bad inputs.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import similaritymeasures  # the test extra
from scipy.spatial.distance import cdist

from mccb.exceptions import InvalidInputError
from mccb.metrics import _accumulate, dtw_path, dtwd, frechet, sea, sse


ALL_METRICS = [sse, sea, dtwd, frechet, lambda X, Y: dtw_path(X, Y)[1]]
ALL_IDS = ["sse", "sea", "dtwd", "frechet", "dtw_path"]


def random_walk(rng: np.random.Generator, T: int, n: int = 2) -> np.ndarray:
    """A wiggly random curve; two of them cross each other often."""
    return np.cumsum(rng.normal(size=(T, n)), axis=0)


# ---------------------------------------------------------------------------
# Independent reference implementations (deliberately naive)
# ---------------------------------------------------------------------------
def brute_dtw(X: np.ndarray, Y: np.ndarray) -> float:
    """Textbook O(nm) double loop with an explicit boundary."""
    n, m = len(X), len(Y)
    D = [[float("inf")] * (m + 1) for _ in range(n + 1)]
    D[0][0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            cost = float(np.linalg.norm(X[i - 1] - Y[j - 1]))
            D[i][j] = cost + min(D[i - 1][j], D[i][j - 1], D[i - 1][j - 1])
    return D[n][m]


def slab_area(poly: np.ndarray) -> float:
    """Even-odd area of a closed polygon by vertical-slab integration.

    Between consecutive breakpoints (vertex abscissae and abscissae of edge
    crossings) the length of the vertical line inside the polygon is linear in
    x, so the midpoint rule is exact on each slab.  Uses no shoelace formula
    and no triangle split, so it checks :func:`mccb.metrics.sea` independently.
    """
    edges = [(poly[k], poly[(k + 1) % len(poly)]) for k in range(len(poly))]
    xs = set(poly[:, 0].tolist())
    for (a, b), (c, d) in itertools.combinations(edges, 2):
        r, s = b - a, d - c
        den = r[0] * s[1] - r[1] * s[0]
        if abs(den) < 1e-15:
            continue
        t = ((c - a)[0] * s[1] - (c - a)[1] * s[0]) / den
        u = ((c - a)[0] * r[1] - (c - a)[1] * r[0]) / den
        if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
            xs.add(float(a[0] + t * r[0]))
    xs_sorted = sorted(xs)
    area = 0.0
    for xl, xr in zip(xs_sorted[:-1], xs_sorted[1:]):
        if xr - xl <= 0.0:
            continue
        xm = 0.5 * (xl + xr)
        ys = []
        for a, b in edges:
            lo, hi = min(a[0], b[0]), max(a[0], b[0])
            if lo < xm < hi:
                ys.append(a[1] + (xm - a[0]) * (b[1] - a[1]) / (b[0] - a[0]))
        ys.sort()
        inside = sum(ys[k + 1] - ys[k] for k in range(0, len(ys) - 1, 2))
        area += inside * (xr - xl)
    return area


def brute_sea(X: np.ndarray, Y: np.ndarray) -> float:
    return sum(
        slab_area(np.array([X[t], X[t + 1], Y[t + 1], Y[t]])) for t in range(len(X) - 1)
    )


# ---------------------------------------------------------------------------
# Hand-worked values
# ---------------------------------------------------------------------------
class TestKnownValues:
    def test_parallel_lines(self) -> None:
        # X(t) = (t, 0), Y(t) = (t, 1), t = 0..4: five unit errors, four unit squares
        X = np.c_[np.arange(5.0), np.zeros(5)]
        Y = X + [0.0, 1.0]
        assert sse(X, Y) == pytest.approx(5.0)
        assert sea(X, Y) == pytest.approx(4.0)
        assert dtwd(X, Y) == pytest.approx(5.0)
        assert frechet(X, Y) == pytest.approx(1.0)
        path, dist = dtw_path(X, Y)
        np.testing.assert_array_equal(path, np.c_[np.arange(5), np.arange(5)])
        assert dist == pytest.approx(5.0)

    def test_parallel_lines_scaled_offset(self) -> None:
        # offset d, T samples spaced h apart: SSE = T d^2, SEA = (T-1) h d, FD = d
        T, h, d = 11, 0.5, 3.0
        X = np.c_[h * np.arange(T), np.zeros(T)]
        Y = X + [0.0, d]
        assert sse(X, Y) == pytest.approx(T * d**2)
        assert sea(X, Y) == pytest.approx((T - 1) * h * d)
        assert frechet(X, Y) == pytest.approx(d)
        assert dtwd(X, Y) == pytest.approx(T * d)

    def test_identical_curves_are_zero(self) -> None:
        X = random_walk(np.random.default_rng(1), 30)
        assert sse(X, X) == 0.0
        assert sea(X, X) == 0.0
        assert dtwd(X, X) == 0.0
        assert frechet(X, X) == 0.0

    def test_sse_3d(self) -> None:
        X = np.zeros((2, 3))
        Y = np.array([[1.0, 2.0, 2.0], [0.0, 0.0, 1.0]])
        assert sse(X, Y) == pytest.approx(9.0 + 1.0)

    def test_sea_bow_tie_trajectories_cross(self) -> None:
        # X goes (0,0)->(2,2), Y goes (0,2)->(2,0): they cross at Q = (1,1).
        # The quad (0,0),(2,2),(2,0),(0,2) is a bow-tie made of the triangles
        # (0,0),(1,1),(0,2) and (1,1),(2,2),(2,0), each of area 1.  The signed
        # shoelace area would be 0.
        X = [[0.0, 0.0], [2.0, 2.0]]
        Y = [[0.0, 2.0], [2.0, 0.0]]
        assert sea(X, Y) == pytest.approx(2.0)
        assert sea(Y, X) == pytest.approx(2.0)

    def test_sea_bow_tie_opposite_directions(self) -> None:
        # X goes right along y=0, Y goes left along y=1: the connecting edges
        # X(1)Y(1) and Y(0)X(0) cross at (0.5, 0.5); two triangles of area 1/4.
        X = [[0.0, 0.0], [1.0, 0.0]]
        Y = [[1.0, 1.0], [0.0, 1.0]]
        assert sea(X, Y) == pytest.approx(0.5)

    def test_sea_bow_tie_unequal_triangles(self) -> None:
        # Quad X(0), X(1), Y(1), Y(0) = (0,0), (4,0), (1,-1), (3,2): edge
        # X(0)X(1) (y = 0) crosses Y(1)Y(0) at Q = (5/3, 0).  The loops are
        # X(0) Q Y(0), area 1/2 * 5/3 * 2 = 5/3, and Q X(1) Y(1), area
        # 1/2 * 7/3 * 1 = 7/6.  The signed shoelace area would be 5/3 - 7/6.
        X = [[0.0, 0.0], [4.0, 0.0]]
        Y = [[3.0, 2.0], [1.0, -1.0]]
        assert sea(X, Y) == pytest.approx(5.0 / 3.0 + 7.0 / 6.0)
        assert sea(X, Y) == pytest.approx(brute_sea(np.array(X), np.array(Y)))

    def test_sea_concave_quad(self) -> None:
        # simple but non-convex quadrilateral (0,0),(4,0),(1,1),(0,4): area 4
        X = [[0.0, 0.0], [4.0, 0.0]]
        Y = [[0.0, 4.0], [1.0, 1.0]]
        assert sea(X, Y) == pytest.approx(4.0)

    def test_dtw_and_frechet_different_lengths(self) -> None:
        # local costs c = [[0, 2], [1, 1], [2, 0]]  ->  D(2, 1) = 1, F(2, 1) = 1
        X = [[0.0], [1.0], [2.0]]
        Y = [[0.0], [2.0]]
        assert dtwd(X, Y) == pytest.approx(1.0)
        assert frechet(X, Y) == pytest.approx(1.0)
        path, dist = dtw_path(X, Y)
        # tie between (1, 0) and (1, 1) at the last step: diagonal wins
        np.testing.assert_array_equal(path, [[0, 0], [1, 0], [2, 1]])
        assert dist == pytest.approx(1.0)

    def test_single_point_against_curve(self) -> None:
        X = [[0.0, 0.0]]
        Y = [[1.0, 0.0], [3.0, 0.0]]
        assert dtwd(X, Y) == pytest.approx(4.0)
        assert frechet(X, Y) == pytest.approx(3.0)
        path, _ = dtw_path(X, Y)
        np.testing.assert_array_equal(path, [[0, 0], [0, 1]])

    def test_time_shift_is_ignored_by_geometric_metrics(self) -> None:
        # the same polyline visited at a different pace: DTW/Fréchet see
        # (almost) no error, SSE does.
        s = np.linspace(0.0, 1.0, 200)
        curve = lambda u: np.c_[np.cos(np.pi * u), np.sin(np.pi * u)]  # noqa: E731
        X, Y = curve(s), curve(s**2)
        assert sse(X, Y) > 1.0
        assert frechet(X, Y) < 0.05
        assert dtwd(X, Y) < 0.2 * sse(X, Y)


# ---------------------------------------------------------------------------
# Cross-checks
# ---------------------------------------------------------------------------
class TestCrossChecks:
    @pytest.mark.parametrize("seed", range(4))
    def test_dtwd_matches_similaritymeasures(self, seed: int) -> None:
        # similaritymeasures.dtw uses scipy cdist with metric="euclidean" by
        # default (plain, not squared, distance), the steps (1,0), (0,1), (1,1)
        # and returns the unnormalised accumulated cost: the same definition.
        rng = np.random.default_rng(seed)
        X, Y = random_walk(rng, 60 + 7 * seed, 3), random_walk(rng, 45, 3)
        ref, D = similaritymeasures.dtw(X, Y)
        assert dtwd(X, Y) == pytest.approx(ref, rel=1e-12)
        path, dist = dtw_path(X, Y)
        assert dist == pytest.approx(ref, rel=1e-12)
        # no ties with continuous random data, so the optimal path is unique
        np.testing.assert_array_equal(path, similaritymeasures.dtw_path(D))

    def test_dtwd_squared_cost_is_a_different_quantity(self) -> None:
        rng = np.random.default_rng(7)
        X, Y = random_walk(rng, 40), random_walk(rng, 40)
        ref_sq, _ = similaritymeasures.dtw(X, Y, metric="sqeuclidean")
        assert not np.isclose(dtwd(X, Y), ref_sq)

    def test_dtwd_matches_brute_force(self) -> None:
        rng = np.random.default_rng(11)
        X, Y = random_walk(rng, 25), random_walk(rng, 17)
        assert dtwd(X, Y) == pytest.approx(brute_dtw(X, Y), rel=1e-12)

    @pytest.mark.parametrize("seed", range(4))
    def test_frechet_matches_similaritymeasures(self, seed: int) -> None:
        rng = np.random.default_rng(100 + seed)
        X, Y = random_walk(rng, 50, 2 + seed % 2), random_walk(rng, 70 - 5 * seed, 2 + seed % 2)
        assert frechet(X, Y) == pytest.approx(similaritymeasures.frechet_dist(X, Y), rel=1e-12)

    @pytest.mark.parametrize("shape", [(1, 1), (1, 6), (6, 1), (50, 70), (100, 100)])
    def test_frechet_is_the_recursions_value_exactly(self, shape: tuple[int, int]) -> None:
        """Only max and min: the compiled row-by-row loop and the anti-diagonal table agree to the bit."""
        rng = np.random.default_rng(sum(shape))
        X, Y = random_walk(rng, shape[0], 3), random_walk(rng, shape[1], 3)
        assert frechet(X, Y) == _accumulate(cdist(X, Y), np.maximum)[-1, -1]

    @pytest.mark.parametrize("shape", [(1, 1), (1, 6), (6, 1), (50, 70), (100, 100)])
    def test_dtwd_is_the_recursions_value_exactly(self, shape: tuple[int, int]) -> None:
        """The compiled row-by-row loop adds the same terms in the same order as the anti-diagonal table."""
        rng = np.random.default_rng(3 + sum(shape))
        X, Y = random_walk(rng, shape[0], 3), random_walk(rng, shape[1], 3)
        assert dtwd(X, Y) == _accumulate(cdist(X, Y), np.add)[-1, -1]

    def test_sse_matches_similaritymeasures_mse(self) -> None:
        # similaritymeasures.mse averages over all T * n squared coordinate errors
        rng = np.random.default_rng(3)
        X, Y = random_walk(rng, 80, 3), random_walk(rng, 80, 3)
        assert sse(X, Y) == pytest.approx(similaritymeasures.mse(X, Y) * X.size, rel=1e-12)

    @pytest.mark.parametrize("seed", range(3))
    def test_sea_matches_slab_integration(self, seed: int) -> None:
        rng = np.random.default_rng(200 + seed)
        X, Y = random_walk(rng, 40), random_walk(rng, 40)
        # the random curves must exercise the bow-tie branch
        P0, P1, P2, P3 = X[:-1], X[1:], Y[1:], Y[:-1]
        shoelace = 0.5 * np.abs(
            (P2 - P0)[:, 0] * (P3 - P1)[:, 1] - (P2 - P0)[:, 1] * (P3 - P1)[:, 0]
        )
        assert sea(X, Y) > shoelace.sum() + 1e-9
        assert sea(X, Y) == pytest.approx(brute_sea(X, Y), rel=1e-9)

    def test_symmetry(self) -> None:
        rng = np.random.default_rng(5)
        X, Y = random_walk(rng, 30), random_walk(rng, 30)
        for metric in (sse, sea, dtwd, frechet):
            assert metric(X, Y) == pytest.approx(metric(Y, X), rel=1e-12)

    def test_warping_bounds(self) -> None:
        # the identity coupling is one admissible warping path
        rng = np.random.default_rng(6)
        X, Y = random_walk(rng, 50), random_walk(rng, 50)
        pointwise = np.linalg.norm(X - Y, axis=1)
        assert dtwd(X, Y) <= pointwise.sum() + 1e-12
        assert frechet(X, Y) <= pointwise.max() + 1e-12
        assert frechet(X, Y) >= max(pointwise[0], pointwise[-1]) - 1e-12


class TestDtwPath:
    def test_path_is_a_valid_warping_path(self) -> None:
        rng = np.random.default_rng(8)
        X, Y = random_walk(rng, 90), random_walk(rng, 40)
        path, dist = dtw_path(X, Y)
        assert path.dtype == np.intp and path.ndim == 2 and path.shape[1] == 2
        np.testing.assert_array_equal(path[0], [0, 0])
        np.testing.assert_array_equal(path[-1], [len(X) - 1, len(Y) - 1])
        steps = np.diff(path, axis=0)
        assert {tuple(s) for s in steps} <= {(1, 0), (0, 1), (1, 1)}
        assert max(len(X), len(Y)) <= len(path) <= len(X) + len(Y) - 1
        cost = np.linalg.norm(X[path[:, 0]] - Y[path[:, 1]], axis=1).sum()
        assert cost == pytest.approx(dist, rel=1e-12)
        assert dist == pytest.approx(dtwd(X, Y), rel=1e-12)

    def test_aligns_time_warped_copy(self) -> None:
        # Y visits the samples of X at a non-uniform pace (each index repeated)
        X = random_walk(np.random.default_rng(9), 30)
        idx = np.repeat(np.arange(30), np.random.default_rng(10).integers(1, 4, size=30))
        Y = X[idx]
        path, dist = dtw_path(X, Y)
        assert dist == 0.0
        np.testing.assert_array_equal(X[path[:, 0]], Y[path[:, 1]])


# ---------------------------------------------------------------------------
# Input validation
# ---------------------------------------------------------------------------
class TestInvalidInput:
    @pytest.mark.parametrize("metric", ALL_METRICS, ids=ALL_IDS)
    @pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
    def test_non_finite(self, metric, bad: float) -> None:
        X = np.zeros((5, 2))
        Y = np.ones((5, 2))
        Y[2, 1] = bad
        with pytest.raises(InvalidInputError, match="NaN or infinite"):
            metric(X, Y)
        with pytest.raises(InvalidInputError, match="NaN or infinite"):
            metric(Y, X)

    @pytest.mark.parametrize("metric", ALL_METRICS, ids=ALL_IDS)
    @pytest.mark.parametrize("shape", [(5,), (5, 2, 1), ()])
    def test_wrong_ndim(self, metric, shape: tuple[int, ...]) -> None:
        with pytest.raises(InvalidInputError, match="2-D array"):
            metric(np.zeros(shape), np.zeros((5, 2)))

    @pytest.mark.parametrize("metric", ALL_METRICS, ids=ALL_IDS)
    def test_mismatched_dimension(self, metric) -> None:
        match = "same spatial dimension|2-D .planar."
        with pytest.raises(InvalidInputError, match=match):
            metric(np.zeros((5, 2)), np.zeros((5, 3)))

    @pytest.mark.parametrize("metric", ALL_METRICS, ids=ALL_IDS)
    def test_empty(self, metric) -> None:
        with pytest.raises(InvalidInputError, match="at least"):
            metric(np.zeros((0, 2)), np.zeros((5, 2)))
        with pytest.raises(InvalidInputError, match="at least one column"):
            metric(np.zeros((5, 0)), np.zeros((5, 0)))

    def test_sea_needs_two_samples(self) -> None:
        with pytest.raises(InvalidInputError, match="at least 2 sample"):
            sea([[0.0, 0.0]], [[1.0, 1.0]])

    @pytest.mark.parametrize("metric", [sse, sea], ids=["sse", "sea"])
    def test_unequal_lengths(self, metric) -> None:
        with pytest.raises(InvalidInputError, match="same length"):
            metric(np.zeros((5, 2)), np.zeros((6, 2)))

    @pytest.mark.parametrize("n", [1, 3])
    def test_sea_rejects_non_planar(self, n: int) -> None:
        with pytest.raises(InvalidInputError, match="2-D .planar."):
            sea(np.zeros((5, n)), np.ones((5, n)))

    @pytest.mark.parametrize("metric", ALL_METRICS, ids=ALL_IDS)
    def test_non_numeric(self, metric) -> None:
        with pytest.raises(InvalidInputError, match="real numbers"):
            metric(np.array([["a", "b"], ["c", "d"]]), np.zeros((2, 2)))
        with pytest.raises(InvalidInputError, match="real numbers"):
            metric(np.zeros((2, 2)) + 1j, np.zeros((2, 2)))

    def test_is_a_value_error(self) -> None:
        with pytest.raises(ValueError):
            sse(np.zeros((3, 2)), np.zeros((4, 2)))

    def test_accepts_lists_and_ints(self) -> None:
        assert sse([[0, 0], [1, 1]], [[0, 1], [1, 2]]) == pytest.approx(2.0)
