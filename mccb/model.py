"""The MCCB estimator: encode, balance, reproduce (Section III).

Example
-------
>>> import numpy as np, mccb
>>> t = np.linspace(0, 1, 60)
>>> demos = [np.c_[t, np.sin(np.pi * t) * (1 + 0.1 * j)] for j in range(4)]
>>> D = mccb.preprocess(demos, n_nodes=60)
>>> model = mccb.MCCB(n_components=4).fit(D)
>>> X = model.reproduce(start=[0.0, 0.1], goal=[1.0, 0.0], via={30: [0.5, 1.2]})
>>> X.shape, bool(np.allclose(X[30], [0.5, 1.2]))
((60, 2), True)
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from os import PathLike
from typing import TYPE_CHECKING, Sequence

import numpy as np
from sklearn.base import BaseEstimator

from mccb.balancing import (BALANCES, DEFAULT_BALANCE, PAPER_BALANCE, AlphaProblem, AlphaSearchResult,
                            BalanceProblem, balance, scaling_factors, search_alphas)
from mccb.constraints import Bounds, PointConstraints, ViaPoints, batch_points
from mccb.components import FALLBACK_COMPONENTS, ComponentSearch, candidates_of, held_out_error, selection_nodes
from mccb.coordinates import DEFAULT_COORDINATES, Coordinate
from mccb.ensemble import ENSEMBLE, MIN_DEMONSTRATIONS, fit_members, fit_subsets, mean_reproduction
from mccb.exceptions import InfeasibleProblemError, InvalidInputError, ModelFileError, NotFittedError, SolverError
from mccb.gmr import GaussianMixtureRegression, fit_regressions
from mccb.objective import CoordinateCost
from mccb.persistence import (arrays_to_model, join_members, load_arrays, model_to_arrays, save_arrays,
                              split_members)
from mccb.solvers import BoundedSolver, ConvexSolver, EqualitySolver
from mccb.threads import single_threaded
from mccb.validation import (MAX_NODES, as_real_array, check_magnitude, check_positive_float, check_positive_int,
                             check_via_nodes, is_integer)

if TYPE_CHECKING:
    from mccb.parallel import Executor

__all__ = ["MCCB", "PRESETS", "Encoding", "encode", "encode_many", "check_demonstrations"]

#: The paper's five approaches (Sec. IV). "mccb" is MCCB by :data:`mccb.balancing.DEFAULT_BALANCE`,
#: the best measured held out: ``"ensemble"`` (:mod:`mccb.ensemble`), the mean reproduction of
#: the paper's MCCB (w = alpha / beta, eqs. 17-21) over the leave-one-out subsets, at the GMM
#: size they cross-validate best (:mod:`mccb.components`).
#: ``"paper"`` names the paper's balance (one model, alpha by the least training error), and
#: every key of :data:`mccb.balancing.BALANCES` is accepted too (the alpha objectives measured
#: by ``scripts/balance_study.py``).
PRESETS = ("cartesian", "tangent", "laplacian", "uniform", "mccb")
#: Other names accepted for a preset: "auto" is "mccb" (saved models and older code use it).
PRESET_ALIASES = {"auto": "mccb"}


@dataclass(frozen=True)
class Encoding:
    """The three GMM/GMR encodings of a set of demonstrations.

    Attributes:
        costs: One :class:`~mccb.objective.CoordinateCost` per coordinate.
        gmms: The fitted :class:`~mccb.gmr.GaussianMixtureRegression` per coordinate
            (None for a model loaded from a file).
    """

    costs: tuple[CoordinateCost, ...]
    gmms: tuple[GaussianMixtureRegression | None, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.costs)


def node_times(n_rows: int, n_nodes: int) -> np.ndarray:
    """Time of operator row r: r / (T - 1), the phase in [0, 1]."""
    return np.arange(n_rows) / (n_nodes - 1)


def encode(
    demos: np.ndarray,
    coordinates: Sequence[Coordinate] = DEFAULT_COORDINATES,
    n_components: int = 5,
    reg_covar: float = 1e-6,
    random_state: int | None = 0,
    max_em_samples: int | None = None,
) -> Encoding:
    """Fit one GMM per coordinate on (time, A X_d^j) and read GMR at each row.

    Eqs. (4)-(11): coordinate c of demonstration j is :math:`A_c X_d^j`; its rows
    are paired with their phase :math:`t = r / (T-1)`. ``max_em_samples`` caps the
    samples EM sees (every k-th, see :class:`~mccb.gmr.GaussianMixtureRegression`);
    GMR is still read at every row.
    """
    return encode_many([demos], coordinates, [n_components], reg_covar, random_state, max_em_samples)[0]


def encode_many(
    datasets: Sequence[np.ndarray],
    coordinates: Sequence[Coordinate],
    n_components: Sequence[int],
    reg_covar: float = 1e-6,
    random_state: int | None = 0,
    max_em_samples: int | None = None,
) -> list[Encoding]:
    """:func:`encode` of many sets of demonstrations, set i at ``n_components[i]`` components.

    The same encodings as one :func:`encode` each; the EM of all their GMMs runs in batches
    (:func:`mccb.gmr.fit_regressions`: one per size and sample count), which is what makes the
    default fit's thirty leave-one-out encodings cheap.
    """
    gmms, ts, Ys, parts = [], [], [], []
    for demos, K in zip(datasets, n_components):
        N, T, n = demos.shape
        operators = [coord.operator(T) for coord in coordinates]
        rows = [node_times(A.shape[0], T) for A in operators]
        own = [GaussianMixtureRegression(n_components=K, reg_covar=reg_covar, random_state=random_state,
                                         max_em_samples=max_em_samples) for _ in coordinates]
        gmms += own
        ts += [np.tile(t_rows, N) for t_rows in rows]
        Ys += [np.concatenate([np.asarray(A @ X) for X in demos]) for A in operators]  # (N R, n) each
        parts.append((operators, rows, own))
    fit_regressions(gmms, ts, Ys)
    encodings = []
    for operators, rows, own in parts:
        costs = []
        for coord, A, t_rows, gmr in zip(coordinates, operators, rows, own):
            pred = gmr.predict(t_rows)
            costs.append(CoordinateCost(coord.name, A, pred.mean, pred.covariance))
        encodings.append(Encoding(costs=tuple(costs), gmms=tuple(own)))
    return encodings


def check_demonstrations(D, who: str = "MCCB") -> np.ndarray:
    """Validate time-aligned demonstrations for :meth:`MCCB.fit`; returns a float copy (N, T, n).

    Refused, with the reason: shapes that differ, ragged lists, complex numbers (their imaginary
    part would be dropped), NaN or inf, values beyond :data:`mccb.validation.MAX_MAGNITUDE`
    (whose squares overflow), more than :data:`mccb.validation.MAX_NODES` nodes.
    """
    if not isinstance(D, np.ndarray):
        try:
            shapes = {np.shape(X) for X in D}
        except (TypeError, ValueError) as exc:
            raise InvalidInputError("demonstrations must be an (N, T, n) array or a list of (T, n) arrays") from exc
        if len(shapes) > 1:
            raise InvalidInputError(
                f"demonstrations have different shapes {sorted(shapes)}; resample and align them "
                "first with mccb.preprocess(demos, n_nodes=...)"
            )
    arr = as_real_array(D, "demonstrations")
    if arr.ndim != 3:
        raise InvalidInputError(
            f"demonstrations must be an (N, T, n) array, got shape {arr.shape}; "
            "mccb.preprocess turns a list of (T_i, n) arrays into one"
        )
    if arr.shape[0] < 2:
        raise InvalidInputError(f"{who} needs at least two demonstrations, got {arr.shape[0]}")
    if arr.shape[1] > MAX_NODES:
        raise InvalidInputError(f"demonstrations of {arr.shape[1]} nodes are more than the {MAX_NODES} mccb handles; "
                                "resample them with mccb.preprocess(demos, n_nodes=...)")
    if not np.all(np.isfinite(arr)):
        j, t, d = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidInputError(f"demonstration {j} has a NaN or inf at node {t}, axis {d}")
    return check_magnitude(arr, "the demonstrations")


#: The parameters a saved model records (:meth:`MCCB.to_arrays`); changed after fit, they no longer
#: describe the fitted attributes.
_SAVED_PARAMS = ("weights", "reg_covar", "alpha_resolution", "random_state", "coordinates")


def _same_param(a, b) -> bool:
    if a is b:
        return True
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    try:
        return bool(np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float)))
    except (TypeError, ValueError):
        return False


class MCCB(BaseEstimator):
    """Multi-Coordinate Cost Balancing (Ravichandar et al., ICRA 2019).

    A scikit-learn estimator: the arguments are stored as given and checked in
    :meth:`fit`, so :func:`sklearn.base.clone`, ``get_params`` and
    ``set_params`` work. It enforces start, goal, via points and bounds
    (:attr:`enforces`, see :class:`mccb.methods.Reproducer`).

    Args:
        n_components: Gaussian components K of each coordinate's GMM: an int (the
            paper protocol's is 5); ``"auto"``: K among
            :data:`mccb.components.COMPONENT_CANDIDATES` (4 to 8) of least held-out
            reproduction error over the leave-one-out models (:mod:`mccb.components`;
            5 with fewer than 5 demonstrations); a list of sizes to choose among so;
            None (the default): ``"auto"`` for the default balance (``weights="mccb"``,
            the ensemble), 5 for every other weighting (``"paper"``, the fixed ones, ...).
        weights: ``"mccb"`` (alias ``"auto"``): the default balance,
            :data:`mccb.balancing.DEFAULT_BALANCE`, today ``"ensemble"``: the mean
            reproduction of the paper's MCCB fitted on each leave-one-out subset, at the
            GMM size those members cross-validate best (:mod:`mccb.ensemble`,
            :mod:`mccb.components`; the best held out on every dataset measured; with
            fewer than 5 demonstrations the paper's MCCB alone, K = 5); ``"paper"``: the
            paper's balance, w = alpha / beta (eq. 17) with alpha by the least
            training error (eqs. 19-21), one model; another balance of
            :data:`mccb.balancing.BALANCES` (alpha
            objectives measured by ``scripts/balance_study.py``); one of the
            baselines ``"cartesian"`` (1, 0, 0), ``"tangent"`` (0, 1, 0),
            ``"laplacian"`` (0, 0, 1), ``"uniform"`` (1/3 each, no beta
            scaling, as the paper defines it), or explicit non-negative weights
            (one per coordinate, not all zero).
        reg_covar: Covariance ridge of the GMMs and of GMR, relative to the data variance.
        max_em_samples: Most samples (time, coordinate) each GMM's EM sees, evenly
            thinned beyond (None: all). The default, 6,000, leaves the paper's
            datasets untouched (7 x 100 samples) and keeps the GMM fits constant in
            T for long demonstrations; a fitting-time setting, not saved with the model.
        alpha_resolution: The alpha search's grid step is 1 / alpha_resolution.
        random_state: Seed of the GMM fits.
        coordinates: The coordinate systems (default: Cartesian, tangent, Laplacian).

    Attributes:
        n_nodes_: Nodes T of the demonstrations.
        n_dims_: Dimension n.
        beta_: (C,) scaling factors, eq. (18).
        alpha_: (C,) preferential weights on the simplex; for a fixed preset,
            the alpha that gives its weights (alpha ∝ w · beta).
        weights_: (C,) the weights w used in eq. (12).
        via_nodes_: Via nodes used during balancing.
        encoding_: The per-coordinate GMR encodings and costs.
        mean_: (T, n) the Cartesian GMR mean.
        alpha_search_: Details of the alpha search (balances only, e.g. ``"mccb"``).
        members_: The ensemble's members (``"ensemble"``: member j is the paper's MCCB
            without demonstration j; ``reproduce`` returns their mean); empty for one model.
            The ensemble's own ``encoding_``, ``alpha_`` and ``weights_`` are the paper's
            balance on all demonstrations (for :meth:`cost`, :meth:`with_weights`).
        balance_: The balance that chose alpha (``"paper"``, ``"cv"``, ...), None for
            fixed weights.
    """

    #: Constraints met exactly by :meth:`reproduce` (see :mod:`mccb.methods`).
    enforces = frozenset({"start", "goal", "via", "bounds"})

    def __init__(
        self,
        n_components: int | str | Sequence[int] | None = None,
        weights: str | Sequence[float] = "mccb",
        reg_covar: float = 1e-6,
        alpha_resolution: int = 20,
        random_state: int | None = 0,
        coordinates: Sequence[Coordinate] | None = None,
        max_em_samples: int | None = 6000,
    ) -> None:
        self.n_components = n_components
        self.weights = weights
        self.reg_covar = reg_covar
        self.max_em_samples = max_em_samples
        self.alpha_resolution = alpha_resolution
        self.random_state = random_state
        self.coordinates = coordinates

    # ------------------------------------------------------------------ fitting
    def _coordinates(self) -> tuple[Coordinate, ...]:
        return tuple(DEFAULT_COORDINATES if self.coordinates is None else self.coordinates)

    def _check_params(self, n_coords: int) -> None:
        seed = self.random_state
        if seed is not None and (not is_integer(seed) or not 0 <= int(seed) < 2**32):
            raise InvalidInputError(
                f"random_state must be an integer in [0, 2**32) or None, got {seed!r}: the model is fitted on "
                "subsets (possibly in parallel) that must each draw the same numbers, and it is saved with its seed")
        candidates_of(self._n_components(), 10**9)
        check_positive_int(self.alpha_resolution, "alpha_resolution")
        check_positive_float(self.reg_covar, "reg_covar")
        if self.max_em_samples is not None:
            check_positive_int(self.max_em_samples, "max_em_samples")
        _preset_weights(self.weights, self._coordinates(), None)

    def fit(self, D, via_nodes: Sequence[int] | None = None, executor: "Executor | None" = None) -> "MCCB":
        """Encode the demonstrations and learn the weights.

        Args:
            D: (N, T, n) time-aligned demonstrations (see :func:`mccb.preprocess`).
            via_nodes: Nodes whose positions constrain demonstration j's
                reproduction during balancing, besides its start and goal
                (e.g. the picking points). Each demonstration's own points at
                these nodes are used.
            executor: An :class:`mccb.parallel.Executor` (e.g. ``LocalExecutor()``, a
                process pool on every core) to fit the leave-one-out models of the
                ensemble and of ``n_components="auto"`` on, one task each; the fitted
                model is the same as without it (None: all in this process, fitted
                together by :meth:`fit_together`).

        Returns:
            self

        Numerical libraries run on one thread meanwhile (:func:`mccb.threads.single_threaded`),
        so the fit's time does not depend on the machine's load and its result not on the
        thread count.
        """
        with single_threaded():
            self._fit(D, via_nodes, executor)
        self._check_fitted_finite()
        self._fit_params = self._params_snapshot()
        return self

    def _params_snapshot(self) -> dict:
        return {k: getattr(self, k) for k in _SAVED_PARAMS}

    def _check_fitted_finite(self) -> None:
        """Refuse a fit whose weights or encodings overflowed (degenerate demonstrations)."""
        parts = {"weights_": self.weights_, "alpha_": self.alpha_, "beta_": self.beta_,
                 **{f"the {c.name} encoding": c.covariance for c in self.encoding_.costs},
                 **{f"the {c.name} mean": c.mean for c in self.encoding_.costs}}
        bad = [name for name, value in parts.items() if not np.all(np.isfinite(value))]
        if bad:
            raise InvalidInputError(f"fitting these demonstrations gave NaN or inf in {', '.join(bad)}: they are "
                                    "numerically degenerate (e.g. of a scale whose squares overflow, or all alike)")

    def _fit(self, D, via_nodes: Sequence[int] | None, executor: "Executor | None" = None) -> "MCCB":
        coords = self._coordinates()
        self._check_params(len(coords))
        D = check_demonstrations(D)
        N, T, n = D.shape
        nodes = _balancing_nodes(via_nodes, T)
        spec = self._n_components()
        candidates = candidates_of(spec, T)
        self.component_search_: ComponentSearch | None = None
        if len(candidates) > 1 and N < MIN_DEMONSTRATIONS:
            if not isinstance(spec, str):
                raise InvalidInputError(
                    f"choosing n_components among {list(candidates)} cross-validates over the demonstrations "
                    f"and needs at least {MIN_DEMONSTRATIONS}, got {N}: give one n_components")
            candidates = (FALLBACK_COMPONENTS,)
        ensemble = self._balance() == ENSEMBLE and N >= MIN_DEMONSTRATIONS
        if len(candidates) == 1:
            self._fit_at(D, nodes, candidates[0])
            if ensemble:
                self.members_ = fit_members(lambda: self._member(candidates[0]), D, nodes[1:-1], executor)
            return self
        # n_components chosen by the leave-one-out models' held-out error (mccb.components);
        # for the ensemble those models are its members. All |K| N fits are independent tasks.
        # Long demonstrations are subsampled for the choice (SELECTION_NODES), the members refitted whole.
        keep = selection_nodes(T, nodes)
        Ds, nodes_s = D[:, keep], np.searchsorted(keep, nodes)
        jobs = [(self._member(K) if ensemble else self._clone(K), np.delete(Ds, j, axis=0))
                for K in candidates for j in range(N)]
        fitted = fit_subsets(jobs, nodes_s[1:-1], executor)
        members = [fitted[i * N:(i + 1) * N] for i in range(len(candidates))]
        errors = np.array([held_out_error(m, Ds, nodes_s) for m in members])
        best = int(np.argmin(errors))
        K = candidates[best]
        self._fit_at(D, nodes, K)
        if ensemble:
            self.members_ = members[best] if len(keep) == T else fit_members(lambda: self._member(K), D,
                                                                              nodes[1:-1], executor)
        self.component_search_ = ComponentSearch(candidates, errors, K, len(keep))
        return self

    def _fit_at(self, D: np.ndarray, nodes: np.ndarray, K: int) -> "MCCB":
        """Encode at K components and learn the weights: one model, no members."""
        _fit_models([(self, D, nodes, K)])
        return self

    @classmethod
    def fit_together(cls, models: Sequence["MCCB"], datasets: Sequence, via_nodes: Sequence[int] | None = None
                     ) -> list["MCCB"]:
        """``[m.fit(D, via_nodes) for m, D in zip(models, datasets)]``: the same fitted models, faster.

        Models of one GMM size each, without ensemble members (e.g. the default fit's
        leave-one-out models, ``MCCB(n_components=K, weights="paper")``), are fitted together:
        their GMMs' EM in batches (:func:`encode_many`) and their paper's alpha searches side by
        side (:func:`mccb.balancing.search_alphas`). Each model's numbers are its own, whatever
        else is fitted with it. Any other model is fitted on its own.

        Returns:
            The models, fitted.
        """
        if len(models) != len(datasets):
            raise InvalidInputError(f"{len(models)} models for {len(datasets)} sets of demonstrations")
        with single_threaded():
            entries = []
            for model, D in zip(models, datasets):
                model._check_params(len(model._coordinates()))
                D = check_demonstrations(D)
                candidates = candidates_of(model._n_components(), D.shape[1])
                if len(candidates) == 1 and not (model._balance() == ENSEMBLE and D.shape[0] >= MIN_DEMONSTRATIONS):
                    model.component_search_ = None
                    entries.append((model, D, _balancing_nodes(via_nodes, D.shape[1]), candidates[0]))
                else:
                    model._fit(D, via_nodes)
            _fit_models(entries)
        return list(models)

    def _set_encoding(self, encoding: Encoding, D: np.ndarray, nodes: np.ndarray, K: int) -> None:
        """The fitted state of an encoding at K of the demonstrations D: beta, the solvers, no members."""
        self.encoding_ = encoding
        self.n_components_ = K
        self.n_nodes_, self.n_dims_ = D.shape[1], D.shape[2]
        self.via_nodes_ = nodes[1:-1].copy()
        self.beta_ = scaling_factors(self.encoding_.costs, D)
        self._init_solvers()
        self.members_: list[MCCB] = []

    def _set_alpha(self, result: AlphaSearchResult | None, name: str | None, preset: np.ndarray | None) -> None:
        """The weights of a balance's alpha search (``result``, by balance ``name``) or of a preset."""
        self.alpha_search_: AlphaSearchResult | None = result
        self.balance_: str | None = name
        if result is not None:
            self.alpha_ = result.alpha
            self.weights_ = result.alpha / self.beta_
        else:
            self.weights_ = preset
            a = preset * self.beta_
            self.alpha_ = a / a.sum()

    def _n_components(self) -> int | str | Sequence[int]:
        """``n_components``, None resolved: ``"auto"`` for the ensemble (the default balance), else the
        paper protocol's 5."""
        if self.n_components is not None:
            return self.n_components
        return "auto" if self._balance() == ENSEMBLE else FALLBACK_COMPONENTS

    def _balance(self) -> str | None:
        """The balance ``weights`` names (None for fixed weights)."""
        return _balance_name(self.weights) if isinstance(self.weights, str) else None

    def _encoder(self, coords: Sequence[Coordinate], K: int | None = None):
        """The encoding of this model's hyper-parameters (at K components, default its own), for
        subsets of the demonstrations."""
        K = self.n_components_ if K is None else int(K)
        reg, seed, cap = float(self.reg_covar), self.random_state, self._em_cap()
        return lambda demos: encode(demos, coords, K, reg, seed, cap).costs

    def _clone(self, K: int, weights: str | Sequence[float] | None = None) -> "MCCB":
        """An unfitted model with this one's hyper-parameters at K components (and ``weights``)."""
        return MCCB(K, self.weights if weights is None else weights, self.reg_covar, self.alpha_resolution,
                    self.random_state, self.coordinates, self.max_em_samples)

    def _member(self, K: int) -> "MCCB":
        """An unfitted member of the ensemble: this model's hyper-parameters at K, the paper's balance."""
        return self._clone(K, PAPER_BALANCE)

    def _em_cap(self) -> int | None:
        return None if self.max_em_samples is None else int(self.max_em_samples)

    def _init_solvers(self) -> None:
        self._equality = EqualitySolver(self.encoding_.costs)
        self._convex: dict[bytes, BoundedSolver] = {}

    def with_weights(self, weights: str | Sequence[float]) -> "MCCB":
        """A copy of this fitted model with other weights, sharing its encoding.

        A balance (``"mccb"``, ``"paper"``, ...) needs the demonstrations, so it
        is only accepted if this model was fitted with that same balance.
        Handy for comparing the paper's five approaches on one fit.
        """
        self._check_fitted()
        # at this model's fitted size: the copy shares its encoding
        other = MCCB(self.n_components_, weights, self.reg_covar, self.alpha_resolution, self.random_state,
                     self.coordinates, self.max_em_samples)
        other.encoding_, other.n_nodes_, other.n_dims_ = self.encoding_, self.n_nodes_, self.n_dims_
        other.n_components_ = self.n_components_
        other.component_search_ = getattr(self, "component_search_", None)
        other.via_nodes_, other.beta_ = self.via_nodes_, self.beta_
        other._init_solvers()
        other.members_ = []
        other._fit_params = other._params_snapshot()
        preset = _preset_weights(weights, self._coordinates(), self.beta_)
        if preset is not None:
            other.alpha_search_, other.weights_, other.balance_ = None, preset, None
            a = preset * self.beta_
            other.alpha_ = a / a.sum()
        elif self.alpha_search_ is not None and _balance_name(weights) in _alphas_of(getattr(self, "balance_", None)):
            other.alpha_search_, other.alpha_, other.weights_ = self.alpha_search_, self.alpha_, self.weights_
            other.balance_ = _balance_name(weights)
            other.members_ = list(self.members_) if other.balance_ == self.balance_ else []
        else:
            raise InvalidInputError(f"with_weights({weights!r}) needs the demonstrations: "
                                    f"fit MCCB(weights={weights!r}) on them instead")
        return other

    # ------------------------------------------------------------- reproducing
    def _check_fitted(self) -> None:
        if not hasattr(self, "encoding_"):
            raise NotFittedError("this MCCB model is not fitted yet: call fit(D) (or MCCB.load) first")

    @property
    def mean_(self) -> np.ndarray:
        """(T, n) Cartesian GMR mean, or the first coordinate's mean."""
        self._check_fitted()
        return self.encoding_.costs[0].mean

    def constraints(self, start, goal, via: ViaPoints = None) -> PointConstraints:
        """Validated point constraints for this model's T and n."""
        self._check_fitted()
        return PointConstraints.from_points(start, goal, via, self.n_nodes_, self.n_dims_)

    def reproduce(
        self,
        start,
        goal,
        via: ViaPoints = None,
        *,
        lower=None,
        upper=None,
        max_step: float | None = None,
    ) -> np.ndarray:
        """Solve eqs. (12)-(13) for a new start, goal and via points.

        Args:
            start: (n,) position of node 0.
            goal: (n,) position of node T-1.
            via: ``{node: point}`` (or (node, point) pairs) met exactly.
            lower, upper: Per-axis position bounds, shape (n,) or (T, n), with
                -inf/inf where unbounded (e.g. ``lower=[-inf, -inf, 0.0]``).
            max_step: Largest Euclidean distance between consecutive nodes.

        Returns:
            (T, n) reproduction. With equality constraints only it is the exact
            KKT solution; with bounds, :class:`~mccb.solvers.BoundedSolver`'s,
            feasible to 1e-9 m and certified within a relative 1e-9 of the
            optimal objective (``model.last_solve_report`` says by how much). If
            its Newton systems turn numerically singular (badly conditioned
            problems), the independent cvxpy/Clarabel solver answers instead,
            accepted only with status ``optimal`` (``last_solve_report`` is then None).

        Raises:
            InvalidInputError: bad points or bounds.
            InfeasibleProblemError: no trajectory meets the constraints.
            SolverError: the bounded problem was not solved to tolerance by either solver.
        """
        self._check_fitted()
        points = self.constraints(start, goal, via)
        bounds = Bounds.from_user(lower, upper, max_step, self.n_nodes_, self.n_dims_)
        if self.members_:  # the ensemble (mccb.ensemble): the mean of its members' reproductions
            X = mean_reproduction(self.members_, points.nodes, points.values, lambda m: m.reproduce(
                start, goal, via, lower=lower, upper=upper, max_step=max_step))
            # with bounds: the members' worst certified gap (None if one answered by the reference solver)
            reports = [m.last_solve_report for m in self.members_] if bounds is not None else [None]
            self.last_solve_report = None if None in reports else max(reports, key=lambda r: r.relative_gap)
            return self._finite(X, points.values)
        if bounds is None:
            return self._finite(self._equality.solve(self.weights_, points.nodes, points.values), points.values)
        key = np.asarray(self.weights_, dtype=float).tobytes()
        if key not in self._convex:
            self._convex[key] = BoundedSolver(self.encoding_.costs, self.weights_)
        solver = self._convex[key]
        with single_threaded():
            try:
                X = solver.solve(points, bounds)
            except SolverError as exc:
                # Numerically singular Newton systems (badly conditioned problems): the independent
                # cvxpy/Clarabel solver, whose answer is taken only with status "optimal".
                X = self._reference_solve(points, bounds, exc)
                self.last_solve_report = None
                return self._finite(X, points.values)
        self.last_solve_report = solver.last_report
        return self._finite(X, points.values)

    def _finite(self, X: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """``X`` if it is finite; else the error, naming what overflowed."""
        if np.all(np.isfinite(X)):
            return X
        raise SolverError(
            f"the reproduction holds NaN or inf (targets up to {float(np.max(np.abs(targets))):.3g} in magnitude, "
            f"weights up to {float(np.max(self.weights_)):.3g}): this model's weights or covariances are numerically "
            "degenerate for these targets")

    def _reference_solve(self, points, bounds, cause: Exception) -> np.ndarray:
        try:
            return ConvexSolver(self.encoding_.costs, self.weights_).solve(points, bounds)
        except (SolverError, InfeasibleProblemError):
            raise cause from None

    def reproduce_batch(self, starts, goals, via=None) -> np.ndarray:
        """Many reproductions with the same via nodes, sharing one factorisation.

        Equal to ``np.stack([self.reproduce(s, g, v) for ...])`` to rounding
        (1e-13 m on RAIL picking; equality constraints only), but the banded
        KKT matrix is factorised once. The solution is affine in the fixed
        points, :math:`x = x_0 + Z v`; past twice as many trajectories as fixed
        entries, Z is formed once (one solve per fixed entry) and the batch is
        one matrix product: about 2 us per trajectory at 100 nodes.

        Args:
            starts, goals: (B, n) positions of node 0 and node T-1.
            via: ``{node: points}`` with points (B, n) (or (n,) shared by all),
                or a sequence of B mappings ``{node: point}`` with the same nodes.

        Returns:
            (B, T, n) reproductions.

        Raises:
            InvalidInputError: bad shapes or points, mappings with different nodes.
        """
        self._check_fitted()
        nodes, values = batch_points(starts, goals, via, self.n_nodes_, self.n_dims_)
        if len(values) == 0:
            return np.zeros((0, self.n_nodes_, self.n_dims_))
        if self.members_:
            X = mean_reproduction(self.members_, nodes, values, lambda m: m.reproduce_batch(starts, goals, via))
            return self._finite(X, values)
        with single_threaded():
            return self._finite(self._equality.solve(self.weights_, nodes, values), values)

    def cost(self, X) -> np.ndarray:
        """The per-coordinate costs (J_C, J_G, J_L) of a (T, n) trajectory."""
        self._check_fitted()
        X = as_real_array(X, "the trajectory")
        if X.shape != (self.n_nodes_, self.n_dims_):
            raise InvalidInputError(f"trajectory must have shape ({self.n_nodes_}, {self.n_dims_}), got {X.shape}")
        return np.array([c.value(X) for c in self.encoding_.costs])

    # ------------------------------------------------------------- persistence
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The fitted model as a plain dict of arrays (see :mod:`mccb.persistence` for the keys).

        Custom coordinates are saved by their operator at this model's T (CSR
        data, indices, indptr, shape); :meth:`from_arrays` restores them as
        fixed-size coordinates.
        """
        self._check_fitted()
        self._check_params_unchanged()
        params = dict(self.get_params(deep=False), n_components=self.n_components_)  # the size fitted
        return join_members(model_to_arrays(params, self._fitted_state()),
                            [member.to_arrays() for member in self.members_])

    def _check_params_unchanged(self) -> None:
        """A parameter changed by ``set_params`` after fit no longer describes the fitted attributes:
        saving it would write a file whose parameters and weights disagree."""
        fitted = getattr(self, "_fit_params", None)
        if fitted is None:
            return
        for key, old in fitted.items():
            new = getattr(self, key)
            if not _same_param(old, new):
                raise InvalidInputError(
                    f"{key} was changed after fit ({old!r} -> {new!r}), but the fitted model is still the one of "
                    f"{key}={old!r}: fit again to use {new!r} (or with_weights() for other weights), or set it back "
                    "before saving")

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], source: str = "arrays") -> "MCCB":
        """Rebuild a model from :meth:`to_arrays`; every field is validated.

        Raises:
            ModelFileError: a field is missing, of the wrong shape, not finite,
                a covariance not positive definite or a via node out of range
                (the message names the field and ``source``).
        """
        params, state = arrays_to_model(arrays, source)
        model = cls(**params)
        model._set_fitted_state(state, source)
        model.members_ = [cls.from_arrays(member, f"{source}, ensemble member {j}")
                          for j, member in enumerate(split_members(arrays, source))]
        return model

    def _fitted_state(self) -> dict:
        return {"costs": self.encoding_.costs, "gmms": self.encoding_.gmms, "weights_": self.weights_, "alpha_": self.alpha_, "beta_": self.beta_,
                "via_nodes_": self.via_nodes_, "n_nodes_": self.n_nodes_, "n_dims_": self.n_dims_}

    def _set_fitted_state(self, state: dict, source: str = "arrays") -> None:
        self.encoding_ = Encoding(costs=tuple(state["costs"]), gmms=tuple(state["gmms"]))
        self.n_nodes_, self.n_dims_ = state["n_nodes_"], state["n_dims_"]
        self.weights_, self.alpha_, self.beta_ = state["weights_"], state["alpha_"], state["beta_"]
        self.via_nodes_ = state["via_nodes_"]
        self.n_components_ = int(self.n_components)  # a saved model holds the size it was fitted at
        self.component_search_ = None
        self.alpha_search_ = None
        self.members_ = []
        self._init_solvers()
        self._fit_params = self._params_snapshot()
        self._check_solvable(source)

    def _check_solvable(self, source: str) -> None:
        """A loaded model must reproduce its own mean's end points to finite numbers: weights such as
        1e308 pass every field's check, yet overflow in the solve."""
        mean = self.encoding_.costs[0].mean
        ends = np.stack([mean[0], mean[-1]]) if mean.shape == (self.n_nodes_, self.n_dims_) else \
            np.zeros((2, self.n_dims_))
        with np.errstate(all="ignore"):
            try:
                X = self._equality.solve(self.weights_, np.array([0, self.n_nodes_ - 1]), ends)
            except (InvalidInputError, SolverError, np.linalg.LinAlgError, ValueError, FloatingPointError):
                X = np.array([np.nan])
        if not np.all(np.isfinite(X)):
            raise ModelFileError(f"{source}: field 'weights_' ({np.asarray(self.weights_).tolist()}) with these "
                                 "covariances is numerically degenerate: the model's own mean does not reproduce to "
                                 "finite numbers")

    def save(self, path: str | PathLike) -> None:
        """Save the fitted model to one ``.npz`` file (see :mod:`mccb.persistence`)."""
        save_arrays(self.to_arrays(), path)

    @classmethod
    def load(cls, path: str | PathLike) -> "MCCB":
        """Load a model saved by :meth:`save`, validating every field (:meth:`from_arrays`)."""
        return cls.from_arrays(load_arrays(path), str(path))

    def __repr__(self) -> str:
        w = self.weights if isinstance(self.weights, str) else list(np.asarray(self.weights, dtype=float))
        return f"MCCB(n_components={self.n_components}, weights={w!r}, random_state={self.random_state})"


