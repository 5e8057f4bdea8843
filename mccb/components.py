"""The GMM size by leave-one-out cross-validation: ``MCCB(n_components="auto")``.

Every coordinate's GMM has K components (Sec. III-B; the paper does not say how
many). Too few smooth a skill's short features away: on RAIL picking at K = 5 the
Laplacian GMR loses the 2-3 cm lift after the first magnet, which the paper's
balance (alpha mostly on the Laplacian) then reproduces as a 2 mm bump; from
K = 6 it keeps the lift. Too many fit the demonstrations' noise. The right K
differs by skill, so it is chosen from the demonstrations:

.. math:: K^* = \\arg\\min_{K \\in \\mathcal K}\\ \\frac1N \\sum_{j=1}^{N}
          \\mathrm{SSE}\\big(X_r^{(-j),K}(P X_d^j),\\ X_d^j\\big),

where :math:`X_r^{(-j),K}` is the model fitted on the demonstrations without
:math:`X_d^j` at K components (its own encoding, beta and balance), reproducing
:math:`X_d^j` from its own start, goal and via points: the held-out error a new
situation asks about. The leave-one-out models are the ensemble's members
(:mod:`mccb.ensemble`), so for the default balance the selection costs no model
the ensemble does not need, only the other candidates' (|K| N + 1 fits in all).
Each member is fitted from scratch, exactly as ``MCCB(n_components=K,
weights="paper")`` on the other N - 1: nothing it starts from has seen the
demonstration it is scored on. (All |K| N are fitted together,
:meth:`mccb.MCCB.fit_together`: their EM in batches and their alpha searches
side by side, to the same numbers as one fit each.) (Starting the members' EM and alpha search from
the model of all N demonstrations made the fit 30 % faster but leaked the held-out
demonstration into the choice, which then favoured larger K; not adopted.)

Long demonstrations: the choice runs on at most :data:`SELECTION_NODES` (100) nodes, an
even subsample of the demonstrations that keeps every constrained node
(:func:`selection_nodes`; the paper's 100-node data is used whole), and the
members are then fitted on the whole demonstrations at the chosen K. K counts
the Gaussians over the phase t in [0, 1], which the subsample spans alike, and
the choice costs the same at any length (the members at full length cost
N + 1 fits, as for a fixed K).

Under ``mccb evaluate --protocol loo`` this runs inside each training fold
(nested): the held-out demonstration is never seen. With fewer than
:data:`mccb.ensemble.MIN_DEMONSTRATIONS` demonstrations ``"auto"`` is
:data:`FALLBACK_COMPONENTS`, the paper protocol's K.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from mccb.exceptions import InvalidInputError

__all__ = ["COMPONENT_CANDIDATES", "FALLBACK_COMPONENTS", "SELECTION_NODES", "ComponentSearch", "candidates_of",
           "held_out_error", "selection_nodes"]

#: The sizes ``n_components="auto"`` chooses among.
COMPONENT_CANDIDATES = (4, 5, 6, 7, 8)
#: ``"auto"`` with too few demonstrations to cross-validate: the paper protocol's size.
FALLBACK_COMPONENTS = 5
#: Most nodes the choice of K runs on (longer demonstrations are subsampled for it): the
#: resolution of the paper's data, at which the choice was measured.
SELECTION_NODES = 100


@dataclass(frozen=True)
class ComponentSearch:
    """Outcome of the cross-validated choice of K (``MCCB.component_search_``).

    Attributes:
        candidates: The sizes tried.
        errors: Mean held-out SSE of each candidate (the module doc's criterion).
        chosen: The size of least error (the smaller one on a tie).
        n_nodes: Nodes of the demonstrations the errors were measured on (a subsample of
            long demonstrations, see :func:`selection_nodes`).
    """

    candidates: tuple[int, ...]
    errors: np.ndarray
    chosen: int
    n_nodes: int


def selection_nodes(n_nodes: int, constrained: Sequence[int], most: int = SELECTION_NODES) -> np.ndarray:
    """The nodes K is chosen on: all of them up to ``most``, else every ``constrained`` node
    and evenly spaced ones (the first and the last among them), at most ``most`` in all, sorted."""
    if n_nodes <= most:
        return np.arange(n_nodes)
    fixed = np.unique(np.asarray(constrained, dtype=np.intp))
    even = np.round(np.linspace(0, n_nodes - 1, max(2, most - len(fixed)))).astype(np.intp)
    return np.union1d(even, fixed)


def candidates_of(n_components: Any, n_nodes: int) -> tuple[int, ...]:
    """The sizes an ``n_components`` value asks to choose among, for ``n_nodes`` nodes.

    An int is itself; ``"auto"`` is :data:`COMPONENT_CANDIDATES` below ``n_nodes``; a
    sequence of positive ints is those sizes (sorted, without repeats).

    Raises:
        InvalidInputError: anything else, or no size below ``n_nodes``.
    """
    if isinstance(n_components, str):
        if n_components != "auto":
            raise InvalidInputError(f"n_components must be a positive int, 'auto' or a list of them, "
                                    f"got {n_components!r}")
        sizes = tuple(K for K in COMPONENT_CANDIDATES if K < n_nodes)
        if not sizes:
            raise InvalidInputError(f"{n_nodes} nodes are too few for n_components='auto' (sizes "
                                    f"{COMPONENT_CANDIDATES}); use more nodes or give a smaller n_components")
        return sizes
    if isinstance(n_components, (int, np.integer)) and not isinstance(n_components, bool):
        sizes = (int(n_components),)
    else:
        try:
            sizes = tuple(sorted({int(K) for K in n_components if float(K) == int(K)}))
            ok = len(sizes) == len(list(n_components)) and len(sizes) > 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise InvalidInputError(f"n_components must be a positive int, 'auto' or a list of distinct positive "
                                    f"ints, got {n_components!r}")
    if min(sizes) < 1:
        raise InvalidInputError(f"n_components must be positive, got {n_components!r}")
    if max(sizes) >= n_nodes:
        raise InvalidInputError(f"{n_nodes} nodes are too few for {max(sizes)} Gaussian components; "
                                f"use more nodes (n_nodes > n_components) or fewer components")
    return sizes


def held_out_error(members: Sequence[Any], D: np.ndarray, nodes: np.ndarray) -> float:
    """Mean SSE of member j reproducing demonstration j from its own points at ``nodes``.

    Member j must not have seen demonstration j (:func:`mccb.ensemble.fit_members`).
    """
    if len(members) != D.shape[0]:
        raise InvalidInputError(f"{len(members)} members for {D.shape[0]} demonstrations")
    inner = [int(k) for k in nodes if 0 < k < D.shape[1] - 1]
    errors = [np.sum((m.reproduce(D[j, 0], D[j, -1], {k: D[j, k] for k in inner}) - D[j]) ** 2)
              for j, m in enumerate(members)]
    return float(np.mean(errors))
