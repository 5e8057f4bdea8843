"""Save and load fitted :class:`~mccb.model.MCCB` models as one ``.npz`` file.

The file holds plain arrays only (it is read with ``allow_pickle=False``):

=====================  ==========================================================
key                    content
=====================  ==========================================================
``format``             the string ``"mccb-model"``
``format_version``     integer, :data:`FORMAT_VERSION`
``coordinates``        coordinate names, in order
``hyper``              n_components, reg_covar, alpha_resolution, random_state (-1 = None)
``weights_spec``       the ``weights`` argument: a preset name, or ``"explicit"``
``weights_explicit``   the explicit weights (NaN for a preset)
``weights_``, ``alpha_``, ``beta_``, ``via_nodes_``   learned attributes
``shape``              (T, n)
``<name>/mean``        GMR means of coordinate ``name``, (R, n)
``<name>/covariance``  GMR covariances, (R, n, n)
``<name>/gmm_*``       the GMM (priors, means, covariances, scale)
=====================  ==========================================================

Reproductions of a loaded model are bit-identical to the saved model's, since
the GMR means and covariances are stored, not re-derived.
"""

from __future__ import annotations

import zipfile
from os import PathLike
from pathlib import Path

import numpy as np

from mccb.coordinates import DEFAULT_COORDINATES
from mccb.exceptions import ModelFileError
from mccb.gmr import GaussianMixtureRegression
from mccb.objective import CoordinateCost

__all__ = ["save_model", "load_model", "FORMAT_VERSION"]

FORMAT = "mccb-model"
FORMAT_VERSION = 1
_BUILTIN = {c.name: c for c in DEFAULT_COORDINATES}


def save_model(model, path: str | PathLike) -> None:
    """Write ``model`` to ``path`` (``.npz`` is appended by NumPy if missing)."""
    names = model.encoding_.names
    unknown = [n for n in names if n not in _BUILTIN]
    if unknown:
        raise ModelFileError(f"only the built-in coordinates can be saved; {unknown} are custom")
    explicit = not isinstance(model.weights, str)
    arrays: dict[str, np.ndarray] = {
        "format": np.array(FORMAT),
        "format_version": np.array(FORMAT_VERSION),
        "coordinates": np.array(names),
        "hyper": np.array([
            model.n_components, model.reg_covar, model.alpha_resolution,
            -1 if model.random_state is None else model.random_state,
        ], dtype=float),
        "weights_spec": np.array("explicit" if explicit else model.weights),
        "weights_explicit": np.asarray(model.weights, dtype=float) if explicit else np.full(len(names), np.nan),
        "weights_": np.asarray(model.weights_, dtype=float),
        "alpha_": np.asarray(model.alpha_, dtype=float),
        "beta_": np.asarray(model.beta_, dtype=float),
        "via_nodes_": np.asarray(model.via_nodes_, dtype=int),
        "shape": np.array([model.n_nodes_, model.n_dims_]),
    }
    for cost, gmm in zip(model.encoding_.costs, model.encoding_.gmms):
        arrays[f"{cost.name}/mean"] = cost.mean
        arrays[f"{cost.name}/covariance"] = cost.covariance
        if gmm is not None:
            arrays[f"{cost.name}/gmm_priors"] = gmm.priors_
            arrays[f"{cost.name}/gmm_means"] = gmm.means_
            arrays[f"{cost.name}/gmm_covariances"] = gmm.covariances_
            arrays[f"{cost.name}/gmm_scale"] = gmm.scale_
    with open(path, "wb") as fh:  # exactly the path the user gave
        np.savez(fh, **arrays)


def load_model(path: str | PathLike):
    """Read a model written by :func:`save_model`.

    Raises:
        ModelFileError: the file is missing, not an npz archive, truncated,
            written by something else, of a newer format version, or
            inconsistent.
    """
    from mccb.model import MCCB, Encoding

    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"no model file at {path}")
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ModelFileError(f"{path} is not a readable mccb model file (.npz): {exc}") from exc
    if "format" not in data or str(data["format"]) != FORMAT:
        raise ModelFileError(f"{path} is an .npz file but not an mccb model (no 'format' = {FORMAT!r} entry)")
    version = int(data.get("format_version", -1))
    if version != FORMAT_VERSION:
        raise ModelFileError(f"{path} has model format version {version}; this mccb reads version {FORMAT_VERSION}")
    try:
        names = [str(n) for n in data["coordinates"]]
        n_components, reg_covar, alpha_resolution, seed = data["hyper"]
        spec = str(data["weights_spec"])
        weights = data["weights_explicit"] if spec == "explicit" else spec
        T, n = (int(v) for v in data["shape"])
        costs, gmms = [], []
        for name in names:
            if name not in _BUILTIN:
                raise ModelFileError(f"{path} uses an unknown coordinate {name!r}")
            coord = _BUILTIN[name]
            costs.append(CoordinateCost(name, coord.operator(T), data[f"{name}/mean"], data[f"{name}/covariance"]))
            gmm = None
            if f"{name}/gmm_priors" in data:
                gmm = GaussianMixtureRegression(int(n_components), float(reg_covar))
                gmm.priors_ = data[f"{name}/gmm_priors"]
                gmm.means_ = data[f"{name}/gmm_means"]
                gmm.covariances_ = data[f"{name}/gmm_covariances"]
                gmm.scale_ = data[f"{name}/gmm_scale"]
            gmms.append(gmm)
        model = MCCB(
            n_components=int(n_components),
            weights=weights,
            reg_covar=float(reg_covar),
            alpha_resolution=int(alpha_resolution),
            random_state=None if seed < 0 else int(seed),
            coordinates=None if names == [c.name for c in DEFAULT_COORDINATES] else [_BUILTIN[x] for x in names],
        )
        model.encoding_ = Encoding(costs=tuple(costs), gmms=tuple(gmms))
        model.n_nodes_, model.n_dims_ = T, n
        model.weights_ = data["weights_"]
        model.alpha_ = data["alpha_"]
        model.beta_ = data["beta_"]
        model.via_nodes_ = data["via_nodes_"]
        model.alpha_search_ = None
        for attr in ("weights_", "alpha_", "beta_"):
            if getattr(model, attr).shape != (len(names),):
                raise ModelFileError(f"{path}: {attr} has shape {getattr(model, attr).shape}, expected ({len(names)},)")
        model._init_solvers()
    except ModelFileError:
        raise
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        raise ModelFileError(f"{path} is an incomplete or inconsistent mccb model file: {exc}") from exc
    return model
