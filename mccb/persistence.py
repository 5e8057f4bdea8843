"""Save and load fitted :class:`~mccb.model.MCCB` models as one ``.npz`` file.

The model turns itself into a plain dict of arrays (:meth:`MCCB.to_arrays`)
and back (:meth:`MCCB.from_arrays`); this module defines the keys, validates
every field on the way in and does the file I/O. It never touches the model's
private attributes (and does not import :mod:`mccb.model`).

The file holds plain arrays only (it is read with ``allow_pickle=False``):

=====================  ==========================================================
key                    content
=====================  ==========================================================
``format``             the string ``"mccb-model"``
``format_version``     integer, :data:`FORMAT_VERSION`
``coordinates``        coordinate names, in order
``hyper``              n_components (the size fitted, also for ``"auto"``), reg_covar,
                       alpha_resolution, random_state (-1 = None)
``weights_spec``       the ``weights`` argument: a preset name, or ``"explicit"``
``weights_explicit``   the explicit weights (NaN for a preset)
``weights_``, ``alpha_``, ``beta_``, ``via_nodes_``   learned attributes
``shape``              (T, n)
``<name>/mean``        GMR means of coordinate ``name``, (R, n)
``<name>/covariance``  GMR covariances, (R, n, n)
``<name>/gmm_*``       the GMM (priors, means, covariances, scale)
``<name>/operator_*``  a custom coordinate's (R, T) operator in CSR form
                       (``data``, ``indices``, ``indptr``, ``shape``)
``n_members``          an ensemble's member count (:mod:`mccb.ensemble`; absent for one model)
``members/<j>/<key>``  member j's own arrays, every key above
=====================  ==========================================================

Reproductions of a loaded model are bit-identical to the saved model's, since
the GMR means and covariances are stored, not re-derived.

>>> import numpy as np, mccb
>>> t = np.linspace(0, 1, 30)
>>> D = np.stack([np.c_[t, np.sin(np.pi * t) * (1 + 0.1 * j)] for j in range(3)])
>>> model = mccb.MCCB(n_components=3, weights="cartesian").fit(D)
>>> arrays = model.to_arrays()
>>> arrays["cartesian/covariance"][4] = np.nan
>>> mccb.MCCB.from_arrays(arrays)
Traceback (most recent call last):
...
mccb.exceptions.ModelFileError: arrays: field 'cartesian/covariance' holds NaN or inf
"""

from __future__ import annotations

import re
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from mccb.coordinates import DEFAULT_COORDINATES, LinearCoordinate
from mccb.ensemble import MIN_DEMONSTRATIONS
from mccb.exceptions import InvalidInputError, ModelFileError
from mccb.gmr import GaussianMixtureRegression
from mccb.objective import CoordinateCost
from mccb.output import atomic_path
from mccb.files import NpzArchive, describe_file
from mccb.validation import MAX_MAGNITUDE, MAX_NODES, check_via_nodes, is_integer

__all__ = ["model_to_arrays", "arrays_to_model", "join_members", "split_members", "save_arrays", "load_arrays",
           "FixedOperator", "FORMAT_VERSION"]

FORMAT = "mccb-model"
FORMAT_VERSION = 1
_BUILTIN = {c.name: c for c in DEFAULT_COORDINATES}

#: The entries a model file may hold (a member's with ``members/<j>/`` before them); any other is refused unread.
MODEL_FIELDS = ("format", "format_version", "coordinates", "hyper", "weights_spec", "weights_explicit", "weights_",
                "alpha_", "beta_", "via_nodes_", "shape", "n_members")
#: The entries of each coordinate, ``<name>/<field>``.
COORDINATE_FIELDS = ("mean", "covariance", "gmm_priors", "gmm_means", "gmm_covariances", "gmm_scale",
                     "operator_data", "operator_indices", "operator_indptr", "operator_shape")
_KEY = re.compile(r"(?:members/\d{1,6}/)?(?:(?:%s)|.{1,200}/(?:%s))" % ("|".join(MODEL_FIELDS),
                                                                       "|".join(COORDINATE_FIELDS)))
#: The most a model file may hold, inflated (a 10,000-node ensemble of 7 models is about 20 MB).
MAX_MODEL_BYTES = 1024**3
_MAX_DIMS, _MAX_COORDINATES, _MAX_COMPONENTS, _MAX_MEMBERS = 64, 64, 1000, 1000


