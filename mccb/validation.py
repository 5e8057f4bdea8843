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
from typing import Any, Iterable

import numpy as np

from mccb.exceptions import InvalidInputError

__all__ = ["check_positive_int", "check_positive_float", "check_via_nodes", "is_integer"]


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
