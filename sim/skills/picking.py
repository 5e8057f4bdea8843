"""Picking: collect two magnets from their blocks and carry them to a place point.

**Task frame**: the Panda base frame itself (the RAIL picking recordings are in the
robot's base frame): ``yaw = 0``, origin ``(0, 0, 0)``; the table top is ``z = 0``.

**Props**: two blocks standing on the table, each with a magnet disc (radius 0.02 m,
0.008 m thick) on top. The layout gives each magnet's *top centre*; that is the grasp
point, i.e. the via point the tool centre must reach. The RAIL demonstrations put the
magnets at about (0.74, -0.04, 0.16) and (0.62, 0.08, 0.08) m; layouts are accepted
anywhere on the table with magnet tops between 0.02 and 0.45 m and the two blocks at
least 0.07 m apart.

**Capture** is magnetic: a magnet is captured when a hand geom (or an already held
magnet) comes within :data:`CAPTURE_RANGE` of it (contact detected through the magnet
geom's margin, no force in that band). Capture activates a weld equality between the
tool centre's body and the magnet that draws it onto the side of the fingers (its "slot",
placed relative to the tool centre: 1.8 cm above it, beside the pads), where it rides out of
the way of the next pick; a held magnet no longer collides. The slot follows the tool centre
whatever hand the robot has (a model whose hand is part of its last link included).

**Predicate**: success when both magnets are captured and *lifted*: after its capture
the tool rose at least :data:`MIN_LIFT` above the magnet's resting top face (``lift_m``),
and the magnet is still held (weld active, within 0.01 m of its slot) at the end.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Sequence

import mujoco
import numpy as np
from dm_control import mjcf

from sim.exceptions import InvalidLayoutError
from sim.scene.frames import TaskFrame
from sim.skills.base import SkillLayout, TaskMonitor, Vec3, check_via_nodes, shifted, vec3
from sim.skills.props import Prop
from sim.control.trajectory import validate_trajectory

if TYPE_CHECKING:  # pragma: no cover
    from sim.robot.model import Robot
    from sim.scene.scene import Scene

__all__ = ["PickingLayout", "PickingMonitor", "Block", "Magnet", "HAND_CLEAR_X", "HAND_CLEAR_Y"]

MAGNET_RADIUS = 0.02
MAGNET_THICKNESS = 0.008
BLOCK_HALF = 0.03
#: Magnetic capture distance (m) between the hand and a magnet.
CAPTURE_RANGE = 0.004
#: Minimum height (m) the tool must reach, after a capture, above the magnet's resting top
#: face for the magnet to count as lifted off its block.
MIN_LIFT = 0.01
#: Slot poses of held magnets in the hand frame: (pos, quat wxyz), on either finger side.
SLOTS = (
    ((0.0105 + MAGNET_THICKNESS / 2 + 0.001, 0.0, -0.0184), (0.7071068, 0.0, 0.7071068, 0.0)),
    (((-0.0105 - MAGNET_THICKNESS / 2 - 0.001), 0.0, -0.0184), (0.7071068, 0.0, -0.7071068, 0.0)),
)
"""Each magnet's slot in the tool centre's frame: beside the fingertip pads (21 mm wide), 18.4 mm
above the tool centre, the disc standing on edge."""
MAGNET_COLORS = ((0.55, 0.25, 0.75, 1.0), (0.15, 0.35, 0.85, 1.0))
#: Smallest block centre separation in base x or in base y that the hand fits (m):
#: hand half-size (0.022 m along x, 0.10 m along y) + block half-size + 1 cm.
HAND_CLEAR_X, HAND_CLEAR_Y = 0.022 + 0.03 + 0.01, 0.10 + 0.03 + 0.01


def _rotate(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    if np.array_equal(quat, [1.0, 0.0, 0.0, 0.0]):
        return v
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, v, quat / np.linalg.norm(quat))
    return out


def _quat_mul(a: np.ndarray, b: Sequence[float]) -> list[float]:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, a / np.linalg.norm(a), np.asarray(b, float))
    return out.tolist()


@dataclass(frozen=True)
class PickingLayout(SkillLayout):
    """Picking scene: ``start``, the two magnets' top centres, and the ``place`` (goal) point."""

    skill: ClassVar[str] = "picking"
    description: ClassVar[str] = "collect two magnets from their blocks and carry them to a place point"
    frame: ClassVar[TaskFrame] = TaskFrame(0.0, (0.0, 0.0, 0.0), "Panda base frame")
    n_via: ClassVar[int] = 2
    default_camera: ClassVar[str] = "front"  # the video camera that shows this skill's contacts
    #: The magnets at nodes 31 and 64 of 100 (the paper's picking via nodes); near the
    #: RAIL recordings' 8.5 s.
    contact_phases: ClassVar[tuple[float, ...]] = (31 / 99, 64 / 99)
    demo_duration: ClassVar[float] = 8.5
    fixed_via_nodes: ClassVar[tuple[int, ...] | None] = (31, 64)
    reposable: ClassVar[bool] = True  # connect: the same welds for every layout
    moving_prop: ClassVar[str | None] = "block_1"  # the second block, with its magnet
    moving_prop_phase: ClassVar[float] = 64 / 99  # its magnet, the second via point

    start: Vec3 = (0.45, -0.20, 0.35)
    magnets: tuple[Vec3, Vec3] = ((0.70, -0.05, 0.16), (0.60, 0.08, 0.08))
    place: Vec3 = (0.60, 0.22, 0.17)
    magnet_radius: float = field(default=MAGNET_RADIUS)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", vec3(self.start, "start"))
        object.__setattr__(self, "place", vec3(self.place, "place"))
        if len(self.magnets) != 2:
            raise InvalidLayoutError(f"picking needs exactly 2 magnets, got {len(self.magnets)}")
        mags = tuple(vec3(m, f"magnets[{i}]") for i, m in enumerate(self.magnets))
        object.__setattr__(self, "magnets", mags)
        for i, (x, y, z) in enumerate(mags):
            if not 0.02 <= z <= 0.45:
                raise InvalidLayoutError(f"magnet {i} top z={z:.3f} m is outside [0.02, 0.45] m above the table")
            if not (-0.20 <= x <= 1.0 and -0.65 <= y <= 0.65):
                raise InvalidLayoutError(f"magnet {i} at ({x:.3f}, {y:.3f}) is off the table")
            if np.hypot(x, y) < 0.25:
                raise InvalidLayoutError(f"magnet {i} at ({x:.3f}, {y:.3f}) is inside the robot's base footprint")
        gap = np.hypot(mags[0][0] - mags[1][0], mags[0][1] - mags[1][1])
        if gap < 2 * BLOCK_HALF + 0.01:
            raise InvalidLayoutError(f"the magnets' blocks overlap: centres {gap:.3f} m apart, need >= 0.07 m")

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.place, float)

    def via_points(self) -> np.ndarray:
        return np.asarray(self.magnets, float)

    def keypoints(self) -> tuple[np.ndarray, list[int]]:
        """Start, then over, onto and up from each magnet, then the place point."""
        up = np.array([0.0, 0.0, 0.06])
        m0, m1 = self.via_points()
        return np.array([self.start, m0 + up, m0, m0 + up, m1 + up, m1, m1 + up, self.goal]), [2, 5]

    @classmethod
    def from_trajectory(cls, X: np.ndarray, via_nodes: Sequence[int] | None = None) -> "PickingLayout":
        """Magnets at the two via nodes, start and place at the path's ends."""
        X = validate_trajectory(X)
        nodes = check_via_nodes(via_nodes, len(X), expected=2)
        return cls(start=tuple(X[0]), magnets=(tuple(X[nodes[0]]), tuple(X[nodes[1]])), place=tuple(X[-1]))

    def props(self) -> list[Prop]:
        """Per magnet: its block, then the (free) magnet on top."""
        table = self.table_z()
        out: list[Prop] = []
        for i, (x, y, z) in enumerate(self.magnets):
            out.append(Block(f"block_{i}", top=(x, y, z - MAGNET_THICKNESS), table=table))
            out.append(Magnet(f"magnet_{i}", pos=(x, y, z - MAGNET_THICKNESS / 2), radius=self.magnet_radius,
                              rgba=MAGNET_COLORS[i]))
        return out

    def connect(self, arena: mjcf.RootElement, robot: "Robot", props: Sequence[Prop]) -> None:
        """A weld (inactive until capture) from the tool centre's body to each magnet, onto its slot."""
        site = robot.mjcf_model.find("site", robot.spec.tcp_site)
        body = site.parent
        site_pos = np.zeros(3) if site.pos is None else np.asarray(site.pos, float)
        site_quat = np.array([1.0, 0.0, 0.0, 0.0]) if site.quat is None else np.asarray(site.quat, float)
        for i, magnet in enumerate(p for p in props if isinstance(p, Magnet)):
            offset, quat = SLOTS[i]
            pos = site_pos + _rotate(site_quat, np.asarray(offset, float))
            magnet.weld = arena.equality.add(
                "weld", name=f"magnet_{i}_weld", body1=body, body2=magnet.frame, active=False,
                relpose=[*pos, *(_quat_mul(site_quat, quat) if site.quat is not None else quat)], solref=[0.02, 1.0],
            )

    def randomized(self, start: np.ndarray, offsets: Callable[[int], np.ndarray]) -> "PickingLayout":
        """Each block (with its magnet) moves on its own, the place point by half as much.

        Raises:
            InvalidLayoutError: the hand does not fit down onto one magnet beside the
                other block (:meth:`hand_fits`).
        """
        new = replace(self, start=tuple(start), magnets=shifted(self.magnets, offsets(2)),
                      place=tuple(np.asarray(self.place, float) + offsets(1)[0] / 2))
        if not new.hand_fits():
            raise InvalidLayoutError("the hand does not fit between the blocks")
        return new

    def moved(self, offset: np.ndarray) -> "PickingLayout":
        """The second block (and its magnet) moved by ``offset``: the block picked after the plan began.

        Raises:
            InvalidLayoutError: the moved block leaves the table, overlaps the first or the hand no
                longer fits between them.
        """
        new = replace(self, magnets=(self.magnets[0], tuple(np.asarray(self.magnets[1], float) + offset)))
        if not new.hand_fits():
            raise InvalidLayoutError("the hand does not fit between the blocks")
        return new

    def hand_fits(self) -> bool:
        """Can the hand come down on each magnet without landing on the other block?

        With the tool pointing down the hand is 0.2 m wide along base y and 0.044 m along
        x, so the blocks' centres must be at least :data:`HAND_CLEAR_X` apart in x or
        :data:`HAND_CLEAR_Y` in y (hand half-size + block half-size + 1 cm), as a person
        setting up the scene would leave room for the gripper.
        """
        (x0, y0, _), (x1, y1, _) = self.frame.to_base(np.asarray(self.magnets, float))
        return abs(x1 - x0) >= HAND_CLEAR_X or abs(y1 - y0) >= HAND_CLEAR_Y

    def monitor(self, scene: "Scene") -> "PickingMonitor":
        return PickingMonitor(scene, [p for p in scene.props if isinstance(p, Magnet)])


