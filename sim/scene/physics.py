"""Physics variations of a compiled scene: contact friction, prop masses, the arm's servo gains.

A variation is an object handed to the code that builds the physics, in the style of dm_control's
``composer.variation.PhysicsVariator``: it remembers the values it finds in the compiled model and
sets each one to that value times its scale, and it puts the values back when the rollout is done
(:meth:`PhysicsScales.applied`), so a cached scene (:mod:`sim.scene.cache`) is nominal again for
the next rollout whatever happened in this one.

===============  ==================================================================  =========
scale            what it multiplies                                                  nominal
===============  ==================================================================  =========
``friction``     every geom's sliding friction (MuJoCo takes a contact's friction      1
                 as the larger of its two geoms', so every contact's scales too),
                 and the dry friction of the props' joints (``frictionloss``: the
                 lid's and the pegs' slides, what the tool works against; the
                 contact friction alone changes none of the skills here: magnets
                 are welded, lid and pegs move on slides)
``mass``         the mass and rotational inertia of every body of the scene's props   1
                 (bodies named ``<prop>/...``; a static prop's mass changes nothing),
                 and the constants MuJoCo derives from them (``mj_setConst``)
``servo_gain``   the arm's position servos: stiffness ``kp`` and damping ``kv``        1
                 together (``gainprm[0]``, ``biasprm[1:3]``), so the tracker's
                 feed-forward ``kv / kp`` is unchanged and only the servo's strength
===============  ==================================================================  =========

>>> from sim.scene.scene import Scene
>>> scene = Scene()
>>> kp = float(scene.model.actuator_gainprm[scene.index.actuator_ids[0], 0])
>>> with PhysicsScales(servo_gain=0.5).applied(scene):
...     float(scene.model.actuator_gainprm[scene.index.actuator_ids[0], 0]) == kp / 2
True
>>> float(scene.model.actuator_gainprm[scene.index.actuator_ids[0], 0]) == kp
True
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import Iterator

import mujoco
import numpy as np

from sim.exceptions import SimInputError
from sim.scene.scene import Scene

__all__ = ["PhysicsScales", "NOMINAL_PHYSICS"]


@dataclass(frozen=True)
class PhysicsScales:
    """Scales on the scene's contact friction, prop masses and servo gains (see the module doc)."""

    friction: float = 1.0
    mass: float = 1.0
    servo_gain: float = 1.0

    def __post_init__(self) -> None:
        for name in ("friction", "mass", "servo_gain"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise SimInputError(f"the {name} scale must be a finite number > 0, got {value!r}")

    @property
    def nominal(self) -> bool:
        return self.friction == 1.0 and self.mass == 1.0 and self.servo_gain == 1.0

    @contextlib.contextmanager
    def applied(self, scene: Scene) -> Iterator[Scene]:
        """``scene`` with the scales applied, restored to the values found when the block ends."""
        if self.nominal:
            yield scene
            return
        m = scene.model
        acts = np.asarray(scene.index.actuator_ids, int)
        bodies = _prop_bodies(scene)
        dofs = np.flatnonzero(np.isin(m.dof_bodyid, bodies))
        saved = [(m.geom_friction, m.geom_friction.copy()), (m.dof_frictionloss, m.dof_frictionloss.copy()),
                 (m.body_mass, m.body_mass.copy()),
                 (m.body_inertia, m.body_inertia.copy()), (m.actuator_gainprm, m.actuator_gainprm.copy()),
                 (m.actuator_biasprm, m.actuator_biasprm.copy())]
        try:
            m.geom_friction[:, 0] *= self.friction
            m.dof_frictionloss[dofs] *= self.friction
            m.actuator_gainprm[acts, 0] *= self.servo_gain
            m.actuator_biasprm[acts, 1:3] *= self.servo_gain
            if self.mass != 1.0:
                m.body_mass[bodies] *= self.mass
                m.body_inertia[bodies] *= self.mass
                _set_constants(scene)  # the masses' derived constants (invweight0, M0, ...) with them
            yield scene
        finally:
            for array, values in saved:
                np.copyto(array, values)
            if self.mass != 1.0:
                _set_constants(scene)


def _set_constants(scene: Scene) -> None:
    """Recompute the model's constants that MuJoCo derives from the masses at compile time
    (``mj_setConst``: ``body_invweight0``, ``dof_M0``, ``body_subtreemass``, ...; a weld's constraint
    scaling reads them: with them stale, a picked magnet of twice the mass made the rollout diverge),
    keeping the state (``mj_setConst`` computes in the data)."""
    m, d = scene.model, scene.data
    state = mujoco.MjData(m)
    mujoco.mj_copyData(state, m, d)
    mujoco.mj_setConst(m, d)
    mujoco.mj_copyData(d, m, state)


def _prop_bodies(scene: Scene) -> np.ndarray:
    """The bodies of the scene's props: named ``<prop name>/...`` by their attachment."""
    m = scene.model
    prefixes = tuple(f"{p.name}/" for p in scene.props)
    return np.array([b for b in range(m.nbody) if prefixes and m.body(b).name.startswith(prefixes)], dtype=int)


#: No change.
NOMINAL_PHYSICS = PhysicsScales()
