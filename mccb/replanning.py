"""Re-planning from an executed prefix: a reproduction solved again while it runs.

A robot that executes a reproduction and sees a via point or the goal move must re-plan
without undoing what it has done: the nodes already passed, :math:`x_0, \\dots, x_k`, are kept
as equality constraints, and the via points and goal after node k take their new values.
For MCCB that is eq. (12)-(13) with the fixed set :math:`C_k = \\{0, \\dots, k\\} \\cup V \\cup
\\{T-1\\}`:

.. math:: H_{F_k F_k}\\, x_{F_k} = g_{F_k} - H_{F_k C_k}\\, x_{C_k}, \\qquad F_k = \\{k+1, \\dots, T-1\\} \\setminus V

(:mod:`mccb.solvers`' reduced system). Solved as :meth:`mccb.MCCB.reproduce` would, every
re-plan factorises a new system: the fixed set changes with k. :class:`MCCBReplanner` factorises
**once**: in reversed node order (node T-1 first), with the via and goal entries fixed (their
rows and columns replaced by :math:`dI`), the free nodes after k are the *leading* block of the
matrix, and the Cholesky factor of a leading principal block is the leading block of the factor
(:math:`A = LL^\\top \\Rightarrow A_{11} = L_{11} L_{11}^\\top`; Golub and Van Loan, *Matrix
Computations*, 4th ed., Sec. 4.2). One banded factorisation per member, made when the
re-planner is built, serves every k; a re-plan is one banded product for the right-hand side and
two banded triangular solves. The ensemble's members (:mod:`mccb.ensemble`) are batched: their
leading blocks are laid side by side as one block-diagonal banded matrix (the blocks do not
couple), so all members are solved by one LAPACK call, and the mean is taken as
:func:`mccb.ensemble.mean_reproduction` takes it. The result equals the full re-solve
(``model.reproduce(start, goal, via={1: x_1, ..., k: x_k, ...})``, :func:`full_replan`) to
rounding (``tests/test_replanning.py``; 1e-13 m on the sim's picking skill).

With a lower bound (the table), a re-plan that would cross it is solved again with the bound on
the nodes after k (:meth:`mccb.MCCB.reproduce` with ``lower``, the interior-point solver): the
fast path is the unbounded one, and :attr:`MCCBReplanner.last_bounded` says when the slow one ran.

The baselines re-plan in their own way: :class:`DMPReplanner` switches the DMP's goal online,
integrating on from its state at node k (the goal switching DMPs were made for, Ijspeert et al.
2013, Sec. 3.1); :class:`ProMPReplanner` conditions the ProMP again, on the last two executed
nodes and the new via points and goal (Paraschos et al. 2013). :func:`replanner` picks the one for
a fitted model.

>>> import numpy as np, mccb
>>> t = np.linspace(0, 1, 40)
>>> D = np.stack([np.c_[t, np.sin(np.pi * t) * (1 + 0.1 * j), 0.1 * t] for j in range(5)])
>>> model = mccb.MCCB(n_components=3, weights="paper").fit(D, via_nodes=[20])
>>> planner = replanner(model)
>>> X = planner.plan(D[0, 0], D[0, -1], {20: D[0, 20]})
>>> Y = planner.replan(X, 10, D[0, -1] + [0.0, 0.1, 0.0], {20: D[0, 20] + [0.05, 0.0, 0.0]})
>>> bool(np.array_equal(Y[:11], X[:11])), bool(np.allclose(Y[20], D[0, 20] + [0.05, 0, 0]))
(True, True)
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any, Mapping, Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dpbtrf as _pbtrf
from scipy.linalg.lapack import dpbtrs as _pbtrs

from mccb.baselines import DMPBaseline, ProMPBaseline
from mccb.constraints import PointConstraints
from mccb.exceptions import InfeasibleProblemError, InvalidInputError, NotFittedError
from mccb.model import MCCB
from mccb.solvers import lower_band
from mccb.validation import as_real_array, check_magnitude, is_integer

__all__ = ["Replanner", "MCCBReplanner", "DMPReplanner", "ProMPReplanner", "replanner", "full_replan",
           "check_replan", "can_replan", "plans_as_reproduce"]


@runtime_checkable
class Replanner(Protocol):
    """What re-plans a reproduction while it runs (see the module doc).

    ``plan`` is the first reproduction; ``replan(plan, node, goal, via)`` returns a new (T, n)
    reproduction equal to ``plan`` on nodes ``0 .. node`` (executed), through the via points after
    ``node`` and ending at ``goal``. Via points at or before ``node`` are passed: their new values are
    ignored.
    """

    def plan(self, start: Any, goal: Any, via: Mapping[int, Any] | None = None, lower: Any = None) -> np.ndarray: ...

    def replan(self, plan: Any, node: int, goal: Any, via: Mapping[int, Any] | None = None,
               lower: Any = None) -> np.ndarray: ...


def check_replan(plan: Any, node: Any, goal: Any, via: Mapping[int, Any] | None, n_nodes: int,
                 n_dims: int) -> tuple[np.ndarray, int, PointConstraints]:
    """``plan`` as a float (T, n) array, the executed node and the new points, validated.

    Returns the plan, ``node`` and the point constraints of the re-plan: the plan's start, the new
    goal and the via points after ``node`` (those at or before it are passed). The points are checked
    as one array (real, finite, within :data:`mccb.validation.MAX_MAGNITUDE`): a re-plan runs at the
    control rate, where :meth:`PointConstraints.from_points`' point-by-point messages cost a third of it.

    Raises:
        InvalidInputError: a plan of another shape or not finite, a node outside [0, T-2], a via node
            that is not an integer in [1, T-2], a point of the wrong shape or not finite.
    """
    X = as_real_array(plan, "the plan")
    if X.shape != (n_nodes, n_dims) or not np.isfinite(X).all():
        raise InvalidInputError(f"the plan must be a finite ({n_nodes}, {n_dims}) array, got shape {X.shape}")
    if not is_integer(node) or not 0 <= int(node) <= n_nodes - 2:
        raise InvalidInputError(f"the executed node must be an integer in [0, {n_nodes - 2}], got {node!r}")
    k = int(node)
    nodes, values = [n_nodes - 1], [goal]
    for v, p in (via or {}).items():
        if not is_integer(v) or not 0 < int(v) < n_nodes - 1:
            raise InvalidInputError(f"via node {v!r} is not an integer in [1, {n_nodes - 2}]")
        if int(v) > k:
            nodes.append(int(v))
            values.append(p)
    try:
        P = as_real_array(values, "the goal and via points")
    except InvalidInputError as exc:
        raise InvalidInputError(f"the goal and via points must be points of {n_dims} real numbers ({exc})") from None
    if P.shape != (len(nodes), n_dims) or not np.isfinite(P).all():
        raise InvalidInputError(f"the goal and via points must be finite points of dimension {n_dims}, got "
                                f"{[np.shape(v) for v in values]}")
    check_magnitude(P, "the goal and via points")
    order = np.argsort(nodes)
    nodes_all = np.concatenate([[0], np.asarray(nodes)[order]])
    return X, k, PointConstraints(nodes=nodes_all, values=np.concatenate([X[:1], P[order]]))


def full_replan(model: Any, plan: Any, node: int, goal: Any, via: Mapping[int, Any] | None = None,
                lower: Any = None) -> np.ndarray:
    """The re-plan solved from scratch: ``model.reproduce`` with the executed nodes as via points.

    The reference :class:`MCCBReplanner` is checked against (and the cost it saves): each call
    builds and factorises a new system per member. ``lower`` bounds the nodes after ``node``.
    """
    T, n = model.n_nodes_, model.n_dims_
    X, k, points = check_replan(plan, node, goal, via, T, n)
    fixed = {i: X[i] for i in range(1, k + 1)}
    fixed.update({int(v): p for v, p in zip(points.nodes, points.values) if 0 < v < T - 1})
    if lower is None:
        return model.reproduce(X[0], points.values[-1], fixed)
    return model.reproduce(X[0], points.values[-1], fixed, lower=_after(lower, k, T, n))


def _after(lower: Any, k: int, T: int, n: int) -> np.ndarray:
    """A (T, n) lower bound holding ``lower`` on nodes after ``k`` only (the executed ones are done)."""
    lo = np.broadcast_to(as_real_array(lower, "lower"), (T, n)).astype(float)
    lo[: k + 1] = -np.inf
    return lo


def _violates(X: np.ndarray, lower: Any, k: int) -> bool:
    if lower is None:
        return False
    lo = np.broadcast_to(np.asarray(lower, float), X.shape)
    return bool(np.any(X[k + 1:] < lo[k + 1:] - 1e-9))


class MCCBReplanner:
    """Re-plans an MCCB reproduction from an executed prefix, one factorisation per member for every k.

    Args:
        model: a fitted :class:`mccb.MCCB` (the default ensemble, or one model). The factorisation for
            the via nodes it was balanced on is made here; other via nodes get theirs at their first
            re-plan.

    Attributes:
        last_bounded: whether the last :meth:`replan` crossed ``lower`` and was solved again with it.
    """

    def __init__(self, model: MCCB) -> None:
        if not isinstance(model, MCCB) or not hasattr(model, "encoding_"):
            raise NotFittedError("MCCBReplanner needs a fitted mccb.MCCB")
        self.model = model
        self.n_nodes, self.n_dims = model.n_nodes_, model.n_dims_
        members = list(model.members_) or [model]
        N = self.n_nodes * self.n_dims
        self.rev = np.arange(N)[::-1]
        hessians, grads = [], []
        for m in members:  # the objective of each member, in reversed node order
            H = sum(float(w) * c.H for w, c in zip(m.weights_, m.encoding_.costs))
            g = sum(float(w) * c.g for w, c in zip(m.weights_, m.encoding_.costs))
            hessians.append(sp.csr_matrix(H)[self.rev][:, self.rev])
            grads.append(np.asarray(g, float)[self.rev])
        self.bandwidth = max(int(np.max(np.abs(C.tocoo().row - C.tocoo().col), initial=0)) for C in hessians)
        self._bands = np.stack([lower_band(H, self.bandwidth) for H in hessians])  # (G, bw + 1, N)
        self._H = sp.block_diag(hessians, format="csr")  # the G members side by side, for one product
        self._g = np.concatenate(grads)
        self._d = self._bands[:, 0, :].mean(axis=1)
        self._d = np.where(self._d == 0, 1.0, self._d)
        self._factors: OrderedDict = OrderedDict()
        self._blocks: OrderedDict = OrderedDict()
        self.last_bounded = False
        # factorised now, for the via nodes the model was balanced on (those a skill's re-plans move),
        # so that no re-plan pays for it
        self._factor(tuple(int(v) for v in getattr(model, "via_nodes_", ()) if 0 < int(v) < self.n_nodes - 1))

    @property
    def n_members(self) -> int:
        return self._bands.shape[0]

    def _factor(self, via_nodes: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, int]:
        """The members' factors with these via nodes and the goal fixed (reversed order), the fixed
        entries (reversed indices) and how many leading columns are factorised."""
        entry = self._factors.get(via_nodes)
        if entry is not None:
            return entry
        T, n, N = self.n_nodes, self.n_dims, self.n_nodes * self.n_dims
        nodes = np.array(sorted({*via_nodes, T - 1}))
        fixed = np.sort(N - 1 - (nodes[:, None] * n + np.arange(n)).reshape(-1))
        bands = self._bands.copy()
        bw = self.bandwidth
        for o in range(bw + 1):  # zero the fixed entries' rows and columns: ab[o, j] = H[j + o, j]
            cols = np.concatenate([fixed, fixed - o])
            cols = cols[(cols >= 0) & (cols + o < N)]
            bands[:, o, cols] = 0.0
        bands[:, 0, fixed] = self._d[:, None]
        factors = np.empty_like(bands)
        valid = N
        for j, band in enumerate(bands):
            factor, info = _pbtrf(band, lower=1)
            # info > 0: the leading minor of that order is singular (a weighting the first nodes do not
            # determine): the columns before it are exact, and serve the re-plans that fix those nodes
            valid = min(valid, N if info == 0 else info - 1)
            factors[j] = factor
        entry = (factors, fixed, valid)
        self._factors[via_nodes] = entry
        while len(self._factors) > 8:
            self._factors.popitem(last=False)
        return entry

    def _leading(self, key: tuple[int, ...], factors: np.ndarray, m: int) -> np.ndarray:
        """The members' leading blocks of order m side by side: one banded matrix of G blocks, which do
        not couple (kept per executed node: a worker re-plans one model in many rollouts)."""
        ab = self._blocks.get((key, m))
        if ab is None:
            G, bw = self.n_members, self.bandwidth
            ab = np.ascontiguousarray(factors[:, :, :m].transpose(1, 0, 2)).reshape(bw + 1, G, m)
            for o in range(1, bw + 1):
                ab[o, :, m - o:] = 0.0  # entries below the leading block, which would reach into the next one
            ab = self._blocks[(key, m)] = ab.reshape(bw + 1, G * m)
            while len(self._blocks) > 2 * self.n_nodes:
                self._blocks.popitem(last=False)
        return ab

    def plan(self, start: Any, goal: Any, via: Mapping[int, Any] | None = None, lower: Any = None) -> np.ndarray:
        """The first reproduction: ``model.reproduce`` (with ``lower`` when it would cross it)."""
        X = self.model.reproduce(start, goal, via)
        self.last_bounded = _violates(X, lower, -1)
        if self.last_bounded:
            X = self.model.reproduce(start, goal, via, lower=lower)
        return X

    def replan(self, plan: Any, node: int, goal: Any, via: Mapping[int, Any] | None = None,
               lower: Any = None) -> np.ndarray:
        """``plan`` kept on nodes ``0 .. node``, re-solved after it for the new via points and goal.

        Raises:
            InvalidInputError: bad plan, node or points.
            InfeasibleProblemError: the weighting leaves the re-plan without a unique solution, or
                no re-plan meets ``lower``.
        """
        T, n, N = self.n_nodes, self.n_dims, self.n_nodes * self.n_dims
        X, k, points = check_replan(plan, node, goal, via, T, n)
        # a factor fixing the via nodes already passed too serves: they lie in the executed block, outside
        # the leading one (so one factorisation serves a whole rollout, however its via points pass)
        given = tuple(sorted({int(v) for v in (via or {}) if 0 < int(v) < T - 1}))
        factors, fixed, valid = self._factor(given)
        m = (T - 1 - k) * n  # the free block: nodes T-1 .. k+1 in reversed order
        if m > valid:
            raise InfeasibleProblemError(f"re-planning after node {k} has no unique solution with this weighting: "
                                         "give a positive weight to a coordinate the constraints determine")
        values = X.copy()
        values[points.nodes] = points.values
        xr = values.reshape(-1)[self.rev]  # the fixed values (reversed order): executed nodes, via points, goal
        inside = fixed[fixed < m]  # via and goal entries inside the free block
        x = xr.copy()
        x[:m] = 0.0
        x[inside] = xr[inside]
        G = self.n_members
        rhs = (self._g - self._H @ np.tile(x, G)).reshape(G, N)[:, :m]  # g_F - H_FC x_C, for each member
        rhs[:, inside] = self._d[:, None] * x[inside]
        y, info = _pbtrs(self._leading(given, factors, m), rhs.reshape(-1), lower=1)
        if info != 0:  # pragma: no cover - only on an invalid argument
            raise RuntimeError(f"LAPACK pbtrs failed with info={info}")
        out = xr.copy()
        out[:m] = y.reshape(G, m).mean(axis=0)
        Y = out[self.rev].reshape(T, n)
        Y[: k + 1] = X[: k + 1]
        Y[points.nodes[points.nodes > k]] = points.values[points.nodes > k]  # exactly, as the ensemble sets them
        self.last_bounded = _violates(Y, lower, k)
        if self.last_bounded:
            later = {int(v): p for v, p in zip(points.nodes, points.values) if 0 < v < T - 1}
            Y = full_replan(self.model, X, k, points.values[-1], later, lower)
        return Y


class DMPReplanner:
    """A DMP whose goal is switched online: it integrates on from its state at the executed node.

    The DMP's state (position, velocity, phase) at every node of the plans it made is kept, so a
    re-plan at node k continues from the exact state the executed plan had there, with the new
    goal; via points are ignored, as the DMP ignores them (:class:`mccb.baselines.DMPBaseline`).
    """

    def __init__(self, model: DMPBaseline) -> None:
        if not isinstance(model, DMPBaseline) or not hasattr(model, "dmp_"):
            raise NotFittedError("DMPReplanner needs a fitted DMPBaseline")
        self.model = model
        self.n_nodes, self.n_dims = model.n_nodes_, model.n_dims_
        self._states: OrderedDict = OrderedDict()  # plan bytes -> (velocities (T, n), phase times (T,))

    def _run(self, k: int, start: np.ndarray, goal: np.ndarray, head: tuple[np.ndarray, np.ndarray, np.ndarray]
             ) -> np.ndarray:
        """Nodes k+1 .. T-1 integrated towards ``goal`` from the state at node k of ``head`` (positions,
        velocities and times of the nodes up to k)."""
        dmp = self.model.dmp_
        dmp.configure(start_y=start.copy(), goal_y=goal.copy())
        dmp.reset()
        T = self.n_nodes
        Y, V, times = np.empty((T, self.n_dims)), np.empty((T, self.n_dims)), np.empty(T)
        Y[: k + 1], V[: k + 1], times[: k + 1] = head[0][: k + 1], head[1][: k + 1], head[2][: k + 1]
        dmp.t = float(times[k])  # the time as the steps accumulated it, so a re-plan repeats them exactly
        dmp.current_y, dmp.current_yd = Y[k].copy(), V[k].copy()
        dmp.initialized = True
        for i in range(k + 1, T):
            Y[i], V[i] = dmp.step(Y[i - 1], V[i - 1])
            times[i] = dmp.t
        self._states[Y.tobytes()] = (V, times)
        while len(self._states) > 16:
            self._states.popitem(last=False)
        return Y

    def plan(self, start: Any, goal: Any, via: Mapping[int, Any] | None = None, lower: Any = None) -> np.ndarray:
        """The DMP run from ``start`` at rest to ``goal``, step by step (``lower`` is not enforced)."""
        T, n = self.n_nodes, self.n_dims
        points = PointConstraints.from_points(start, goal, via, T, n)
        s, g = points.values[0], points.values[-1]
        return self._run(0, s, g, (s[None, :], np.zeros((1, n)), np.zeros(1)))

    def replan(self, plan: Any, node: int, goal: Any, via: Mapping[int, Any] | None = None,
               lower: Any = None) -> np.ndarray:
        """``plan`` up to ``node``, then the DMP from its state there towards the new ``goal``.

        Raises:
            InvalidInputError: ``plan`` is not one this re-planner made (its states are unknown).
        """
        X, k, points = check_replan(plan, node, goal, via, self.n_nodes, self.n_dims)
        state = self._states.get(X.tobytes())
        if state is None:
            raise InvalidInputError("this DMP re-planner did not make the plan given: start from its plan()")
        return self._run(k, X[0], points.values[-1], (X, *state))


class ProMPReplanner:
    """A ProMP conditioned again: on the last two executed nodes, the via points after them and the goal.

    Conditioning on the executed nodes k-1 and k keeps the new mean's position and (to the
    observation noise) its velocity at node k; the nodes up to k are the executed plan's.
    """

    def __init__(self, model: ProMPBaseline) -> None:
        if not isinstance(model, ProMPBaseline) or not hasattr(model, "promp_"):
            raise NotFittedError("ProMPReplanner needs a fitted ProMPBaseline")
        self.model = model
        self.n_nodes, self.n_dims = model.n_nodes_, model.n_dims_

    def plan(self, start: Any, goal: Any, via: Mapping[int, Any] | None = None, lower: Any = None) -> np.ndarray:
        """``model.reproduce`` (``lower`` is not enforced)."""
        return self.model.reproduce(start, goal, via)

    def replan(self, plan: Any, node: int, goal: Any, via: Mapping[int, Any] | None = None,
               lower: Any = None) -> np.ndarray:
        X, k, points = check_replan(plan, node, goal, via, self.n_nodes, self.n_dims)
        T, n = self.n_nodes, self.n_dims
        model = self.model
        y_cov = (model.obs_std * model.scale_) ** 2 * np.eye(n)
        observed = [(i, X[i]) for i in sorted({max(k - 1, 0), k})]
        observed += [(int(v), p) for v, p in zip(points.nodes, points.values) if v > k]
        promp = model.promp_
        for i, y in observed:
            promp = promp.condition_position(np.asarray(y, float), y_cov=y_cov, t=i / (T - 1), t_max=1.0)
        Y = np.ascontiguousarray(promp.mean_trajectory(np.linspace(0.0, 1.0, T)), dtype=float)
        Y[: k + 1] = X[: k + 1]
        return Y


def replanner(model: Any) -> Replanner:
    """The re-planner of a fitted model: :class:`MCCBReplanner`, :class:`DMPReplanner` or :class:`ProMPReplanner`.

    Raises:
        InvalidInputError: a model no re-planner knows.
    """
    for kind, cls in _REPLANNERS:
        if isinstance(model, kind):
            return cls(model)
    raise InvalidInputError(f"{type(model).__name__} cannot re-plan from an executed prefix; re-planning knows "
                            "mccb.MCCB, mccb.baselines.DMPBaseline and mccb.baselines.ProMPBaseline")


def can_replan(model: Any) -> bool:
    """Whether :func:`replanner` knows ``model``'s kind (fitted or not)."""
    return isinstance(model, _KINDS)


def plans_as_reproduce(model: Any) -> bool:
    """Whether the re-planner's first plan is ``model.reproduce``'s, bit for bit (fitted or not): MCCB's
    and the ProMP's are; the DMP's is integrated step by step (to keep its states), equal to its
    open-loop run to rounding only. A re-planner that never re-plans then runs exactly the model."""
    return isinstance(model, (MCCB, ProMPBaseline))


#: The model kinds a re-planner knows, and their re-planners.
_REPLANNERS = ((MCCB, MCCBReplanner), (DMPBaseline, DMPReplanner), (ProMPBaseline, ProMPReplanner))
_KINDS = tuple(kind for kind, _ in _REPLANNERS)