def _fit_models(entries: Sequence[tuple[MCCB, np.ndarray, np.ndarray, int]]) -> None:
    """Encode and balance models (model, demonstrations, balancing nodes, K), none with members.

    The encodings of models with the same coordinates and GMM settings are fitted by one
    :func:`encode_many`; the paper's balance of all of them (the ensemble's own alpha is the
    paper's, on all N: for cost(), with_weights() and display) by one
    :func:`mccb.balancing.search_alphas` per grid resolution; other balances one by one.
    """
    groups: dict[tuple, list[int]] = {}
    for i, (model, _, _, _) in enumerate(entries):
        key = (tuple(id(c) for c in model._coordinates()), float(model.reg_covar), model.random_state,
               model._em_cap())
        groups.setdefault(key, []).append(i)
    encodings: list[Encoding | None] = [None] * len(entries)
    for idx in groups.values():
        first = entries[idx[0]][0]
        fitted = encode_many([entries[i][1] for i in idx], first._coordinates(), [entries[i][3] for i in idx],
                             float(first.reg_covar), first.random_state, first._em_cap())
        for i, encoding in zip(idx, fitted):
            encodings[i] = encoding
    papers: dict[int, list[int]] = {}  # alpha_resolution -> the models balanced by the paper's alpha search
    for i, ((model, D, nodes, K), encoding) in enumerate(zip(entries, encodings)):
        model._set_encoding(encoding, D, nodes, K)
        preset = _preset_weights(model.weights, model._coordinates(), model.beta_)
        name = _balance_name(str(model.weights)) if preset is None else None
        if preset is not None:
            model._set_alpha(None, None, preset)
        elif name in (PAPER_BALANCE, ENSEMBLE):
            papers.setdefault(int(model.alpha_resolution), []).append(i)
        else:
            problem = BalanceProblem(D, nodes, model._equality, model.beta_,
                                     model._encoder(model._coordinates(), K), int(model.alpha_resolution))
            model._set_alpha(balance(name, problem), name, None)
    for resolution, idx in papers.items():
        problems = [AlphaProblem(entries[i][0]._equality, entries[i][0].beta_, entries[i][1], entries[i][2])
                    for i in idx]
        for i, result in zip(idx, search_alphas(problems, resolution)):
            model = entries[i][0]
            model._set_alpha(result, _balance_name(str(model.weights)), None)


