"""Pressing: push two pegs down into their holes, one after the other.

**Task frame** (the RAIL pressing recordings are in the object's frame): origin at the
middle of the pegged base's front region, 0.10 m above the table, rotated +90 deg about
``z`` from the Panda base frame: ``yaw = pi/2``, origin ``(0.35, 0.10, 0.10)`` m, i.e.
skill ``x`` points along base ``y`` and skill ``-y`` along base ``x`` (away from the
robot). In this frame the table top is ``z = -0.10``; the RAIL pegs are at about
(-0.03, -0.06, 0.00) and (0.02, -0.03, -0.01).

**Props**: a base block with two holes, a peg standing in each on a vertical slide joint
with friction loss and damping, so a peg stays where the tool leaves it. The layout
gives each peg's top centre *when pressed fully in* (where the tool bottoms out); at the
start each peg stands ``travel`` (default 0.03 m) higher. The base's top is 0.005 m below
the lower pressed peg top. Layouts are accepted with pegs at least 0.035 m apart,
pressed tops 0.05-0.40 m above the table, within 0.75 m of the Panda's axis.

**Predicate**: each peg pushed in by at least :data:`MIN_PRESSED_FRACTION` (90%) of its
travel at the end of the rollout.

**Targets**: via point = the first peg's pressed top, goal = the second peg's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Sequence

import numpy as np
from dm_control import mjcf

from sim.exceptions import SimInputError, InvalidLayoutError
from sim.scene.frames import TaskFrame
from sim.skills.base import SkillLayout, TaskMonitor, Vec3, check_via_nodes, shifted, vec3
from sim.skills.props import Prop
from sim.control.trajectory import validate_trajectory

if TYPE_CHECKING:  # pragma: no cover
    from sim.scene.scene import Scene

__all__ = ["PressingLayout", "PressingMonitor", "PegBoard"]

PEG_RADIUS = 0.012
#: Peg length below the base top when pressed fully in (m).
PEG_EMBED = 0.035
#: Pressed pegs stand this far above the base top at the lower peg (m).
BASE_CLEARANCE = 0.005
MIN_PRESSED_FRACTION = 0.9
#: Dry friction (N) and viscous damping (N s/m) of the peg slides.
PEG_FRICTION, PEG_DAMPING = 3.0, 10.0
#: Rise (m) above the final node that separates the two presses in a trajectory.
PRESS_SEPARATION = 0.04


@dataclass(frozen=True)
class PressingLayout(SkillLayout):
    """Pressing scene: ``start`` and the two pegs' pressed-in top centres (skill frame, m)."""

    skill: ClassVar[str] = "pressing"
    description: ClassVar[str] = "push two pegs down into their holes, one after the other"
    frame: ClassVar[TaskFrame] = TaskFrame(np.pi / 2, (0.35, 0.10, 0.10), "object frame of the pegged base")
    n_via: ClassVar[int] = 1
    default_camera: ClassVar[str] = "side"  # the video camera that shows this skill's contacts
    #: The first press at node 45 of 100; near the RAIL recordings' 7.7 s.
    contact_phases: ClassVar[tuple[float, ...]] = (45 / 99,)
    demo_duration: ClassVar[float] = 7.7
    reposable: ClassVar[bool] = True  # no connect: its props are all there is
    moving_prop: ClassVar[str | None] = "pegboard"  # the pegged base, both pegs with it
    moving_prop_phase: ClassVar[float] = 45 / 99  # the first press

    start: Vec3 = (0.0, -0.25, 0.30)
    pegs: tuple[Vec3, Vec3] = ((-0.03, -0.06, 0.0), (0.025, -0.03, -0.01))
    travel: float = 0.03

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", vec3(self.start, "start"))
        if len(self.pegs) != 2:
            raise InvalidLayoutError(f"pressing needs exactly 2 pegs, got {len(self.pegs)}")
        pegs = tuple(vec3(p, f"pegs[{i}]") for i, p in enumerate(self.pegs))
        object.__setattr__(self, "pegs", pegs)
        if not 0.005 <= float(self.travel) <= 0.06:
            raise InvalidLayoutError(f"peg travel must be within [0.005, 0.06] m, got {self.travel}")
        table = self.table_z()
        for i, p in enumerate(pegs):
            h = p[2] - table
            if not 0.05 <= h <= 0.40:
                raise InvalidLayoutError(f"peg {i} pressed top is {h:.3f} m above the table, need 0.05-0.40 m")
            r = np.hypot(*self.frame.to_base(p)[:2])
            if not 0.25 <= r <= 0.75:
                raise InvalidLayoutError(f"peg {i} is {r:.3f} m from the Panda's axis, need 0.25-0.75 m")
        gap = np.hypot(pegs[0][0] - pegs[1][0], pegs[0][1] - pegs[1][1])
        if gap < 0.035:
            raise InvalidLayoutError(f"the pegs are {gap:.3f} m apart, need >= 0.035 m")

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.pegs[1], float)

    def via_points(self) -> np.ndarray:
        return np.asarray(self.pegs[:1], float)

    @property
    def base_top(self) -> float:
        """Height of the base's top face in the skill frame (m)."""
        return min(p[2] for p in self.pegs) - BASE_CLEARANCE

    def keypoints(self) -> tuple[np.ndarray, list[int]]:
        """Start, then over and down onto each peg's pressed-in height, rising in between."""
        p0, p1 = np.asarray(self.pegs, float)
        up = np.array([0.0, 0.0, self.travel + 0.05])
        return np.array([self.start, p0 + up, p0, p0 + up, p1 + up, p1]), [2]

    @classmethod
    def from_trajectory(cls, X: np.ndarray, via_nodes: Sequence[int] | None = None) -> "PressingLayout":
        """Pegs where the path bottoms out: the last node, and the first press before it.

        The first press is the via node if one is given, else the lowest node before the
        path last rose :data:`PRESS_SEPARATION` above its final node.
        """
        X = validate_trajectory(X)
        nodes = check_via_nodes(via_nodes, len(X))
        if len(nodes) > 1:
            raise InvalidLayoutError(f"pressing takes at most 1 via node (the first peg), got {nodes}")
        if nodes:
            first = nodes[0]
        else:
            high = np.nonzero(X[:, 2] >= X[-1, 2] + PRESS_SEPARATION)[0]
            if len(high) == 0 or high[-1] < 1:
                raise InvalidLayoutError(
                    "cannot find two presses in the trajectory: it never rises "
                    f"{PRESS_SEPARATION} m above its final node between them"
                )
            first = int(np.argmin(X[: high[-1], 2]))
        return cls(start=tuple(X[0]), pegs=(tuple(X[first]), tuple(X[-1])))

    def props(self) -> list["PegBoard"]:
        return [PegBoard(self)]

    def randomized(self, start: np.ndarray, offsets: Callable[[int], np.ndarray]) -> "PressingLayout":
        """The pegged base moves as a whole (both pegs by one offset)."""
        return replace(self, start=tuple(start), pegs=shifted(self.pegs, np.repeat(offsets(1), 2, 0)))

    def moved(self, offset: np.ndarray) -> "PressingLayout":
        """The pegged base moved by ``offset`` (both pegs with it)."""
        return replace(self, pegs=shifted(self.pegs, np.repeat(np.asarray(offset, float)[None], 2, 0)))

    @classmethod
    def infer_via_nodes(cls, mean: np.ndarray) -> list[int]:
        """The node where the first press bottoms out: the lowest node before the mean
        path last rose :data:`PRESS_SEPARATION` above its end."""
        high = np.nonzero(mean[:, 2] >= mean[-1, 2] + PRESS_SEPARATION)[0]
        if len(high) == 0 or high[-1] < 1:
            raise SimInputError(
                "the pressing demonstrations do not show two presses: their mean path never rises "
                f"{PRESS_SEPARATION} m above its end between them"
            )
        return [int(np.argmin(mean[: high[-1], 2]))]

    def monitor(self, scene: "Scene") -> "PressingMonitor":
        (board,) = scene.props
        return PressingMonitor(scene, board, self.travel)


