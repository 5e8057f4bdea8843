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

import importlib
from typing import TYPE_CHECKING, Any

from mccb.exceptions import (
    InfeasibleProblemError,
    InvalidInputError,
    MCCBError,
    MissingDependencyError,
    ModelFileError,
    SolverError,
    NotFittedError,
)

if TYPE_CHECKING:
    from mccb import coordinates, datasets, methods, metrics, scoring
    from mccb.coordinates import CARTESIAN, LAPLACIAN, TANGENT, Coordinate, LinearCoordinate
    from mccb.model import MCCB, PRESETS
    from mccb.preprocessing import preprocess

# The numerical modules (numpy, scipy, scikit-learn: about 2 s) load at their first use, not with
# the package: ``mccb --help`` answers at once, and the command line has its signal handlers in
# place before they load, so Ctrl-C or SIGTERM while they load is one line, not a traceback.
_LAZY = {
    "coordinates": "mccb.coordinates", "datasets": "mccb.datasets", "methods": "mccb.methods",
    "metrics": "mccb.metrics", "scoring": "mccb.scoring",
    "CARTESIAN": "mccb.coordinates", "LAPLACIAN": "mccb.coordinates", "TANGENT": "mccb.coordinates",
    "Coordinate": "mccb.coordinates", "LinearCoordinate": "mccb.coordinates",
    "MCCB": "mccb.model", "PRESETS": "mccb.model", "preprocess": "mccb.preprocessing",
}


def __getattr__(name: str) -> Any:
    if name == "__version__":
        globals()[name] = _version()
        return globals()[name]
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'mccb' has no attribute {name!r}")
    loaded = importlib.import_module(module)
    value = loaded if module == f"mccb.{name}" else getattr(loaded, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY, "__version__"})


def _version() -> str:
    # One version string: pyproject.toml's, read from the installed metadata.
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mccb")
    except PackageNotFoundError:  # a source tree that was never installed
        return "0+unknown"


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
