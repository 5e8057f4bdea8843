"""mccb: Multi-Coordinate Cost Balancing (Ravichandar et al., ICRA 2019).

Learn a point-to-point skill from a few demonstrations and reproduce it under
new start, goal and via points, keeping its shape in Cartesian, tangent and
Laplacian coordinates at once.

>>> import numpy as np, mccb
>>> raw = mccb.datasets.load_lasa("Sshape")       # 7 demonstrations of the embedded LASA set
>>> D = mccb.preprocess(raw, n_nodes=100)
>>> model = mccb.MCCB(weights="mccb").fit(D, via_nodes=[50])
>>> X = model.reproduce(D[0, 0], D[0, -1], via={50: D[0, 50] + 5.0})
>>> X.shape, bool(np.allclose(X[50], D[0, 50] + 5.0))
((100, 2), True)

The RAIL skills load the same way from their ``.mat`` files:
``mccb.datasets.load_rail(mccb.datasets.rail_path("picking"))``.
"""

from __future__ import annotations

from mccb import coordinates, datasets, methods, metrics, scoring
from mccb.coordinates import CARTESIAN, LAPLACIAN, TANGENT, Coordinate, LinearCoordinate
from mccb.exceptions import (
    InfeasibleProblemError,
    InvalidInputError,
    MCCBError,
    MissingDependencyError,
    ModelFileError,
    SolverError,
    NotFittedError,
)
from mccb.model import MCCB, PRESETS
from mccb.preprocessing import preprocess

def _version() -> str:
    # One version string: pyproject.toml's, read from the installed metadata.
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mccb")
    except PackageNotFoundError:  # a source tree that was never installed
        return "0+unknown"


__version__ = _version()

__all__ = [
    "MCCB",
    "PRESETS",
    "preprocess",
    "coordinates",
    "datasets",
    "metrics",
    "methods",
    "scoring",
    "Coordinate",
    "LinearCoordinate",
    "CARTESIAN",
    "TANGENT",
    "LAPLACIAN",
    "MCCBError",
    "InvalidInputError",
    "NotFittedError",
    "InfeasibleProblemError",
    "ModelFileError",
    "MissingDependencyError",
    "SolverError",
]
