"""Self-collision: robot geoms that overlap, in a given configuration or over a rollout.

In the scene the arm never collides with itself (its geoms have ``contype=2, conaffinity=1``,
:mod:`sim.robot.model`), so a pose that drives the hand through the wrist goes through unseen.
:class:`SelfCollision` looks for it on a copy of the robot alone in which every collision geom
collides with every other, except

* geoms of **parent and child** bodies (adjacent links overlap at their joint by design); a body
  with neither a joint nor a geom (the frame a mounted hand is attached in) is looked through, so
  a hand's parent is the link it is mounted on;
* geoms of two bodies of the **gripper** (the hand and what it carries: closed fingers touch);
* pairs the model itself excludes (``<contact><exclude>``).

MuJoCo's own parent filter works on rigidly joined groups (a mounted hand and the link it is on
are one), which would hide a hand mounted inside the wrist; it is switched off and the rule
above applied by explicit excludes instead. A pair counts when its geoms penetrate by more than
:data:`PENETRATION_TOLERANCE` (touching faces, as a hand on its flange, are no collision).

>>> from sim.robot.model import load_robot
>>> checker = SelfCollision.of(load_robot())
>>> depth, pair = checker.deepest(checker.home)
>>> depth <= PENETRATION_TOLERANCE, pair
(True, None)
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Sequence

import mujoco
import numpy as np

__all__ = ["SelfCollision", "PENETRATION_TOLERANCE", "SelfCollisionSummary"]

#: Deepest overlap (m) of two robot geoms that is not a collision: MuJoCo's contacts of faces that
#: touch (a hand on its flange, a mesh hull at a joint) reach a few tenths of a millimetre.
PENETRATION_TOLERANCE = 0.001


@dataclass(frozen=True)
class SelfCollisionSummary:
    """The deepest self-penetration over a rollout: depth (m), the pair of bodies, the tick's time (s)."""

    max_penetration_m: float
    pair: tuple[str, str] | None
    time_s: float | None

    def to_dict(self) -> dict:
        return {"max_penetration_m": round(self.max_penetration_m, 6), "pair": None if self.pair is None
                else list(self.pair), "time_s": None if self.time_s is None else round(self.time_s, 4)}


def _subtree(parent: np.ndarray, root: int) -> set[int]:
    out = set()
    for b in range(len(parent)):
        a = b
        while a > 0 and a != root:
            a = int(parent[a])
        if a == root and b != 0:
            out.add(b)
    return out


class SelfCollision:
    """Overlaps between a robot's own geoms (see the module doc).

    Args:
        xml, assets: the prepared robot alone (its MJCF text and asset files).
        arm_joints: the arm joints' names, whose angles :meth:`deepest` takes.
        gripper_body: the hand's body name (its subtree is the gripper).
        home: the arm's home pose (7,).
    """

    def __init__(self, xml: str, assets: dict, arm_joints: Sequence[str], gripper_body: str,
                 home: Sequence[float]):
        spec = mujoco.MjSpec.from_string(xml, assets=assets)
        for i, body in enumerate(spec.bodies):
            if not body.name:
                body.name = f"mccb_unnamed_body{i}"
        model = spec.compile()
        parent = model.body_parentid.copy()
        hollow = (model.body_jntnum == 0) & (model.body_geomnum == 0)

        def holder(b: int) -> int:  # the nearest ancestor that is a body in its own right
            p = int(parent[b])
            while p > 0 and hollow[p]:
                p = int(parent[p])
            return p

        pairs = {tuple(sorted((b, holder(b)))) for b in range(1, model.nbody) if not hollow[b] and holder(b) > 0}
        gripper = _subtree(parent, model.body(gripper_body).id)
        pairs |= {tuple(sorted(p)) for p in itertools.combinations(sorted(gripper), 2)}
        for b1, b2 in sorted(pairs):
            spec.add_exclude(bodyname1=model.body(b1).name, bodyname2=model.body(b2).name)
        self.model = spec.compile()
        m = self.model
        colliding = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        m.geom_contype[colliding] = 1
        m.geom_conaffinity[colliding] = 1
        for name in ("body_contype", "body_conaffinity"):  # the broad phase's per-body masks, compiled from them
            if hasattr(m, name):
                mask = getattr(m, name)
                mask[np.unique(m.geom_bodyid[colliding])] = 1
        m.geom_margin[:] = 0.0
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
        self.data = mujoco.MjData(m)
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in arm_joints])
        self.home = np.asarray(home, float)

    @classmethod
    def of(cls, robot: Any) -> "SelfCollision":
        """The checker of a loaded :class:`sim.robot.model.Robot` (built from its MJCF before it is attached)."""
        return cls(robot.alone_xml, robot.alone_assets, robot.spec.arm_joints, robot.spec.gripper_body,
                   robot.spec.home)

    def deepest(self, q: Sequence[float]) -> tuple[float, tuple[str, str] | None]:
        """The deepest overlap (m, 0 for none) of two robot geoms with the arm at ``q`` and the
        bodies it is between (``None`` when no overlap passes :data:`PENETRATION_TOLERANCE`)."""
        m, d = self.model, self.data
        d.qpos[:] = m.qpos0
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        if d.ncon == 0:
            return 0.0, None
        depth = -d.contact.dist[: d.ncon]
        k = int(np.argmax(depth))
        worst = float(max(0.0, depth[k]))
        if worst <= PENETRATION_TOLERANCE:
            return worst, None
        g1, g2 = int(d.contact.geom1[k]), int(d.contact.geom2[k])
        return worst, (m.body(int(m.geom_bodyid[g1])).name, m.body(int(m.geom_bodyid[g2])).name)

    def over(self, times: np.ndarray, q: np.ndarray, every: int = 1) -> SelfCollisionSummary:
        """The deepest overlap over a rollout's arm angles ``q`` (n, 7) at ``times`` (n,), every ``every``-th tick."""
        best, pair, when = 0.0, None, None
        for k in range(0, len(q), every):
            if not np.all(np.isfinite(q[k])):
                continue
            depth, names = self.deepest(q[k])
            if depth > best:
                best, when = depth, float(times[k])
                pair = names
        return SelfCollisionSummary(best, pair, when if pair is not None else None)