class FixedOperator:
    """The operator builder of a coordinate loaded from a file: defined for its saved T only."""

    def __init__(self, matrix: sp.csr_matrix) -> None:
        self.matrix = sp.csr_matrix(matrix)

    def __call__(self, n_nodes: int) -> sp.csr_matrix:
        if n_nodes != self.matrix.shape[1]:
            raise InvalidInputError(
                f"this coordinate was loaded from a model file and is defined for {self.matrix.shape[1]} nodes only, "
                f"not {n_nodes}")
        return self.matrix


def model_to_arrays(params: dict[str, Any], state: dict[str, Any]) -> dict[str, np.ndarray]:
    """The arrays of a model from its ``get_params()`` and fitted state (see :meth:`MCCB.to_arrays`)."""
    costs, gmms = state["costs"], state["gmms"]
    names = [c.name for c in costs]
    if len(set(names)) != len(names):
        raise ModelFileError(f"coordinate names must be unique to be saved, got {names}")
    weights = params["weights"]
    explicit = not isinstance(weights, str)
    seed = params["random_state"]
    arrays: dict[str, np.ndarray] = {
        "format": np.array(FORMAT),
        "format_version": np.array(FORMAT_VERSION),
        "coordinates": np.array(names),
        "hyper": np.array([params["n_components"], params["reg_covar"], params["alpha_resolution"],
                           -1 if seed is None else seed], dtype=float),
        "weights_spec": np.array("explicit" if explicit else weights),
        "weights_explicit": np.asarray(weights, dtype=float) if explicit else np.full(len(names), np.nan),
        "weights_": np.asarray(state["weights_"], dtype=float),
        "alpha_": np.asarray(state["alpha_"], dtype=float),
        "beta_": np.asarray(state["beta_"], dtype=float),
        "via_nodes_": np.asarray(state["via_nodes_"], dtype=int),
        "shape": np.array([state["n_nodes_"], state["n_dims_"]]),
    }
    for cost, gmm in zip(costs, gmms):
        arrays[f"{cost.name}/mean"] = cost.mean
        arrays[f"{cost.name}/covariance"] = cost.covariance
        if cost.name not in _BUILTIN:
            A = sp.csr_matrix(cost.operator)
            arrays[f"{cost.name}/operator_data"] = A.data.astype(float)
            arrays[f"{cost.name}/operator_indices"] = A.indices.astype(np.int64)
            arrays[f"{cost.name}/operator_indptr"] = A.indptr.astype(np.int64)
            arrays[f"{cost.name}/operator_shape"] = np.array(A.shape, dtype=np.int64)
        if gmm is not None:
            arrays[f"{cost.name}/gmm_priors"] = gmm.priors_
            arrays[f"{cost.name}/gmm_means"] = gmm.means_
            arrays[f"{cost.name}/gmm_covariances"] = gmm.covariances_
            arrays[f"{cost.name}/gmm_scale"] = gmm.scale_
    return arrays


class _Reader:
    """Typed, validated access to the fields of one model's arrays; errors name the field."""

    def __init__(self, arrays: dict[str, np.ndarray], source: str) -> None:
        self.arrays, self.source = arrays, source

    def fail(self, key: str, problem: str) -> ModelFileError:
        return ModelFileError(f"{self.source}: field {key!r} {problem}")

    def get(self, key: str) -> np.ndarray:
        if key not in self.arrays:
            raise ModelFileError(f"{self.source}: field {key!r} is missing (an incomplete mccb model file)")
        return np.asarray(self.arrays[key])

    def floats(self, key: str, shape: tuple[int, ...] | None = None, finite: bool = True) -> np.ndarray:
        a = self.get(key)
        if a.dtype.kind not in "fiu":
            raise self.fail(key, f"must hold numbers, got dtype {a.dtype}")
        if shape is not None and a.shape != shape:
            raise self.fail(key, f"has shape {a.shape}, expected {shape}")
        a = a.astype(float)
        if finite and not np.all(np.isfinite(a)):
            raise self.fail(key, "holds NaN or inf")
        return a

    def pd(self, key: str, shape: tuple[int, ...]) -> np.ndarray:
        a = self.floats(key, shape)
        if not np.allclose(a, np.swapaxes(a, -1, -2), rtol=1e-10, atol=0.0):
            raise self.fail(key, "holds a covariance that is not symmetric")
        try:
            np.linalg.cholesky(a)
        except np.linalg.LinAlgError:
            raise self.fail(key, "holds a covariance that is not positive definite") from None
        return a


