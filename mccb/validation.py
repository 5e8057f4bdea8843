"""Parameter checks shared by every part of mccb, one rule each.

In the style of scikit-learn's ``utils._param_validation``: a check takes the
value and the name the user knows it by, returns the value in its canonical
type, and raises :class:`~mccb.exceptions.InvalidInputError` (a
``ValueError``) whose message names the parameter and what was wrong.

Via nodes follow one rule everywhere (:func:`check_via_nodes`): integers (a
float such as ``31.0`` is accepted, ``31.5`` and ``True`` are not) in
``[0, T-1]``; with ``interior=True`` start and goal are excluded
(``[1, T-2]``); with ``increasing=True`` they must be strictly increasing.
The simulator's ``sim.skills.base.check_via_nodes`` can call it with
``interior=True, increasing=True`` and its own exception type.

>>> check_positive_int(3, "n_components")
3
>>> check_positive_int(0, "--workers")
Traceback (most recent call last):
...
mccb.exceptions.InvalidInputError: --workers must be at least 1, got 0
>>> check_via_nodes([31.0, 64], n_nodes=100)
[31, 64]
>>> check_via_nodes([99], n_nodes=100, interior=True)
Traceback (most recent call last):
...
mccb.exceptions.InvalidInputError: via node 99 is outside [1, 98] (a trajectory of 100 nodes; start and goal are not via nodes)
"""

from __future__ import annotations

import numbers
import os
from typing import Any, Iterable

import numpy as np

from mccb.exceptions import InvalidInputError

__all__ = ["check_positive_int", "check_positive_float", "check_via_nodes", "is_integer", "MAX_MAGNITUDE",
           "MAX_NODES", "MIN_DURATION_S", "as_real_array", "check_magnitude", "check_n_nodes", "check_duration",
           "check_memory", "available_memory", "MEMORY_FRACTION"]

#: Largest magnitude of a position, bound or step mccb computes with: their squares (costs,
#: covariances) must stay finite with room to sum, so 1e300 is refused, not turned into NaN.
MAX_MAGNITUDE = 1e100
#: Most nodes of a trajectory (``preprocess``'s ``n_nodes``, a model's T): about 400 bytes per
#: node and demonstration to preprocess, and a fit grows with it; 100,000 nodes is 100 s at 1 kHz.
MAX_NODES = 100_000
#: Shortest demonstration accepted, in seconds: a recording shorter than this is a unit mistake
#: (milliseconds for seconds) or a broken file, not a skill.
MIN_DURATION_S = 0.05
#: Fraction of the memory available now that one job may plan to use.
MEMORY_FRACTION = 0.5


def is_integer(value: Any) -> bool:
    """True for an integral number that is not a bool (``3``, ``np.int64(3)``, ``3.0``)."""
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, numbers.Integral):
        return True
    if isinstance(value, numbers.Real):
        return bool(np.isfinite(float(value))) and float(value).is_integer()
    return False


def check_positive_int(value: Any, name: str, minimum: int = 1, error: type[Exception] = InvalidInputError) -> int:
    """``value`` as an int, if it is an integer (see :func:`is_integer`) ``>= minimum``."""
    if not is_integer(value):
        raise error(f"{name} must be an integer, got {value!r}")
    if int(value) < minimum:
        raise error(f"{name} must be at least {minimum}, got {value!r}")
    return int(value)


