"""Pushing: slide a box's lid shut.

**Task frame** (the RAIL pushing recordings are in the object's frame): rotated -90 deg
about ``z`` from the Panda base frame, ``yaw = -pi/2``, origin ``(0.60, 0.35, 0.12)`` m:
skill ``+y`` (the direction the lid closes) is base ``+x``, away from the robot, skill
``x`` is base ``-y``. The table top is ``z = -0.12`` in this frame. In the RAIL data the
tool ends at about (0.0, -0.095, -0.04).

**Props**: a box whose lid slides along skill ``+y`` on a slide joint (friction loss and
damping), open at the start. The layout gives ``push_end``, where the tool centre ends
when the lid is shut (the goal); the lid's back face then sits :data:`PUSH_OFFSET` beyond
it in ``+y``, its top :data:`LID_ABOVE` above it, and at the start the lid is open by
``lid_travel`` (default 0.06 m) towards ``-y``, so the tool must come down behind it and
push it shut. Layouts are accepted with ``push_end`` 0.04-0.35 m above the table and
0.3-0.75 m from the Panda's axis.

**Predicate**: the lid is within :data:`CLOSED_TOLERANCE` (0.01 m) of closed at the end.

**Targets**: one via point, :meth:`PushingLayout.behind`: the tool centre down at push
height, :data:`TOOL_CLEARANCE` behind the open lid, where the push starts; goal =
``push_end``. The paper's pushing protocol constrains only the start and goal; a
reproduction in a moved scene is then free to come down a few centimetres early, onto
the lid instead of behind it (2 of 100 new scenes in one measurement), which the via
point rules out. :meth:`PushingLayout.behind_node` finds the node of a recorded path.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Sequence

import numpy as np

from sim.exceptions import SimInputError, InvalidLayoutError
from sim.scene.frames import TaskFrame
from sim.skills.base import SkillLayout, TaskMonitor, Vec3, check_via_nodes, vec3
from sim.skills.props import Prop
from sim.control.trajectory import validate_trajectory

if TYPE_CHECKING:  # pragma: no cover
    from sim.scene.scene import Scene

__all__ = ["PushingLayout", "PushingMonitor", "SlidingLidBox"]

#: Lid back face beyond the tool centre when shut (m), about the fingertips' half-width.
PUSH_OFFSET = 0.012
#: Lid top above the tool centre at the end of the push (m).
LID_ABOVE = 0.015
LID_THICKNESS = 0.02
LID_HALF_WIDTH = 0.08
BOX_LENGTH = 0.16
CLOSED_TOLERANCE = 0.01
#: Dry friction (N) and viscous damping (N s/m) of the lid slide.
LID_FRICTION, LID_DAMPING = 1.0, 5.0
#: A path is down at push height within this distance (m) of its final height.
PUSH_HEIGHT_TOLERANCE = 0.005
#: Horizontal clearance (m) between the descending tool and the open lid, used to infer travel.
TOOL_CLEARANCE = 0.028


@dataclass(frozen=True)
class PushingLayout(SkillLayout):
    """Pushing scene: ``start``, ``push_end`` (the goal) and the lid's opening ``lid_travel``."""

    skill: ClassVar[str] = "pushing"
    description: ClassVar[str] = "slide a box's lid shut"
    frame: ClassVar[TaskFrame] = TaskFrame(-np.pi / 2, (0.60, 0.35, 0.12), "object frame of the box")
    n_via: ClassVar[int] = 1
    default_camera: ClassVar[str] = "top"  # the video camera that shows this skill's contacts
    #: Down behind the lid at node 64 of 100; near the RAIL recordings' 5.4 s.
    contact_phases: ClassVar[tuple[float, ...]] = (64 / 99,)
    demo_duration: ClassVar[float] = 5.4
    reposable: ClassVar[bool] = True  # no connect: its props are all there is
    moving_prop: ClassVar[str | None] = "box"  # the box, its lid with it
    moving_prop_phase: ClassVar[float] = 64 / 99  # down behind the lid

    start: Vec3 = (0.05, -0.40, 0.20)
    push_end: Vec3 = (0.0, -0.095, -0.04)
    lid_travel: float = 0.06

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", vec3(self.start, "start"))
        object.__setattr__(self, "push_end", vec3(self.push_end, "push_end"))
        if not 0.015 <= float(self.lid_travel) <= 0.12:
            raise InvalidLayoutError(f"lid travel must be within [0.015, 0.12] m, got {self.lid_travel}")
        h = self.push_end[2] - self.table_z()
        if not 0.04 <= h <= 0.35:
            raise InvalidLayoutError(f"push_end is {h:.3f} m above the table, need 0.04-0.35 m")
        r = np.hypot(*self.frame.to_base(self.push_end)[:2])
        if not 0.3 <= r <= 0.75:
            raise InvalidLayoutError(f"push_end is {r:.3f} m from the Panda's axis, need 0.3-0.75 m")

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.push_end, float)

    def via_points(self) -> np.ndarray:
        return self.behind()[None, :]

    def behind(self) -> np.ndarray:
        """Where the push starts: push height, :data:`TOOL_CLEARANCE` behind the open lid (skill frame)."""
        return np.asarray(self.push_end, float) - np.array([0.0, self.lid_travel + TOOL_CLEARANCE, 0.0])

    @staticmethod
    def behind_node(X: np.ndarray) -> int:
        """The node at which a pushing path has come down behind the lid to push height.

        After the path's last node above the lid top (:data:`LID_ABOVE` over its final
        height), the first node within :data:`PUSH_HEIGHT_TOLERANCE` of its final height.
        """
        X = validate_trajectory(X)
        end_z = X[-1, 2]
        above = np.nonzero(X[:, 2] > end_z + LID_ABOVE)[0]
        start = int(above[-1]) + 1 if len(above) else 0
        down = np.nonzero(X[start:, 2] <= end_z + PUSH_HEIGHT_TOLERANCE)[0]
        if len(above) == 0 or len(down) == 0 or start + down[0] >= len(X) - 1:
            raise InvalidLayoutError("the pushing path never comes down from above the lid before its end")
        return start + int(down[0])

    @property
    def lid_top(self) -> float:
        return self.push_end[2] + LID_ABOVE

    @property
    def lid_back_closed(self) -> float:
        """Skill ``y`` of the lid's back face when shut."""
        return self.push_end[1] + PUSH_OFFSET

    def keypoints(self) -> tuple[np.ndarray, list[int]]:
        """Start, then down behind the open lid and along ``+y`` until it is shut."""
        behind = self.behind()
        return np.array([self.start, behind + [0.0, 0.0, 0.06], behind, self.goal]), [2]

    @classmethod
    def from_trajectory(cls, X: np.ndarray, via_nodes: Sequence[int] | None = None) -> "PushingLayout":
        """Lid shut where the path ends; opened as far as the path's descent behind it allows."""
        X = validate_trajectory(X)
        check_via_nodes(via_nodes, len(X))
        end = X[-1]
        lid_top = end[2] + LID_ABOVE
        above = np.nonzero(X[:, 2] > lid_top)[0]
        low = X[above[-1] + 1:] if len(above) else X
        back = end[1] + PUSH_OFFSET
        room = back - (low[:, 1].min() + TOOL_CLEARANCE)
        travel = float(min(0.06, room))
        if travel < 0.015:
            raise InvalidLayoutError(
                f"the path comes down only {back - low[:, 1].min():.3f} m behind where it ends; "
                "there is no room to open the lid"
            )
        return cls(start=tuple(X[0]), push_end=tuple(end), lid_travel=travel)

    def props(self) -> list["SlidingLidBox"]:
        return [SlidingLidBox(self)]

    def randomized(self, start: np.ndarray, offsets: Callable[[int], np.ndarray]) -> "PushingLayout":
        """The box moves (the lid's shut position with it)."""
        return replace(self, start=tuple(start), push_end=tuple(np.asarray(self.push_end) + offsets(1)[0]))

    def moved(self, offset: np.ndarray) -> "PushingLayout":
        """The box moved by ``offset`` (its lid, open as before, with it)."""
        return replace(self, push_end=tuple(np.asarray(self.push_end, float) + offset))

    @classmethod
    def infer_via_nodes(cls, mean: np.ndarray) -> list[int]:
        """The node where the mean path has come down behind the lid (:meth:`behind_node`)."""
        try:
            return [cls.behind_node(mean)]
        except InvalidLayoutError as exc:
            raise SimInputError(f"the pushing demonstrations do not show a push: {exc}") from exc

    def monitor(self, scene: "Scene") -> "PushingMonitor":
        (box,) = scene.props
        return PushingMonitor(scene, box, self.lid_travel)