def arrays_to_model(arrays: dict[str, np.ndarray], source: str = "arrays") -> tuple[dict[str, Any], dict[str, Any]]:
    """Validate a model's arrays; returns its ``__init__`` parameters and fitted state.

    Raises:
        ModelFileError: written by something else or a newer format, a field
            missing, of the wrong shape or type, not finite, a covariance not
            positive definite, or a via node outside the model's nodes.
    """
    r = _Reader(arrays, source)
    if "format" not in arrays or str(arrays["format"]) != FORMAT:
        raise ModelFileError(f"{source} is not an mccb model (no 'format' = {FORMAT!r} entry)")
    version = arrays.get("format_version", -1)
    if np.ndim(version) != 0 or not is_integer(version.item() if hasattr(version, "item") else version) \
            or int(version) != FORMAT_VERSION:
        raise ModelFileError(f"{source} has model format version {version}; this mccb reads version {FORMAT_VERSION}")
    coord_names = r.get("coordinates")
    if coord_names.ndim != 1 or coord_names.dtype.kind != "U" or len(coord_names) == 0:
        raise r.fail("coordinates", "must be a list of coordinate names")
    names = [str(x) for x in coord_names]
    if len(set(names)) != len(names):
        raise r.fail("coordinates", f"repeats a name: {names}")
    C = len(names)
    shape = r.floats("shape", (2,))
    if not all(is_integer(v) for v in shape) or shape[0] < 2 or shape[1] < 1:
        raise r.fail("shape", f"must be two integers T >= 2 and n >= 1, got {shape.tolist()}")
    T, n = int(shape[0]), int(shape[1])
    if T > MAX_NODES or n > _MAX_DIMS:
        raise r.fail("shape", f"is {(T, n)}: more than {MAX_NODES} nodes or {_MAX_DIMS} dimensions")
    n_components, reg_covar, alpha_resolution, seed = r.floats("hyper", (4,))
    if not is_integer(n_components) or n_components < 1:
        raise r.fail("hyper", f"has n_components = {n_components}, not a positive integer")
    if not is_integer(alpha_resolution) or alpha_resolution < 1:
        raise r.fail("hyper", f"has alpha_resolution = {alpha_resolution}, not a positive integer")
    if reg_covar <= 0:
        raise r.fail("hyper", f"has reg_covar = {reg_covar}, not positive")
    if not is_integer(seed) or seed < -1:
        raise r.fail("hyper", f"has random_state = {seed}, not an integer >= 0 (or -1 for None)")
    spec = str(r.get("weights_spec"))
    weights: Any = spec
    if spec == "explicit":
        weights = r.floats("weights_explicit", (C,))
        if np.any(weights < 0) or not np.any(weights > 0):
            raise r.fail("weights_explicit", f"must be non-negative and not all zero, got {weights.tolist()}")
    w = r.floats("weights_", (C,))
    if np.any(w < 0) or not np.any(w > 0):
        raise r.fail("weights_", f"must be non-negative and not all zero, got {w.tolist()}")
    if np.max(w) > MAX_MAGNITUDE or np.max(w) / np.min(w[w > 0]) > 1e200:
        raise r.fail("weights_", f"is degenerate ({w.tolist()}): weights beyond {MAX_MAGNITUDE:.0e}, or their ratios "
                     "beyond 1e200, overflow in the solve")
    alpha = r.floats("alpha_", (C,))
    beta = r.floats("beta_", (C,))
    if np.any(beta <= 0):
        raise r.fail("beta_", f"must be positive, got {beta.tolist()}")
    via = r.get("via_nodes_")
    if via.ndim != 1 or (via.size and via.dtype.kind not in "iu"):
        raise r.fail("via_nodes_", f"must be a list of integer nodes, got {via.tolist()}")
    try:
        check_via_nodes(via.tolist(), T)
    except InvalidInputError as exc:
        raise r.fail("via_nodes_", f"is out of range: {exc}") from None

    costs, gmms, coordinates = [], [], []
    K = int(n_components)
    for name in names:
        if name in _BUILTIN:
            coord = _BUILTIN[name]
            try:
                A = coord.operator(T)
            except InvalidInputError as exc:
                raise r.fail("shape", f"does not suit coordinate {name!r}: {exc}") from None
        else:
            A = _operator(r, name, T)
            coord = LinearCoordinate(name, FixedOperator(A), min_nodes=T)
        coordinates.append(coord)
        R = A.shape[0]
        mean = r.floats(f"{name}/mean", (R, n))
        cov = r.pd(f"{name}/covariance", (R, n, n))
        if np.max(np.abs(mean), initial=0.0) > MAX_MAGNITUDE:
            raise r.fail(f"{name}/mean", f"holds values beyond {MAX_MAGNITUDE:.0e}, whose squares overflow")
        try:
            costs.append(CoordinateCost(name, A, mean, cov))
        except InvalidInputError as exc:
            raise r.fail(f"{name}/covariance", f"is degenerate: {exc}") from None
        gmm = None
        if f"{name}/gmm_priors" in arrays:
            gmm = GaussianMixtureRegression(K, float(reg_covar))
            gmm.priors_ = r.floats(f"{name}/gmm_priors", (K,))
            gmm.means_ = r.floats(f"{name}/gmm_means", (K, 1 + n))
            gmm.covariances_ = r.pd(f"{name}/gmm_covariances", (K, 1 + n, 1 + n))
            gmm.scale_ = r.floats(f"{name}/gmm_scale", (n,))
        gmms.append(gmm)

    default = names == [c.name for c in DEFAULT_COORDINATES]
    params = {
        "n_components": K,
        "weights": weights,
        "reg_covar": float(reg_covar),
        "alpha_resolution": int(alpha_resolution),
        "random_state": None if seed < 0 else int(seed),
        "coordinates": None if default else coordinates,
    }
    state = {"costs": tuple(costs), "gmms": tuple(gmms), "weights_": w, "alpha_": alpha, "beta_": beta,
             "via_nodes_": via.astype(int), "n_nodes_": T, "n_dims_": n}
    return params, state