class PegBoard(Prop):
    """The pegged base with its two holes, and a peg on a slide joint in each."""

    def __init__(self, layout: PressingLayout):
        super().__init__("pegboard", layout=layout)

    def _build(self, layout: PressingLayout) -> None:
        root = self.mjcf_model
        table = layout.table_z()
        top = layout.base_top
        pegs = np.asarray(layout.pegs)
        centre = pegs[:, :2].mean(axis=0)
        half = np.abs(pegs[:, :2] - centre).max(axis=0) + 0.05
        frame = layout.frame
        base_pos = frame.to_base([centre[0], centre[1], (top + table) / 2])
        base = root.worldbody.add("body", name="press_base", pos=base_pos.tolist(), quat=frame.quat.tolist())
        base.add("geom", name="press_base", type="box", size=[half[0], half[1], (top - table) / 2],
                 rgba=[0.35, 0.38, 0.42, 1.0], contype=1, conaffinity=3)
        self.pegs: list[mjcf.Element] = []
        self.slides: list[mjcf.Element] = []
        for i, (x, y, z) in enumerate(layout.pegs):
            hole = frame.to_base([x, y, top + 0.0005]) - base_pos
            hole_local = frame.rotation.T @ hole
            base.add("geom", name=f"hole_{i}", type="cylinder", size=[PEG_RADIUS + 0.004, 0.0006],
                     pos=hole_local.tolist(), rgba=[0.05, 0.05, 0.05, 1.0], contype=0, conaffinity=0)
            length = (z - top) + PEG_EMBED
            start_top = z + layout.travel
            peg = root.worldbody.add("body", name=f"peg_{i}", pos=frame.to_base([x, y, start_top - length / 2]).tolist(),
                                     quat=frame.quat.tolist(), gravcomp=1.0)
            # gravcomp: the pegs sit in a friction fit; MuJoCo's soft dry friction would
            # otherwise let them creep down under their own weight.
            slide = peg.add("joint", name=f"peg_{i}_slide", type="slide", axis=[0, 0, 1], range=[-layout.travel, 0.0],
                            frictionloss=PEG_FRICTION, damping=PEG_DAMPING, armature=0.01)
            peg.add("geom", name=f"peg_{i}", type="cylinder", size=[PEG_RADIUS, length / 2], mass=0.03,
                    rgba=[0.95, 0.55, 0.1, 1.0], contype=1, conaffinity=3, friction=[0.8, 0.01, 0.001])
            root.contact.add("exclude", body1=base, body2=peg)
            self.pegs.append(peg)
            self.slides.append(slide)
        root.contact.add("exclude", body1=self.pegs[0], body2=self.pegs[1])
        self.base = base


class PressingMonitor(TaskMonitor):
    """Reads how far each peg has been pushed in (its slide joint, through ``physics.bind``)."""

    def __init__(self, scene: "Scene", board: PegBoard, travel: float):
        self.scene, self.travel = scene, travel
        self.qadr = [int(scene.physics.bind(j).qposadr) for j in board.slides]

    def result(self) -> tuple[bool, dict[str, Any]]:
        d = self.scene.data
        pegs = []
        for i, a in enumerate(self.qadr):
            depth = float(-d.qpos[a])
            frac = depth / self.travel
            pegs.append({"name": f"peg_{i}", "pushed_in_m": round(depth, 5), "pressed_fraction": round(frac, 4),
                         "pressed": bool(frac >= MIN_PRESSED_FRACTION)})
        ok = all(p["pressed"] for p in pegs)
        return ok, {"pegs": pegs, "travel_m": self.travel, "min_pressed_fraction": MIN_PRESSED_FRACTION}
