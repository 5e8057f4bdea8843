"""mccb: Multi-Coordinate Cost Balancing (Ravichandar et al., ICRA 2019).

Learn a point-to-point skill from a few demonstrations and reproduce it under
new start, goal and via points, keeping its shape in Cartesian, tangent and
Laplacian coordinates at once.

>>> import mccb
>>> raw = mccb.datasets.load_rail(mccb.datasets.rail_path("picking"))   # doctest: +SKIP
>>> D = mccb.preprocess(raw, n_nodes=100)                                # doctest: +SKIP
>>> model = mccb.MCCB(weights="auto").fit(D, via_nodes=[31, 64])         # doctest: +SKIP
>>> X = model.reproduce(D[0, 0], D[0, -1], via={31: D[0, 31], 64: D[0, 64]})  # doctest: +SKIP
"""

from __future__ import annotations

from mccb import coordinates, datasets, metrics
from mccb.coordinates import CARTESIAN, LAPLACIAN, TANGENT, Coordinate, LinearCoordinate
from mccb.exceptions import (
    InfeasibleProblemError,
    InvalidInputError,
    MCCBError,
    MissingDependencyError,
    ModelFileError,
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
]
