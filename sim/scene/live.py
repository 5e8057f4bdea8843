"""Moving a compiled scene's props while it runs: a prop placed anew between two physics steps.

:func:`move_props` gives the scene the props of another layout of the same skill (one whose props
differ from the scene's only in where they stand, as a prop moved by hand during the motion): the
new props are built, their elements paired with the scene's, attribute by attribute, as
:mod:`sim.scene.cache` pairs them, and each changed position is set in the compiled model or state:

* a static body's or a body with its own joints' ``pos`` -> ``model.body_pos`` (a peg keeps how far
  it is pressed in: that is its joint's state);
* a geom's ``pos`` -> ``model.geom_pos`` (a block standing on the table);
* a free prop's frame -> the position of its free joint in ``data.qpos``, its velocity zeroed.

Other numbers that differ only by rounding (a peg base's size, computed from its pegs' moved
positions) are left alone. Only the compiled model and data change, not the scene's MJCF: the scene cache compiles the next
layout's model from its own copy, so the next rollout starts from that layout whatever moved in
this one. Anything else that differs (a size, a prop added) is not a move: :class:`SimInputError`.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from sim.exceptions import SimInputError
from sim.scene.cache import _Mismatch, _sections, _walk
from sim.scene.scene import Scene

__all__ = ["move_props", "SAME"]

#: Attributes other than positions that differ by at most this (m) are the same: a prop's size computed
#: from its moved parts' positions changes by rounding only.
SAME = 1e-9


def move_props(scene: Scene, layout: Any) -> int:
    """Move ``scene``'s props to where ``layout`` (a skill layout) has them; returns how many values changed.

    Raises:
        SimInputError: ``layout``'s props differ from the scene's in more than their positions.
    """
    new_props = list(layout.props())
    if len(new_props) != len(scene.props):
        raise SimInputError(f"cannot move {len(scene.props)} props to a layout of {len(new_props)}")
    changes: list[tuple[Any, str, Any]] = []
    free: list[tuple[Any, np.ndarray]] = []
    try:
        for old, new in zip(scene.props, new_props):
            if type(old) is not type(new) or old.name != new.name or old.free != new.free:
                raise _Mismatch(f"prop {new.name!r} against {old.name!r}")
            if new._pos is not None and not np.array_equal(np.asarray(old._pos, float), np.asarray(new._pos, float)):
                if not old.free:
                    raise _Mismatch(f"prop {new.name!r}: its attachment frame moved")
                free.append((old, np.asarray(new._pos, float)))
            for a, b in zip(_sections(old.mjcf_model), _sections(new.mjcf_model)):
                _walk(a, b, changes)
    except _Mismatch as exc:
        raise SimInputError(f"the new layout's props are not the scene's moved: {exc}") from None
    m, d, bind = scene.model, scene.data, scene.physics.bind
    planned = []
    for el, attr, value in changes:
        if attr != "pos" and np.allclose(np.asarray(getattr(el, attr), float), np.asarray(value, float),
                                         rtol=0.0, atol=SAME):
            continue  # a size computed from moved positions, equal up to rounding: not a change
        if attr != "pos" or el.tag not in ("body", "geom"):
            raise SimInputError(f"the new layout changes {el.tag} {el.full_identifier!r}'s {attr}, not a position")
        target = m.body_pos if el.tag == "body" else m.geom_pos
        planned.append((target, int(bind(el).element_id), np.asarray(value, float)))
    for target, i, value in planned:
        target[i] = value
    for prop, pos in free:
        joint = m.body_jntadr[int(bind(prop.frame).element_id)]
        qadr, dadr = int(m.jnt_qposadr[joint]), int(m.jnt_dofadr[joint])
        d.qpos[qadr:qadr + 3] = pos
        d.qvel[dadr:dadr + 6] = 0.0
    mujoco.mj_forward(m, d)
    return len(planned) + len(free)