def join_members(arrays: dict[str, np.ndarray], members: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """``arrays`` with an ensemble's members' arrays (``n_members``, ``members/<j>/...``) added."""
    if members:
        arrays["n_members"] = np.array(len(members))
        for j, member in enumerate(members):
            arrays.update({f"members/{j}/{k}": v for k, v in member.items()})
    return arrays


def split_members(arrays: dict[str, np.ndarray], source: str = "arrays") -> list[dict[str, np.ndarray]]:
    """The members' arrays of an ensemble's (validated: count, presence, shape); ``[]`` for one model.

    Raises:
        ModelFileError: ``n_members`` is not an integer of at least
            :data:`mccb.ensemble.MIN_DEMONSTRATIONS`, a member is missing, or its (T, n)
            differs from the model's.
    """
    if "n_members" not in arrays:
        return []
    n = np.asarray(arrays["n_members"])
    if n.shape != () or n.dtype.kind not in "iu" or not MIN_DEMONSTRATIONS <= int(n) <= 10**6:
        raise ModelFileError(f"{source}: field 'n_members' must be an integer >= {MIN_DEMONSTRATIONS}, "
                             f"got {n.tolist()!r}")
    shape = _Reader(arrays, source).floats("shape", (2,))
    members = []
    for j in range(int(n)):
        prefix = f"members/{j}/"
        sub = {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}
        if not sub:
            raise ModelFileError(f"{source}: ensemble member {j} is missing (fields {prefix}...)")
        own = _Reader(sub, f"{source}, ensemble member {j}").floats("shape", (2,))
        if not np.array_equal(own, shape):
            raise ModelFileError(f"{source}: ensemble member {j} has shape {tuple(int(v) for v in own)}, "
                                 f"the model {tuple(int(v) for v in shape)}")
        members.append(sub)
    return members


def _operator(r: _Reader, name: str, T: int) -> sp.csr_matrix:
    key = f"{name}/operator_shape"
    if key not in r.arrays:
        raise ModelFileError(f"{r.source}: coordinate {name!r} is neither built in nor saved with its operator "
                             f"(field {key!r} is missing)")
    shape = r.floats(key, (2,))
    if not all(is_integer(v) and v >= 1 for v in shape) or int(shape[1]) != T:
        raise r.fail(key, f"must be (R, {T}), got {shape.tolist()}")
    indptr = r.get(f"{name}/operator_indptr")
    indices = r.get(f"{name}/operator_indices")
    data = r.floats(f"{name}/operator_data")
    try:
        return sp.csr_matrix((data, indices, indptr), shape=(int(shape[0]), int(shape[1])))
    except (ValueError, TypeError) as exc:
        raise r.fail(f"{name}/operator_data", f"is not a valid CSR matrix: {exc}") from None


def save_arrays(arrays: dict[str, np.ndarray], path: str | PathLike) -> None:
    """Write a model's arrays to exactly ``path`` (NumPy appends nothing).

    The file is written under a temporary name beside ``path`` and renamed when complete
    (:func:`mccb.output.atomic_path`), so a full disk or Ctrl-C never leaves a truncated
    model under its final name.
    """
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def _entry_limits(arrays_small: dict[str, np.ndarray], prefix: str) -> tuple[int, int, int] | None:
    """(T, n, K) of the model (or member) at ``prefix``, from its small entries, if they are sane."""
    shape, hyper = arrays_small.get(prefix + "shape"), arrays_small.get(prefix + "hyper")
    try:
        T, n = (int(v) for v in np.asarray(shape, dtype=float).reshape(2))
        K = int(np.asarray(hyper, dtype=float).reshape(4)[0])
    except (TypeError, ValueError, OverflowError):
        return None
    if not (2 <= T <= MAX_NODES and 1 <= n <= _MAX_DIMS and 1 <= K <= _MAX_COMPONENTS):
        return None
    return T, n, K


def _most_elements(field: str, T: int, n: int, K: int) -> int:
    """The most elements entry ``field`` of a model of (T, n, K) may have (rows R of a custom operator
    up to 4 T, its non-zeros up to R T)."""
    R = 4 * T + 16
    return {"mean": R * n, "covariance": R * n * n, "gmm_priors": K, "gmm_means": K * (1 + n),
            "gmm_covariances": K * (1 + n) ** 2, "gmm_scale": n, "operator_data": R * T, "operator_indices": R * T,
            "operator_indptr": R + 1, "operator_shape": 2, "via_nodes_": T, "coordinates": _MAX_COORDINATES,
            "weights_explicit": _MAX_COORDINATES, "weights_": _MAX_COORDINATES, "alpha_": _MAX_COORDINATES,
            "beta_": _MAX_COORDINATES}.get(field, 4)


def _check_entry_sizes(archive: NpzArchive, source: str) -> None:
    """Every entry's stated shape against what the model's own (T, n, K) allows, before inflating it."""
    small = archive.read_all([k for k, (shape, dtype) in archive.headers.items()
                              if int(np.prod(shape)) * dtype.itemsize <= 4096 and k.rsplit("/", 1)[-1] in
                              ("shape", "hyper", "n_members", "format", "format_version")])
    for key, (shape, dtype) in archive.headers.items():
        prefix = re.match(r"(members/\d+/)?", key).group(0)
        limits = _entry_limits(small, prefix)
        field = key[len(prefix):].rsplit("/", 1)[-1]
        size = int(np.prod(shape))
        most = 4 if limits is None or key[len(prefix):] in ("shape", "hyper", "format", "format_version", "n_members",
                                                             "weights_spec") else _most_elements(field, *limits)
        if field == "coordinates" or dtype.kind == "U":
            most = _MAX_COORDINATES
        if size > most or (dtype.kind == "U" and dtype.itemsize > 4 * 256):
            raise ModelFileError(f"{source}: field {key!r} has shape {shape}, more than a model of its size can hold; "
                                 "the file is corrupt or not an mccb model")


def load_arrays(path: str | PathLike) -> dict[str, np.ndarray]:
    """Read the arrays of a model file (no pickles), checking its entries before inflating any.

    Only the entries of the format (:data:`MODEL_FIELDS`, ``<coordinate>/``:data:`COORDINATE_FIELDS`,
    and the same under ``members/<j>/``) are read; a file with any other entry is refused unread.
    Every entry's stated shape is checked against the size of the zip entry and against what the
    model's own node count and dimension allow, so a forged header allocates nothing.

    Raises:
        ModelFileError: the file is missing, a folder, not an npz archive (the message says what it is:
            a MATLAB file, text, ...), holds unknown entries, or entries larger than the model allows.
    """
    path = Path(path)
    if path.is_dir():
        raise ModelFileError(f"{path} is a folder, not a model file")
    if not path.is_file():
        raise ModelFileError(f"no model file at {path}")
    with open(path, "rb") as fh:
        head = fh.read(4)
    if head != b"PK\x03\x04":
        raise ModelFileError(f"{path} is not a readable mccb model file (.npz, as MCCB.save writes it): it is "
                             f"{describe_file(path)}")
    try:
        with NpzArchive(path, f"{path} (not a readable mccb model file)", _KEY.fullmatch, MAX_MODEL_BYTES,
                        error=ModelFileError) as archive:
            _check_entry_sizes(archive, str(path))
            return archive.read_all()
    except MemoryError:
        raise ModelFileError(f"{path}: its arrays do not fit in the memory available") from None