class Block(Prop):
    """A block standing on the table, its top at ``top`` (base frame)."""

    def _build(self, top: Vec3, table: float) -> None:
        x, y, z = top
        h = z - table
        self.geom = self.mjcf_model.worldbody.add(
            "geom", name="block", type="box", size=[BLOCK_HALF, BLOCK_HALF, h / 2],
            pos=[x, y, table + h / 2], rgba=[0.78, 0.78, 0.74, 1.0], contype=1, conaffinity=3,
        )


class Magnet(Prop):
    """A free magnet disc; its capture margin is the geom's ``margin``/``gap``.

    Attributes:
        geom: the disc; ``weld`` the hand weld added by :meth:`PickingLayout.connect`.
    """

    def __init__(self, name: str, pos: Vec3, radius: float, rgba: Sequence[float]):
        super().__init__(name, pos=pos, free=True, radius=radius, rgba=rgba)
        self.weld: mjcf.Element | None = None

    def _build(self, radius: float, rgba: Sequence[float]) -> None:
        self.geom = self.mjcf_model.worldbody.add(
            "geom", name="magnet", type="cylinder", size=[radius, MAGNET_THICKNESS / 2],
            mass=0.02, rgba=list(rgba), contype=1, conaffinity=3,
            margin=CAPTURE_RANGE, gap=CAPTURE_RANGE, friction=[0.9, 0.01, 0.001],
        )


