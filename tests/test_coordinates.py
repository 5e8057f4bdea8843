"""The differential operators against the matrices printed in the paper (eqs. 2-3)."""

from __future__ import annotations

import numpy as np
import pytest

import mccb
from mccb.coordinates import CARTESIAN, LAPLACIAN, TANGENT, incidence_matrix, laplacian_matrix


def test_laplacian_is_eq2_as_printed():
    T = 6
    L = laplacian_matrix(T).toarray()
    expected = np.zeros((T, T))
    expected[0, :2] = [1, -1]
    expected[-1, -2:] = [-1, 1]
    for t in range(1, T - 1):
        expected[t, t - 1 : t + 2] = [-0.5, 1, -0.5]
    np.testing.assert_array_equal(L, expected)


def test_incidence_is_eq3_without_its_position_row():
    T = 5
    G = incidence_matrix(T).toarray()
    assert G.shape == (T - 1, T)
    X = np.arange(T, dtype=float)[:, None] ** 2
    np.testing.assert_array_equal(G @ X, np.diff(X, axis=0))


def test_laplacian_is_deviation_from_neighbour_centroid():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(9, 3))
    D = LAPLACIAN.transform(X)
    np.testing.assert_allclose(D[4], X[4] - 0.5 * (X[3] + X[5]))
    np.testing.assert_allclose(D[0], X[0] - X[1])
    np.testing.assert_allclose(D[-1], X[-1] - X[-2])


def test_cartesian_is_identity_and_operators_are_sparse():
    X = np.random.default_rng(1).normal(size=(7, 2))
    np.testing.assert_array_equal(CARTESIAN.transform(X), X)
    for c in (CARTESIAN, TANGENT, LAPLACIAN):
        assert c.operator(1000).nnz <= 3 * 1000
        assert isinstance(c, mccb.Coordinate)


@pytest.mark.parametrize("coord,T", [(TANGENT, 1), (LAPLACIAN, 2)])
def test_too_few_nodes_rejected(coord, T):
    with pytest.raises(ValueError, match="at least"):
        coord.operator(T)
