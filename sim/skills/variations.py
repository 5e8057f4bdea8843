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
           "PROP_RANGE", "START_RANGE", "HAND_CLEAR_X", "HAND_CLEAR_Y"]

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
