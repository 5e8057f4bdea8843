"""Model files and the estimator protocol: a loaded model is validated, never trusted, and
MCCB behaves as a scikit-learn estimator (clone, get_params/set_params)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from sklearn.base import clone

import mccb
from mccb.persistence import load_arrays, save_arrays


@pytest.fixture(scope="module")
def model(synthetic_demos):
    return mccb.MCCB(n_components=4, random_state=0).fit(synthetic_demos, via_nodes=[30])


def _tampered(model, tmp_path: Path, edit) -> Path:
    arrays = model.to_arrays()
    edit(arrays)
    path = tmp_path / "tampered.npz"
    save_arrays(arrays, path)
    return path


def _set(key, value):
    def edit(a):
        a[key] = value(a[key]) if callable(value) else value
    return edit


def _nan_at(key, index):
    def edit(a):
        a[key] = np.array(a[key], dtype=float)
        a[key][index] = np.nan
    return edit


def _not_pd(a):
    cov = np.array(a["tangent/covariance"])
    cov[7] = -np.eye(cov.shape[-1])
    a["tangent/covariance"] = cov


@pytest.mark.parametrize("edit, field, problem", [
    (_nan_at("weights_", 0), "weights_", "NaN or inf"),
    (_nan_at("laplacian/mean", (3, 1)), "laplacian/mean", "NaN or inf"),
    (_nan_at("cartesian/gmm_means", (0, 0)), "cartesian/gmm_means", "NaN or inf"),
    (_set("shape", np.array([61, 3])), "cartesian/mean", "has shape"),
    (_set("alpha_", np.array([0.5, 0.5])), "alpha_", "has shape"),
    (_set("cartesian/covariance", lambda c: c[:, :2, :2]), "cartesian/covariance", "has shape"),
    (_set("via_nodes_", np.array([30, 60])), "via_nodes_", "out of range"),
    (_set("via_nodes_", np.array([-1])), "via_nodes_", "out of range"),
    (_set("via_nodes_", np.array([2.5])), "via_nodes_", "integer"),
    (_not_pd, "tangent/covariance", "not positive definite"),
    (_set("beta_", lambda b: -b), "beta_", "positive"),
    (lambda a: a.pop("tangent/mean"), "tangent/mean", "missing"),
])
def test_tampered_model_files_are_refused_naming_the_field(model, tmp_path, edit, field, problem):
    path = _tampered(model, tmp_path, edit)
    with pytest.raises(mccb.ModelFileError, match=problem) as info:
        mccb.MCCB.load(path)
    assert repr(field) in str(info.value) and str(path) in str(info.value)


def test_a_directory_is_not_a_model_file(tmp_path):
    with pytest.raises(mccb.ModelFileError, match="folder"):
        mccb.MCCB.load(tmp_path)


def test_arrays_round_trip_is_exact(model, synthetic_demos):
    loaded = mccb.MCCB.from_arrays(model.to_arrays())
    assert loaded.get_params() == model.get_params()
    D = synthetic_demos
    args = (D[2, 0], D[2, -1], {30: D[2, 30] + 0.05})
    np.testing.assert_array_equal(loaded.reproduce(*args), model.reproduce(*args))


def test_old_auto_name_loads_as_mccb(model, tmp_path):
    """Files written before "mccb" became the public name say weights "auto"."""
    path = _tampered(model, tmp_path, _set("weights_spec", np.array("auto")))
    loaded = mccb.MCCB.load(path)
    assert loaded.weights == "auto"
    np.testing.assert_array_equal(loaded.weights_, model.weights_)


def test_a_custom_coordinate_is_saved_by_its_operator(synthetic_demos, tmp_path):
    """A second-difference coordinate built by the user: saved as its sparse matrix, reloaded exactly."""
    def second_difference(T):
        return sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(T - 2, T), format="csr")

    coords = [mccb.CARTESIAN, mccb.LinearCoordinate("curvature", second_difference, min_nodes=3)]
    model = mccb.MCCB(n_components=4, weights=[1.0, 0.5], coordinates=coords).fit(synthetic_demos)
    path = tmp_path / "custom.npz"
    model.save(path)
    assert "curvature/operator_data" in load_arrays(path)
    loaded = mccb.MCCB.load(path)
    assert [c.name for c in loaded.coordinates] == ["cartesian", "curvature"]
    assert (loaded.coordinates[1].operator(60) != second_difference(60)).nnz == 0
    D = synthetic_demos
    np.testing.assert_array_equal(loaded.reproduce(D[1, 0], D[1, -1]), model.reproduce(D[1, 0], D[1, -1]))
    for T in (50, 70):
        with pytest.raises(ValueError, match="60 nodes"):
            loaded.coordinates[1].operator(T)


def test_clone_and_params_follow_scikit_learn(model, synthetic_demos):
    fresh = clone(model)
    assert fresh.get_params() == model.get_params() and not hasattr(fresh, "encoding_")
    fresh.set_params(weights="cartesian", n_components=3)
    assert fresh.get_params()["weights"] == "cartesian"
    # hyper-parameters are stored as given and checked in fit
    bad = mccb.MCCB(n_components=0)
    with pytest.raises(ValueError, match="n_components"):
        bad.fit(synthetic_demos)
    np.testing.assert_array_equal(fresh.fit(synthetic_demos).weights_, [1.0, 0.0, 0.0])


def test_mccb_and_auto_are_one_weighting(synthetic_demos):
    a = mccb.MCCB(n_components=4, weights="mccb").fit(synthetic_demos)
    b = mccb.MCCB(n_components=4, weights="auto").fit(synthetic_demos)
    np.testing.assert_array_equal(a.weights_, b.weights_)