def check_positive_float(value: Any, name: str, error: type[Exception] = InvalidInputError) -> float:
    """``value`` as a float, if it is a finite number ``> 0``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise error(f"{name} must be a finite number > 0, got {value!r}")
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise error(f"{name} must be a finite number > 0, got {value!r}")
    return v


def check_via_nodes(
    via_nodes: Iterable[Any] | None,
    n_nodes: int,
    *,
    interior: bool = False,
    increasing: bool = False,
    name: str = "via node",
    error: type[Exception] = InvalidInputError,
) -> list[int]:
    """Validate via node indices of a trajectory of ``n_nodes`` nodes; returns them as ints.

    Args:
        via_nodes: The nodes (None: none).
        n_nodes: Nodes T of the trajectory.
        interior: Exclude start (0) and goal (T-1).
        increasing: Require strictly increasing nodes (no repeats).
        name: What the message calls one node.
        error: Exception type raised (a ValueError subclass).
    """
    if via_nodes is None:
        return []
    if isinstance(via_nodes, (str, bytes)) or not isinstance(via_nodes, Iterable):
        raise error(f"{name}s must be a list of integer indices, got {via_nodes!r}")
    lo, hi = (1, n_nodes - 2) if interior else (0, n_nodes - 1)
    out = []
    for v in via_nodes:
        if not is_integer(v):
            raise error(f"a {name} must be an integer index, got {v!r}")
        v = int(v)
        if not lo <= v <= hi:
            extra = "; start and goal are not via nodes" if interior else ""
            raise error(f"{name} {v} is outside [{lo}, {hi}] (a trajectory of {n_nodes} nodes{extra})")
        out.append(v)
    if increasing and any(b <= a for a, b in zip(out, out[1:])):
        raise error(f"{name}s must be strictly increasing, got {out}")
    return out


def as_real_array(value: Any, what: str, error: type[Exception] = InvalidInputError) -> np.ndarray:
    """``value`` as a float array, refusing what ``np.asarray(value, float)`` would silently change or
    fail on with numpy's words: complex numbers (the imaginary part dropped), ragged lists, text,
    booleans, objects.

    >>> as_real_array([[0, 1], [2]], "demonstration 0")
    Traceback (most recent call last):
    ...
    mccb.exceptions.InvalidInputError: demonstration 0 is a ragged list (its rows have different lengths: 2, 1); give a (T, n) array
    """
    if isinstance(value, np.ndarray):
        arr = value
    else:
        try:
            arr = np.asarray(value)
        except ValueError:  # numpy >= 1.24: an inhomogeneous list
            arr = None
        if arr is None or arr.dtype == object:
            lengths = _row_lengths(value)
            if lengths is not None and len(set(lengths)) > 1:
                shown = ", ".join(map(str, lengths[:6])) + (", ..." if len(lengths) > 6 else "")
                raise error(f"{what} is a ragged list (its rows have different lengths: {shown}); give a (T, n) array")
            if arr is None:
                raise error(f"{what} must be an array of real numbers")
    kind = arr.dtype.kind
    if kind == "c" or (kind == "O" and any(isinstance(v, complex) for v in arr.ravel()[:1000])):
        raise error(f"{what} holds complex numbers; mccb takes real numbers only (the imaginary part would be lost)")
    if kind not in "iuf":
        found = {"b": "booleans", "U": "text", "S": "bytes", "O": "objects that are not numbers"}.get(kind, str(arr.dtype))
        raise error(f"{what} must be numeric (real numbers), got {found}")
    return arr.astype(float, copy=True)


def _row_lengths(value: Any) -> list[int] | None:
    try:
        return [len(row) for row in value]
    except TypeError:
        return None


def check_magnitude(arr: np.ndarray, what: str, error: type[Exception] = InvalidInputError) -> np.ndarray:
    """Refuse finite values beyond :data:`MAX_MAGNITUDE` (whose squares would overflow to inf and NaN)."""
    finite = np.isfinite(arr)
    big = finite & (np.abs(np.where(finite, arr, 0.0)) > MAX_MAGNITUDE)
    if np.any(big):
        worst = float(np.max(np.abs(arr[big])))
        raise error(f"{what}: a value of magnitude {worst:.3g} is beyond the {MAX_MAGNITUDE:.0e} mccb computes with "
                    "(its square would overflow to inf and NaN); rescale the data (e.g. to metres)")
    return arr


def check_n_nodes(n_nodes: Any, name: str = "n_nodes", minimum: int = 3,
                  error: type[Exception] = InvalidInputError) -> int:
    """A node count: an integer in ``[minimum, MAX_NODES]``."""
    if not is_integer(n_nodes) or int(n_nodes) < minimum:
        raise error(f"{name} must be an integer of at least {minimum}, got {n_nodes!r}")
    if int(n_nodes) > MAX_NODES:
        raise error(f"{name} = {int(n_nodes)} is more than the {MAX_NODES} nodes mccb handles (about 400 bytes "
                    "and a fit's work grow with every node); resample to fewer")
    return int(n_nodes)


def check_duration(seconds: float, what: str, error: type[Exception] = InvalidInputError) -> float:
    """A demonstration's duration: finite and at least :data:`MIN_DURATION_S`."""
    if not np.isfinite(seconds) or seconds < MIN_DURATION_S:
        raise error(f"{what} lasts {seconds * 1e3:.3g} ms, less than the {MIN_DURATION_S * 1e3:.0f} ms a demonstration "
                    "needs; are its time stamps in seconds?")
    return float(seconds)


def available_memory() -> int:
    """Bytes of memory available to a new allocation (``MemAvailable``), else the physical memory."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_memory(need: float, what: str, error: type[Exception] = InvalidInputError) -> None:
    """Refuse a job whose estimate ``need`` (bytes) passes :data:`MEMORY_FRACTION` of the available memory."""
    limit = MEMORY_FRACTION * available_memory()
    if need > limit:
        raise error(f"{what} needs about {need / 1e9:.3g} GB, more than the limit of {limit / 1e9:.3g} GB (half the "
                    "memory available now)")
