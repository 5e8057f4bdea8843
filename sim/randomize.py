"""Randomised scene layouts: new scenes for a learned skill, and a demonstrator's scene resets.

:func:`perturb` moves a layout's start by up to ``start_range`` in x and y and half
that in z, and hands the skill a draw of prop offsets, uniform in x and y up to
``prop_range`` (skill frame), to move its props with
(:meth:`~sim.skills.base.SkillLayout.randomized`: which props move together is the
skill's knowledge; e.g. picking moves each block on its own and the place point by
half, pressing the pegged base as a whole, pushing the box). A draw that breaks a
layout's own checks (blocks overlapping, a prop out of reach, the Panda hand not
fitting between picking's blocks) is drawn again, up to ``max_tries`` times.
:func:`random_layouts` draws K scenes from one seed, scene k from
``numpy.random.default_rng([seed, k])``, so scene k is the same whatever K is.
"""

from __future__ import annotations

import numpy as np

from sim.exceptions import InvalidInputError, InvalidLayoutError
from sim.skills import SkillLayout
from sim.skills.picking import HAND_CLEAR_X, HAND_CLEAR_Y

__all__ = ["perturb", "random_layouts", "hand_fits", "PROP_RANGE", "START_RANGE", "HAND_CLEAR_X", "HAND_CLEAR_Y"]

#: Default largest prop offset per axis for new scenes (m).
PROP_RANGE = 0.05
#: Default largest start offset in x and y for new scenes (m).
START_RANGE = 0.05


def hand_fits(layout: SkillLayout) -> bool:
    """Can the hand come down on each contact without landing on another prop? (Only
    picking has such a check, :meth:`PickingLayout.hand_fits`; other skills fit.)"""
    check = getattr(layout, "hand_fits", None)
    return True if check is None else bool(check())


def perturb(layout: SkillLayout, rng: np.random.Generator, prop_range: float = PROP_RANGE,
            start_range: float = START_RANGE, max_tries: int = 50) -> SkillLayout:
    """A copy of ``layout`` with its props and start moved at random (see the module doc)."""
    if not (np.isfinite(prop_range) and prop_range >= 0 and np.isfinite(start_range) and start_range >= 0):
        raise InvalidInputError(f"ranges must be non-negative, got prop {prop_range}, start {start_range}")

    def offsets(k: int) -> np.ndarray:
        return np.c_[rng.uniform(-prop_range, prop_range, (k, 2)), np.zeros(k)]

    last: Exception | None = None
    for _ in range(max_tries):
        start = np.asarray(layout.start, float) + rng.uniform(-1, 1, 3) * [start_range, start_range,
                                                                           start_range / 2]
        try:
            return layout.randomized(start, offsets)
        except InvalidLayoutError as exc:
            last = exc
    raise InvalidLayoutError(f"could not draw a valid {layout.skill} scene in {max_tries} tries: {last}")


def random_layouts(layout: SkillLayout, k: int, seed: int = 0, prop_range: float = PROP_RANGE,
                   start_range: float = START_RANGE) -> list[SkillLayout]:
    """K scenes around ``layout``; scene i is drawn from ``default_rng([seed, i])``."""
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise InvalidInputError(f"the number of scenes must be at least 1, got {k}")
    return [perturb(layout, np.random.default_rng([seed, i]), prop_range, start_range) for i in range(int(k))]
