"""The method table: every way mccb can learn and reproduce a skill, by name.

A method is a :class:`Reproducer` (``fit(D, via_nodes=...)``, then
``reproduce(start, goal, via)``) plus the constraints it *enforces*, i.e. meets
exactly: ``"start"``, ``"goal"``, ``"via"`` and ``"bounds"`` (position bounds,
``reproduce(..., lower=, upper=)``). ``mccb evaluate``, ``mccb benchmark sim``
and ``mccb run`` all build their methods from :data:`METHODS`; a new baseline is
one class and one :func:`register_method` call.

MCCB's own weighting is called ``"mccb"`` here and in every result file: the
library's default balance (``weights="mccb"``, alias ``"auto"``; today the
ensemble of :mod:`mccb.ensemble`). ``"mccb-paper"`` is the paper's balance
(w = alpha / beta, eqs. 17-21, alpha by the least training error), so every
table shows both. The paper's weightings share one encoding (:func:`fit_methods`
fits it once).

>>> sorted(METHODS)[:3]
['cartesian', 'dmp', 'laplacian']
>>> METHODS["mccb"].label, sorted(METHODS["mccb"].enforces)
('MCCB', ['bounds', 'goal', 'start', 'via'])
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, Sequence, runtime_checkable

import numpy as np

from mccb.exceptions import InvalidInputError

__all__ = [
    "Reproducer",
    "MethodSpec",
    "METHODS",
    "CONSTRAINTS",
    "N_NODES",
    "N_COMPONENTS",
    "register_method",
    "unregister_method",
    "enforces",
    "make_method",
    "fit_methods",
    "check_methods",
]

#: Nodes of every preprocessed demonstration, and Gaussian components per coordinate (Sec. IV).
N_NODES = 100
N_COMPONENTS = 5
#: The constraint kinds a method may enforce.
CONSTRAINTS: frozenset[str] = frozenset({"start", "goal", "via", "bounds"})


@runtime_checkable
class Reproducer(Protocol):
    """What every method is: fitted on (N, T, n) demonstrations, reproduces (T, n) trajectories.

    ``enforces`` names the constraints the method meets exactly (a subset of
    :data:`CONSTRAINTS`); the others it may accept and approximate or ignore.
    """

    enforces: frozenset[str]

    def fit(self, D: Any, via_nodes: Sequence[int] | None = None) -> "Reproducer": ...

    def reproduce(self, start: Any, goal: Any, via: Any = None) -> np.ndarray: ...


def enforces(model: Any) -> frozenset[str]:
    """The constraints ``model`` declares it enforces (none if it declares nothing)."""
    return frozenset(getattr(model, "enforces", frozenset()))


@dataclass(frozen=True)
class MethodSpec:
    """One entry of the method table.

    Attributes:
        name: What the user types and what the result files say.
        label: What tables and figures say.
        factory: ``factory()`` -> an unfitted :class:`Reproducer`.
        enforces: Constraints met exactly (copied from the reproducer class when not given).
        preset: For the MCCB weightings: the ``weights`` preset; methods with a
            preset share one fitted encoding.
    """

    name: str
    label: str
    factory: Callable[[], Any]
    enforces: frozenset[str] = field(default_factory=frozenset)
    preset: str | None = None


class _Registry(Mapping[str, MethodSpec]):
    """name -> :class:`MethodSpec`, in registration order; ``in``, iteration and ``",".join`` see its names."""

    def __init__(self) -> None:
        self._specs: dict[str, MethodSpec] = {}

    def __getitem__(self, name: str) -> MethodSpec:
        return self._specs[name]

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._specs))

    def __len__(self) -> int:
        return len(self._specs)

    def __repr__(self) -> str:
        return f"METHODS({', '.join(self._specs)})"


#: The method table, in the order of every result table.
METHODS = _Registry()


def register_method(
    name: str,
    factory: Callable[[], Any],
    label: str | None = None,
    enforces: frozenset[str] | set[str] | None = None,
    preset: str | None = None,
) -> MethodSpec:
    """Add a method to :data:`METHODS` (at the end) and return its entry.

    Raises:
        InvalidInputError: the name is taken, or ``enforces`` names an unknown constraint.
    """
    if name in METHODS._specs:
        raise InvalidInputError(f"a method named {name!r} is already registered")
    if enforces is None:
        enforces = getattr(factory, "enforces", None) or getattr(factory(), "enforces", frozenset())
    bad = set(enforces) - CONSTRAINTS
    if bad:
        raise InvalidInputError(f"unknown constraint kind(s) {sorted(bad)}; choose from {sorted(CONSTRAINTS)}")
    spec = MethodSpec(name, label or name, factory, frozenset(enforces), preset)
    METHODS._specs[name] = spec
    return spec


def unregister_method(name: str) -> None:
    """Remove a method (for tests that register a toy one)."""
    METHODS._specs.pop(name, None)


def check_methods(methods: Sequence[str]) -> tuple[str, ...]:
    """The methods, validated and in table order."""
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise InvalidInputError(f"unknown method(s) {unknown}; choose from {', '.join(METHODS)}")
    return tuple(m for m in METHODS if m in methods)


def make_method(name: str) -> Any:
    """An unfitted reproducer of method ``name``."""
    check_methods([name])
    return METHODS[name].factory()


def _fit(model: Any, D: np.ndarray, via_nodes: Sequence[int]) -> Any:
    return model.fit(D, via_nodes=list(via_nodes))


def fit_methods(D: np.ndarray, methods: Sequence[str], via_nodes: Sequence[int]) -> tuple[dict[str, Any], Any, Any]:
    """Fit every method on the training demonstrations D.

    The MCCB presets at the paper's K share one encoding: one fit (with the
    alpha search only when "mccb-paper" is wanted), the others through
    :meth:`MCCB.with_weights`; "mccb" (the default, its own K by
    cross-validation) is fitted on its own. Returns the fitted methods, the
    "mccb" model (None without it) and the model that holds the shared encoding
    (the "mccb" model when it is the only preset; None without any preset).
    """
    fitted: dict[str, Any] = {}
    auto = base = None
    if "mccb" in methods:  # its GMM size is its own (n_components="auto", mccb.components)
        auto = fitted["mccb"] = _fit(make_method("mccb"), D, via_nodes)
    presets = [m for m in methods if METHODS[m].preset is not None and m != "mccb"]
    if presets:
        # the fit that runs the alpha search (the paper's), the others at the paper's K share its encoding
        first = "mccb-paper" if "mccb-paper" in presets else presets[0]
        base = _fit(make_method(first), D, via_nodes)
        for m in presets:
            fitted[m] = base if m == first else base.with_weights(METHODS[m].preset)
    base = base if base is not None else auto
    for m in methods:
        if m not in fitted:
            fitted[m] = _fit(make_method(m), D, via_nodes)
    return fitted, auto, base


def _mccb_factory(preset: str) -> Callable[[], Any]:
    def factory() -> Any:
        from mccb.model import MCCB

        if preset == "mccb":  # the default: its GMM size chosen by cross-validation (mccb.components)
            return MCCB(weights=preset, random_state=0)
        return MCCB(n_components=N_COMPONENTS, weights=preset, random_state=0)

    factory.enforces = frozenset(CONSTRAINTS)  # type: ignore[attr-defined]
    return factory


def _promp() -> Any:
    from mccb.baselines import ProMPBaseline

    return ProMPBaseline()


def _dmp() -> Any:
    from mccb.baselines import DMPBaseline

    return DMPBaseline()


for _name, _label in (("cartesian", "Cartesian"), ("tangent", "Tangent"), ("laplacian", "Laplacian"),
                      ("uniform", "Uniform"), ("mccb", "MCCB")):
    register_method(_name, _mccb_factory(_name), _label, CONSTRAINTS, preset=_name)
# the paper's balance, one model (alpha by the least training error), beside the default ("mccb": the ensemble)
register_method("mccb-paper", _mccb_factory("paper"), "MCCB (paper's balance)", CONSTRAINTS, preset="paper")
register_method("promp", _promp, "ProMP", {"start", "goal", "via"})
register_method("dmp", _dmp, "DMP", {"start"})
