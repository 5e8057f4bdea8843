"""Randomised scene layouts: new scenes for a learned skill, and a demonstrator's scene resets.

:func:`perturb` moves a skill's props and start within documented ranges, in the
skill frame, uniformly and independently per axis:

=========  =====================================================  ==========================
skill      props moved (x, y)                                      also
=========  =====================================================  ==========================
picking    each block (with its magnet) on its own                 the place point, by half
pressing   the pegged base (both pegs together)                    --
pushing    the box (the lid's shut position)                       --
=========  =====================================================  ==========================

The start moves by up to ``start_range`` in x and y and half that in z. A draw
that breaks a layout's own checks (blocks overlapping, a prop out of reach) is
drawn again, up to ``max_tries`` times, and so is a picking draw that puts one
block under the Panda hand while it picks from the other: with the tool
pointing down the hand is 0.2 m wide along base y and 0.044 m along x, so the
blocks' centres must be at least :data:`HAND_CLEAR_X` apart in x or
:data:`HAND_CLEAR_Y` in y (hand half-size + block half-size + 1 cm), as a
person setting up the scene would leave room for the gripper. :func:`random_layouts` draws K scenes
from one seed, scene k from ``numpy.random.default_rng([seed, k])``, so scene k
is the same whatever K is.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from sim.exceptions import InvalidInputError, InvalidLayoutError
from sim.skills import SkillLayout

__all__ = ["perturb", "random_layouts", "hand_fits", "PROP_RANGE", "START_RANGE"]

#: Default largest prop offset per axis for new scenes (m).
PROP_RANGE = 0.05
#: Default largest start offset in x and y for new scenes (m).
START_RANGE = 0.05
#: Picking: smallest block centre separation in base x or in base y that the hand fits (m).
HAND_CLEAR_X, HAND_CLEAR_Y = 0.022 + 0.03 + 0.01, 0.10 + 0.03 + 0.01


def hand_fits(layout: SkillLayout) -> bool:
    """Picking: can the hand come down on each magnet without landing on the other block?"""
    if layout.skill != "picking":
        return True
    (x0, y0, _), (x1, y1, _) = layout.frame.to_base(np.asarray(layout.magnets, float))
    return abs(x1 - x0) >= HAND_CLEAR_X or abs(y1 - y0) >= HAND_CLEAR_Y


def _shifted(points, offsets) -> tuple:
    return tuple(tuple(np.asarray(p, float) + o) for p, o in zip(points, offsets))


def perturb(layout: SkillLayout, rng: np.random.Generator, prop_range: float = PROP_RANGE,
            start_range: float = START_RANGE, max_tries: int = 50) -> SkillLayout:
    """A copy of ``layout`` with its props and start moved at random (see the module doc)."""
    if not (np.isfinite(prop_range) and prop_range >= 0 and np.isfinite(start_range) and start_range >= 0):
        raise InvalidInputError(f"ranges must be non-negative, got prop {prop_range}, start {start_range}")
    last: Exception | None = None
    for _ in range(max_tries):
        start = np.asarray(layout.start, float) + rng.uniform(-1, 1, 3) * [start_range, start_range,
                                                                           start_range / 2]
        def xy(k: int = 1) -> np.ndarray:
            return np.c_[rng.uniform(-prop_range, prop_range, (k, 2)), np.zeros(k)]
        try:
            if layout.skill == "picking":
                new = replace(layout, start=tuple(start), magnets=_shifted(layout.magnets, xy(2)),
                              place=tuple(np.asarray(layout.place, float) + xy()[0] / 2))
                if not hand_fits(new):
                    last = InvalidLayoutError("the hand does not fit between the blocks")
                    continue
                return new
            if layout.skill == "pressing":
                return replace(layout, start=tuple(start), pegs=_shifted(layout.pegs, np.repeat(xy(), 2, 0)))
            if layout.skill == "pushing":
                return replace(layout, start=tuple(start), push_end=tuple(np.asarray(layout.push_end) + xy()[0]))
        except InvalidLayoutError as exc:
            last = exc
            continue
        raise InvalidInputError(f"no randomisation is defined for skill {layout.skill!r}")
    raise InvalidLayoutError(f"could not draw a valid {layout.skill} scene in {max_tries} tries: {last}")


def random_layouts(layout: SkillLayout, k: int, seed: int = 0, prop_range: float = PROP_RANGE,
                   start_range: float = START_RANGE) -> list[SkillLayout]:
    """K scenes around ``layout``; scene i is drawn from ``default_rng([seed, i])``."""
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise InvalidInputError(f"the number of scenes must be at least 1, got {k}")
    return [perturb(layout, np.random.default_rng([seed, i]), prop_range, start_range) for i in range(int(k))]