class SlidingLidBox(Prop):
    """A box with a lid on a slide joint, open by the layout's ``lid_travel``."""

    def __init__(self, layout: PushingLayout):
        super().__init__("box", layout=layout)

    def _build(self, layout: PushingLayout) -> None:
        root = self.mjcf_model
        frame = layout.frame
        table = layout.table_z()
        x = layout.push_end[0]
        back = layout.lid_back_closed
        box_top = layout.lid_top - LID_THICKNESS
        box_c = [x, back + BOX_LENGTH / 2, (box_top + table) / 2]
        box = root.worldbody.add("body", name="box", pos=frame.to_base(box_c).tolist(), quat=frame.quat.tolist())
        box.add("geom", name="box", type="box", size=[LID_HALF_WIDTH, BOX_LENGTH / 2, (box_top - table) / 2],
                rgba=[0.55, 0.42, 0.30, 1.0], contype=1, conaffinity=3)
        lid_c = [x, back - layout.lid_travel + BOX_LENGTH / 2, box_top + LID_THICKNESS / 2]
        lid = root.worldbody.add("body", name="lid", pos=frame.to_base(lid_c).tolist(), quat=frame.quat.tolist())
        self.slide = lid.add("joint", name="lid_slide", type="slide", axis=[0, 1, 0], range=[0.0, layout.lid_travel],
                             frictionloss=LID_FRICTION, damping=LID_DAMPING, armature=0.05)
        self.lid = lid.add("geom", name="lid", type="box", size=[LID_HALF_WIDTH, BOX_LENGTH / 2, LID_THICKNESS / 2],
                           mass=0.3, rgba=[0.25, 0.45, 0.65, 1.0], contype=1, conaffinity=3,
                           friction=[0.8, 0.01, 0.001])
        lid.add("geom", name="lid_handle", type="box", size=[0.02, 0.008, 0.004],
                pos=[0, -BOX_LENGTH / 2 + 0.02, LID_THICKNESS / 2 + 0.004], rgba=[0.1, 0.1, 0.1, 1.0],
                contype=0, conaffinity=0, mass=0.001)
        root.contact.add("exclude", body1=box, body2=lid)
        self.box = box


class PushingMonitor(TaskMonitor):
    """Reads how far the lid is from shut (its slide joint, through ``physics.bind``)."""

    def __init__(self, scene: "Scene", box: SlidingLidBox, travel: float):
        self.scene, self.travel = scene, travel
        self.qadr = int(scene.physics.bind(box.slide).qposadr)

    def result(self) -> tuple[bool, dict[str, Any]]:
        q = float(self.scene.data.qpos[self.qadr])
        gap = self.travel - q
        ok = gap <= CLOSED_TOLERANCE
        return ok, {"lid_gap_m": round(gap, 5), "lid_travel_m": self.travel, "closed": bool(ok),
                    "closed_tolerance_m": CLOSED_TOLERANCE}