class PickingMonitor(TaskMonitor):
    """Captures magnets on touch and checks they are lifted (see module doc)."""

    def __init__(self, scene: "Scene", magnets: Sequence[Magnet]):
        m, bind = scene.model, scene.physics.bind
        self.scene = scene
        self.magnet_geoms = [int(bind(g.geom).element_id) for g in magnets]
        self.magnet_bodies = [int(bind(g.frame).element_id) for g in magnets]
        self.welds = [int(bind(g.weld).element_id) for g in magnets]
        self.hand_geoms = set(int(g) for g in scene.index.hand_geoms)
        self.held: list[bool] = [False, False]
        self.capture_time: list[float | None] = [None, None]
        self.capture_z: list[float | None] = [None, None]
        self.max_z_after: list[float] = [-np.inf, -np.inf]
        self.rest = [scene.data.xpos[b].copy() for b in self.magnet_bodies]
        self.rest_top_z = [float(r[2]) + MAGNET_THICKNESS / 2 for r in self.rest]
        self._restore = [(int(m.geom_contype[g]), int(m.geom_conaffinity[g])) for g in self.magnet_geoms]
        self._masks: dict[tuple[bool, ...], tuple[np.ndarray, np.ndarray]] = {}

    def _toucher(self, other: int) -> bool:
        if other in self.hand_geoms:
            return True
        return any(h and other == g for h, g in zip(self.held, self.magnet_geoms))

    def step(self, t: float) -> None:
        m, d = self.scene.model, self.scene.data
        tcp_z = float(d.site_xpos[self.scene.index.tcp_site][2])
        if self._may_capture(d):
            self._captures(d, t, tcp_z)
        for i in range(2):
            if self.held[i]:
                self.max_z_after[i] = max(self.max_z_after[i], tcp_z)

    def _may_capture(self, d) -> bool:
        """Is there a contact within capture range between a free magnet and a toucher (the
        hand, or a held magnet)? Most ticks have none, and then :meth:`_captures` would
        change nothing: this array test skips its loop over the contacts."""
        if d.ncon == 0 or all(self.held):
            return False
        key = tuple(self.held)
        masks = self._masks.get(key)
        if masks is None:  # (free magnets, touchers) as geom lookups, per held state
            n = self.scene.model.ngeom
            free, touchers = np.zeros(n, bool), np.zeros(n, bool)
            touchers[list(self.hand_geoms)] = True
            for h, g in zip(self.held, self.magnet_geoms):
                (touchers if h else free)[g] = True
            masks = self._masks[key] = (free, touchers)
        free, touchers = masks
        c = d.contact
        g1, g2 = c.geom1, c.geom2
        pair = (free[g1] & touchers[g2]) | (free[g2] & touchers[g1])
        return bool(np.any(pair & (c.dist <= CAPTURE_RANGE)))

    def _captures(self, d, t: float, tcp_z: float) -> None:
        for k in range(d.ncon):
            c = d.contact[k]
            for i, g in enumerate(self.magnet_geoms):
                if self.held[i]:
                    continue
                if c.geom1 == g and self._toucher(c.geom2) or c.geom2 == g and self._toucher(c.geom1):
                    if c.dist <= CAPTURE_RANGE:
                        self._capture(i, t, tcp_z)

    def _capture(self, i: int, t: float, tcp_z: float) -> None:
        m, d = self.scene.model, self.scene.data
        d.eq_active[self.welds[i]] = 1
        m.geom_contype[self.magnet_geoms[i]] = 0
        m.geom_conaffinity[self.magnet_geoms[i]] = 0
        self.held[i] = True
        self.capture_time[i] = t
        self.capture_z[i] = tcp_z
        self.max_z_after[i] = tcp_z

    def _slot_error(self, i: int) -> float:
        d = self.scene.data
        tcp = self.scene.index.tcp_site
        pos, _ = SLOTS[i]
        want = d.site_xpos[tcp] + d.site_xmat[tcp].reshape(3, 3) @ np.asarray(pos)
        return float(np.linalg.norm(d.xpos[self.magnet_bodies[i]] - want))

    def result(self) -> tuple[bool, dict[str, Any]]:
        d = self.scene.data
        magnets = []
        ok = True
        for i in range(2):
            captured = self.held[i]
            lift = float(self.max_z_after[i] - self.rest_top_z[i]) if captured else 0.0
            held_end = bool(captured and d.eq_active[self.welds[i]] and self._slot_error(i) < 0.01)
            lifted = bool(captured and lift >= MIN_LIFT and held_end)
            ok &= lifted
            magnets.append({
                "name": f"magnet_{i}",
                "captured": bool(captured),
                "capture_time_s": None if self.capture_time[i] is None else round(self.capture_time[i], 4),
                "lift_m": round(lift, 5),
                "held_at_end": held_end,
                "lifted": lifted,
                "rest_position_m": [round(float(v), 5) for v in self.rest[i]],
                "final_position_m": [round(float(v), 5) for v in d.xpos[self.magnet_bodies[i]]],
            })
        return bool(ok), {"magnets": magnets, "min_lift_m": MIN_LIFT, "capture_range_m": CAPTURE_RANGE}
