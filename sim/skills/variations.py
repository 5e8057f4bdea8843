"""How a new scene differs from the nominal one: the props and the start placed anew, by seed.

A variation is an object handed to the code that lays a scene out (dm_control's variation
and initializer style), not numbers threaded down the calls. :class:`Placement` moves a
layout's start by up to ``start_range`` in x and y and half that in z, and hands the skill
a draw of prop offsets, uniform in x and y up to ``prop_range`` (skill frame), to move its
props with (:meth:`~sim.skills.base.SkillLayout.randomized`: which props move together is
the skill's knowledge; e.g. picking moves each block on its own and the place point by
half, pressing the pegged base as a whole, pushing the box). A draw that breaks a layout's
own checks (blocks overlapping, a prop out of reach, the Panda hand not fitting between
picking's blocks) is drawn again, up to ``max_tries`` times.

:func:`scene_layout` draws scene ``k`` of a seed from ``numpy.random.default_rng([seed, k])``,
so scene k is the same whatever the number of scenes; :func:`random_layouts` draws K of them.

:class:`MidMove` varies a scene *while it runs*: the prop the plan depends on
(:attr:`~sim.skills.base.SkillLayout.moving_prop`: picking's second block, pressing's peg base,
pushing's box) moves ``distance`` in a random horizontal direction at a random time of the first half
of the motion (:data:`MOVE_WINDOW`) that is at least :data:`MOVE_LEAD` of the motion before the plan
first needs that prop (pressing's first press is at 45 % of its motion, so its base moves at 10-30 %;
picking's and pushing's props are needed at 65 % and move at 10-50 %), drawn as a :class:`PropMove`
that the rollout applies (:mod:`sim.skills.world`).

>>> from sim.skills import PressingLayout
>>> a, b = random_layouts(PressingLayout(), 2, seed=4)
>>> a == scene_layout(PressingLayout(), seed=4, k=0), a == b
(True, False)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.exceptions import SimInputError, InvalidLayoutError
from sim.skills.base import SkillLayout
from sim.skills.picking import HAND_CLEAR_X, HAND_CLEAR_Y

__all__ = ["Placement", "DEFAULT_PLACEMENT", "perturb", "scene_layout", "random_layouts", "hand_fits",
           "PROP_RANGE", "START_RANGE", "HAND_CLEAR_X", "HAND_CLEAR_Y", "MidMove", "PropMove", "MOVE_WINDOW", "MOVE_LEAD"]

#: Default largest prop offset per axis for new scenes (m).
PROP_RANGE = 0.05
#: Default largest start offset in x and y for new scenes (m).
START_RANGE = 0.05


def hand_fits(layout: SkillLayout) -> bool:
    """Can the hand come down on each contact without landing on another prop? (Only
    picking has such a check, :meth:`PickingLayout.hand_fits`; other skills fit.)"""
    check = getattr(layout, "hand_fits", None)
    return True if check is None else bool(check())


@dataclass(frozen=True)
class Placement:
    """Where a new scene's props and start may lie around the nominal layout (see the module doc).

    Attributes:
        prop_range: largest prop offset per horizontal axis (m).
        start_range: largest start offset in x and y (m); half of it in z.
        max_tries: draws tried before a scene that keeps breaking the layout's checks is refused.
    """

    prop_range: float = PROP_RANGE
    start_range: float = START_RANGE
    max_tries: int = 50

    def __post_init__(self) -> None:
        for name in ("prop_range", "start_range"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value < 0:
                raise SimInputError(f"{name} must be a finite distance >= 0 (m), got {value!r}")
        if isinstance(self.max_tries, bool) or not isinstance(self.max_tries, int) or self.max_tries < 1:
            raise SimInputError(f"max_tries must be a whole number >= 1, got {self.max_tries!r}")

    def apply(self, layout: SkillLayout, rng: np.random.Generator) -> SkillLayout:
        """A copy of ``layout`` with its props and start moved by a draw of ``rng``."""

        def offsets(k: int) -> np.ndarray:
            return np.c_[rng.uniform(-self.prop_range, self.prop_range, (k, 2)), np.zeros(k)]

        last: Exception | None = None
        for _ in range(self.max_tries):
            start = np.asarray(layout.start, float) + rng.uniform(-1, 1, 3) * [
                self.start_range, self.start_range, self.start_range / 2]
            try:
                return layout.randomized(start, offsets)
            except InvalidLayoutError as exc:
                last = exc
        raise InvalidLayoutError(f"could not draw a valid {layout.skill} scene in {self.max_tries} tries: {last}")


#: The placement of ``mccb run``'s, ``mccb benchmark sim``'s and ``mccb sim scene``'s new scenes.
DEFAULT_PLACEMENT = Placement()


def perturb(layout: SkillLayout, rng: np.random.Generator, placement: Placement = DEFAULT_PLACEMENT) -> SkillLayout:
    """A copy of ``layout`` with its props and start moved at random (:meth:`Placement.apply`)."""
    return placement.apply(layout, rng)


def scene_layout(layout: SkillLayout, seed: int, k: int, placement: Placement = DEFAULT_PLACEMENT) -> SkillLayout:
    """Scene ``k`` of ``seed`` around ``layout``: drawn from ``numpy.random.default_rng([seed, k])``."""
    return placement.apply(layout, np.random.default_rng([seed, k]))


def random_layouts(layout: SkillLayout, k: int, seed: int = 0,
                   placement: Placement = DEFAULT_PLACEMENT) -> list[SkillLayout]:
    """K scenes around ``layout``; scene i is :func:`scene_layout` ``(layout, seed, i)``."""
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise SimInputError(f"the number of scenes must be at least 1, got {k}")
    return [scene_layout(layout, seed, i, placement) for i in range(int(k))]


#: When a mid-motion move may happen: this fraction of the motion's duration, uniformly ...
MOVE_WINDOW = (0.1, 0.5)
#: ... and at least this fraction of the motion before the plan first needs the moving prop
#: (:attr:`~sim.skills.base.SkillLayout.moving_prop_phase`): time to answer, and no move under the hand.
MOVE_LEAD = 0.2


@dataclass(frozen=True)
class PropMove:
    """A prop moved during a rollout: at ``time_s`` the scene's props become ``layout``'s (its
    :attr:`~sim.skills.base.SkillLayout.moving_prop` moved by ``offset``, skill frame)."""

    time_s: float
    layout: SkillLayout
    offset: tuple[float, float, float]

    def to_dict(self) -> dict:
        return {"time_s": round(self.time_s, 6), "prop": self.layout.moving_prop,
                "offset_m": [round(float(v), 6) for v in self.offset]}


@dataclass(frozen=True)
class MidMove:
    """The prop a plan depends on moves ``distance`` (m) in a random horizontal direction at a random
    time in ``window`` (fractions of the motion), at least ``lead`` before the plan needs it; see the
    module doc.

    Attributes:
        distance: how far it moves (m, >= 0; 0: it stays).
        window: the fractions of the motion's duration between which it moves.
        lead: how long before the plan first needs the prop (a fraction of the motion) it moves at the
            latest (:meth:`span`).
        max_tries: directions drawn before a move that keeps breaking the layout's checks (off the
            table, out of reach, the picking hand not fitting) is refused.
    """

    distance: float = 0.0
    window: tuple[float, float] = MOVE_WINDOW
    lead: float = MOVE_LEAD
    max_tries: int = 50

    def __post_init__(self) -> None:
        d = self.distance
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d < 0:
            raise SimInputError(f"the mid-motion move must be a finite distance >= 0 (m), got {d!r}")
        lo, hi = self.window
        if not 0.0 <= lo <= hi <= 1.0:
            raise SimInputError(f"the move's window must be fractions 0 <= start <= end <= 1, got {self.window}")

    def span(self, layout: SkillLayout) -> tuple[float, float]:
        """The fractions of the motion between which ``layout``'s prop may move: :attr:`window`, ending
        :attr:`lead` before the plan first needs the prop (pressing, whose first press is at 45 %: 10 to
        30 %)."""
        lo, hi = self.window
        return lo, max(lo, min(hi, type(layout).moving_prop_phase - self.lead))

    def draw(self, layout: SkillLayout, duration: float, rng: np.random.Generator) -> PropMove | None:
        """The move of a scene of ``duration`` seconds (None for distance 0). The time is drawn first,
        then directions, so the same ``rng`` gives the same time and direction at every distance that
        keeps the layout workable."""
        if self.distance == 0:
            return None
        t = float(rng.uniform(*self.span(layout))) * float(duration)
        last: Exception | None = None
        for _ in range(self.max_tries):
            angle = float(rng.uniform(0.0, 2.0 * np.pi))
            offset = (self.distance * math.cos(angle), self.distance * math.sin(angle), 0.0)
            try:
                moved = layout.moved(np.asarray(offset))
            except InvalidLayoutError as exc:
                last = exc
                continue
            if moved.within_reach_envelope():
                return PropMove(t, moved, offset)
            last = InvalidLayoutError(f"the moved {layout.moving_prop} is out of the arm's reach")
        raise InvalidLayoutError(f"could not move the {layout.moving_prop} of a {layout.skill} scene by "
                                 f"{self.distance} m in {self.max_tries} directions: {last}")