def _balance_name(weights) -> str | None:
    """The balance a weights value names (``"mccb"``/``"auto"``: the default balance; ``"paper"``,
    ``"cv"``, ...), None for anything else."""
    if not isinstance(weights, str):
        return None
    if PRESET_ALIASES.get(weights, weights) == "mccb":
        return DEFAULT_BALANCE
    return weights if weights in BALANCES or weights == ENSEMBLE else None


def _alphas_of(balance_name: str | None) -> tuple[str | None, ...]:
    """The balances whose alpha a model fitted with ``balance_name`` holds: its own, and for the
    ensemble the paper's too (its own alpha is the paper's balance on all demonstrations)."""
    return (balance_name, PAPER_BALANCE) if balance_name == ENSEMBLE else (balance_name,)


def _balancing_nodes(via_nodes, T: int) -> np.ndarray:
    nodes = {0, T - 1, *check_via_nodes(via_nodes, T)}
    return np.array(sorted(nodes), dtype=int)


def _preset_weights(weights, coords: Sequence[Coordinate], beta: np.ndarray | None) -> np.ndarray | None:
    """Weights of a preset or explicit vector; None for a balance ("auto", "paper", ...)."""
    names = [c.name for c in coords]
    C = len(coords)
    if isinstance(weights, str):
        if _balance_name(weights) is not None:
            return None
        if weights == "uniform":
            return np.full(C, 1.0 / C)
        if weights in names:
            return np.eye(C)[names.index(weights)]
        raise InvalidInputError(f"unknown weight preset {weights!r}; choose one of {', '.join(PRESETS)} "
                                f"(other balances: {', '.join(b for b in (ENSEMBLE, *BALANCES) if b not in PRESETS)}) "
                                "or give one non-negative weight per coordinate")
    try:
        w = np.asarray(weights, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"weights must be a preset name or {C} numbers, got {weights!r}") from exc
    if w.shape != (C,):
        raise InvalidInputError(f"weights must have one entry per coordinate ({C}), got shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InvalidInputError(f"weights must be finite and non-negative, got {w.tolist()}")
    if not np.any(w > 0):
        raise InvalidInputError("weights are all zero; at least one coordinate needs a positive weight")
    return w
