"""What every skill provides: a task frame, a scene layout, props, a demonstrator and a monitor.

A skill is one class, a :class:`SkillLayout` subclass in ``sim/skills/NAME.py``,
registered once with :func:`sim.skills.registry.register`. Generic code (new scenes in
:mod:`sim.skills.variations`, the demonstrator, loading demonstrations, tracking) asks the class
and never switches on the skill's name. What a skill class says:

==========================  =================================================================
class member                what it tells
==========================  =================================================================
``skill``, ``description``  its registry name and a one-line description (CLI help)
``frame``                   the task frame in the Panda base frame (:mod:`sim.scene.frames`)
``n_via``                   how many via points a reproduction must hit
fields, ``goal``,           the scene: start and props in the skill frame, and the targets
``via_points``
``within_reach_envelope``   a quick reach check (exact: ``Tracker.reach_errors``)
``randomized``              how its props move in a new scene (:func:`sim.skills.variations.perturb`)
``moving_prop``, ``moved``  the prop a mid-motion move moves (:class:`sim.skills.variations.MidMove`)
``props``                   its props, each a :class:`sim.skills.props.Prop` owning its MJCF
``connect``                 what joins props to the robot (welds, contact exclusions)
``monitor``                 the task predicate, watching the rollout
``keypoints``,              the demonstrator's corner points, the phases at which it reaches
``contact_phases``,         each contact and a demonstration's length
``demo_duration``
``infer_via_nodes``         the via nodes of demonstrations from their mean path
``from_trajectory``         lay the props out so that a given path does the task
==========================  =================================================================

A **layout** (a frozen dataclass, one per skill) holds the prop positions and the start
pose *in the skill's own frame*; it can be written by hand (e.g. by a demonstrator that
randomises scenes) or inferred from a trajectory with :meth:`SkillLayout.from_trajectory`
(what ``mccb sim track`` does). A layout tells a caller what a reproduction must do in
its scene: :attr:`SkillLayout.start`, :attr:`SkillLayout.goal` and
:meth:`SkillLayout.via_points`, all in the skill frame (use :attr:`SkillLayout.frame`
to map them to the Panda base frame).

A **monitor** (built by :meth:`SkillLayout.monitor` for a compiled scene) is called once
per control step while the arm moves (e.g. to capture magnets) and finally reports the
task predicate and its figures.
"""

from __future__ import annotations

import abc
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Sequence

import numpy as np
from dm_control import mjcf

from sim.exceptions import SimInputError, InvalidLayoutError, InvalidViaNodesError
from sim.scene.frames import TaskFrame

if TYPE_CHECKING:  # pragma: no cover
    from sim.robot.model import Robot
    from sim.scene.scene import Scene
    from sim.skills.props import Prop

Vec3 = tuple[float, float, float]

__all__ = ["SkillLayout", "TaskMonitor", "check_via_nodes", "vec3", "shifted", "polyline_path", "Vec3", "N_NODES"]

#: Nodes of a preprocessed demonstration (the paper's 100); via nodes index them.
N_NODES = 100


def vec3(value: Any, name: str) -> Vec3:
    """Return ``value`` as a finite 3-tuple of floats or raise :class:`InvalidLayoutError`."""
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InvalidLayoutError(f"{name} must be 3 finite numbers (x, y, z), got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def shifted(points: Sequence[Sequence[float]], offsets: np.ndarray) -> tuple[Vec3, ...]:
    """``points`` each moved by its row of ``offsets``, as a tuple of 3-tuples."""
    return tuple(tuple(np.asarray(p, float) + o) for p, o in zip(points, offsets))


def check_via_nodes(via_nodes: Sequence[int] | None, n_nodes: int, expected: int | None = None) -> list[int]:
    """Validate via node indices against a trajectory of ``n_nodes`` nodes.

    Raises:
        InvalidViaNodesError: a node is not an integer in ``[1, n_nodes - 2]`` (start and
            goal are not via points), nodes repeat or are not increasing, or the count is
            not ``expected``.
    """
    nodes = [] if via_nodes is None else list(via_nodes)
    out = []
    for n in nodes:
        if isinstance(n, bool) or not float(n).is_integer():
            raise InvalidViaNodesError(f"via node {n!r} is not an integer")
        n = int(n)
        if not 0 < n < n_nodes - 1:
            raise InvalidViaNodesError(
                f"via node {n} is out of range: a trajectory of {n_nodes} nodes has via nodes 1..{n_nodes - 2}"
            )
        out.append(n)
    if any(b <= a for a, b in zip(out, out[1:])):
        raise InvalidViaNodesError(f"via nodes must be strictly increasing, got {out}")
    if expected is not None and len(out) != expected:
        raise InvalidViaNodesError(f"this skill needs exactly {expected} via node(s), got {len(out)}: {out}")
    return out


class TaskMonitor(abc.ABC):
    """Watches a rollout of one scene; ``step`` is called after every control step."""

    def step(self, t: float) -> None:  # noqa: B027 - optional hook
        """Update the monitor at simulation time ``t`` (s)."""

    @abc.abstractmethod
    def result(self) -> tuple[bool, dict[str, Any]]:
        """Return ``(success, figures)``: the task predicate and its JSON-ready figures."""


@dataclass(frozen=True)
class SkillLayout(abc.ABC):
    """Base of the per-skill layouts (see module doc). Coordinates in the skill frame (m)."""

    #: Skill name, e.g. ``"picking"``: the registry key and the CLI's choice.
    skill: ClassVar[str]
    #: One line for the CLI's help, e.g. ``"collect two magnets and carry them to a place"``.
    description: ClassVar[str] = ""
    #: The skill frame in the Panda base frame.
    frame: ClassVar[TaskFrame]
    #: Number of via points a reproduction must hit in this skill's scenes.
    n_via: ClassVar[int]
    #: Camera (of :data:`sim.scene.arena.CAMERAS`) a video uses when the user names none.
    default_camera: ClassVar[str] = "front"
    #: Demonstrator: phase (fraction of the motion, in [0, 1]) at which each contact
    #: keypoint (:meth:`keypoints`' via keys) is reached.
    contact_phases: ClassVar[tuple[float, ...]] = ()
    #: Demonstrator: nominal length of one demonstration (s).
    demo_duration: ClassVar[float] = 6.0
    #: Via nodes (of :data:`N_NODES`) used for demonstrations that do not name theirs,
    #: or ``None`` when :meth:`infer_via_nodes` finds them in the mean path.
    fixed_via_nodes: ClassVar[tuple[int, ...] | None] = None
    #: A worker may re-pose a compiled scene of this skill for a new layout instead of
    #: building it (:mod:`sim.scene.cache`): set it only when :meth:`connect` adds the same
    #: elements, with the same values, for every layout (what the re-posing cannot see).
    #: Props that differ in more than numbers are built anew either way.
    reposable: ClassVar[bool] = False
    #: The prop a mid-motion move moves (:meth:`moved`, :class:`sim.skills.variations.MidMove`): the one
    #: the plan depends on; ``None`` for a skill that names none.
    moving_prop: ClassVar[str | None] = None
    #: The phase (fraction of the motion) at which the plan first needs :attr:`moving_prop` (its first
    #: via point or contact): a mid-motion move happens far enough before it to be answered.
    moving_prop_phase: ClassVar[float] = 1.0

    start: Vec3

    @property
    @abc.abstractmethod
    def goal(self) -> np.ndarray:
        """Where a reproduction must end, skill frame, shape (3,)."""

    @abc.abstractmethod
    def via_points(self) -> np.ndarray:
        """The points a reproduction must pass through, in order, skill frame, shape (n_via, 3)."""

    @classmethod
    @abc.abstractmethod
    def from_trajectory(cls, X: np.ndarray, via_nodes: Sequence[int] | None = None) -> "SkillLayout":
        """Lay the props out so that the trajectory ``X`` (T, 3), skill frame, does the task."""

    @abc.abstractmethod
    def props(self) -> "Sequence[Prop]":
        """This scene's props, built fresh: each owns its MJCF; the scene attaches them."""

    def connect(self, arena: mjcf.RootElement, robot: "Robot", props: "Sequence[Prop]") -> None:  # noqa: B027
        """Add what joins the attached ``props`` to the robot or to each other (welds,
        contact exclusions) to the scene's MJCF ``arena``. Nothing by default."""

    def add_props(self, arena: mjcf.RootElement, robot: "Robot") -> list["Prop"]:
        """Attach this layout's props to a scene's MJCF and connect them; return the props."""
        props = list(self.props())
        for prop in props:
            prop.attach_to(arena)
        self.connect(arena, robot, props)
        return props

    @abc.abstractmethod
    def monitor(self, scene: "Scene") -> TaskMonitor:
        """Build the task monitor for a compiled scene that holds these props
        (``scene.props``, looked up with ``scene.physics.bind``)."""

    @abc.abstractmethod
    def randomized(self, start: np.ndarray, offsets: "Callable[[int], np.ndarray]") -> "SkillLayout":
        """A copy with ``start`` and the props moved: ``offsets(k)`` draws ``k`` random
        offsets ``(k, 3)`` (uniform in x and y, zero z). Raise :class:`InvalidLayoutError`
        for a draw that does not make a workable scene (it is drawn again)."""

    def moved(self, offset: np.ndarray) -> "SkillLayout":
        """A copy with :attr:`moving_prop` moved by ``offset`` (3,), skill frame: the scene after a
        mid-motion move. Raise :class:`InvalidLayoutError` for a move that does not make a workable
        scene (another direction is drawn).

        Raises:
            SimInputError: the skill names no prop to move.
        """
        raise SimInputError(f"{self.skill} does not say which prop a mid-motion move moves: give its layout "
                            "class a moving_prop and a moved(offset) method")

    @abc.abstractmethod
    def keypoints(self) -> tuple[np.ndarray, list[int]]:
        """Corner points (K, 3) of a simple path that does the task, and which are via points."""

    @classmethod
    def demo_via_nodes(cls, n_nodes: int = N_NODES) -> list[int]:
        """The via nodes the demonstrator's contacts land on (:attr:`contact_phases`)."""
        return [round(p * (n_nodes - 1)) for p in cls.contact_phases]

    @classmethod
    def infer_via_nodes(cls, mean: np.ndarray) -> list[int]:
        """Via nodes of demonstrations without a ``via_nodes`` entry, from their mean path
        ``(N_NODES, 3)``: :attr:`fixed_via_nodes` if the skill has them, none for a skill
        without via points; other skills override this.

        Raises:
            SimInputError: the skill cannot find its via nodes in a path.
        """
        if cls.fixed_via_nodes is not None:
            return list(cls.fixed_via_nodes)
        if cls.n_via == 0:
            return []
        raise SimInputError(
            f"{cls.skill} cannot find its {cls.n_via} via node(s) in demonstrations; "
            "give them in the file's via_nodes entry"
        )

    def scripted_path(self, n_nodes: int = 100) -> tuple[np.ndarray, list[int]]:
        """A straight-segment path through :meth:`keypoints`, ``(n_nodes, 3)``, and its via nodes.

        Nodes are spread uniformly along the path's length; each via point lands exactly on
        a node. Useful as a reference reproduction, for tests and benchmarks.
        """
        keys, via_keys = self.keypoints()
        return polyline_path(keys, via_keys, n_nodes)

    def targets(self) -> dict[str, np.ndarray]:
        """``{"start", "goal", "via"}`` in the skill frame: what a reproduction must hit."""
        return {"start": np.asarray(self.start, float), "goal": np.asarray(self.goal, float),
                "via": np.asarray(self.via_points(), float).reshape(-1, 3)}

    def within_reach_envelope(self) -> bool:
        """Quick check that start, goal and via points lie in the Panda's comfortable
        tool-down envelope: horizontal distance from the base axis in [0.25, 0.78] m and
        height above the table in [0.02, 0.65] m. The exact test is
        :meth:`sim.control.tracker.Tracker.reach_errors` (IK), or ``unreachable_nodes`` in a report.
        """
        pts = np.concatenate([v.reshape(-1, 3) for v in self.targets_in_base().values()])
        r = np.hypot(pts[:, 0], pts[:, 1])
        return bool(np.all((r >= 0.25) & (r <= 0.78) & (pts[:, 2] >= 0.02) & (pts[:, 2] <= 0.65)))

    def targets_in_base(self) -> dict[str, np.ndarray]:
        """:meth:`targets` mapped to the Panda base frame."""
        return {k: self.frame.to_base(v) for k, v in self.targets().items()}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description of the layout (skill, frame and prop positions)."""
        d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}
        return {"skill": self.skill, "frame": {"yaw_rad": self.frame.yaw, "origin_m": list(self.frame.origin)},
                **_jsonify(d)}

    def table_z(self) -> float:
        """Height of the table top in the skill frame (m)."""
        return -float(self.frame.origin[2])


def _jsonify(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonify(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonify(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def polyline_path(keys: Any, via_keys: Sequence[int], n_nodes: int = 100) -> tuple[np.ndarray, list[int]]:
    """Straight segments through the corner points ``keys`` (K, 3), ``n_nodes`` nodes, and the nodes on
    which the keys ``via_keys`` land exactly.

    The nodes are spread uniformly in time at a constant mean speed, each segment traversed on a
    minimum-jerk profile :math:`s(\tau) = 10\tau^3 - 15\tau^4 + 6\tau^5` (Flash and Hogan, 1985):
    the tool comes to rest at every corner, as an arm must to turn one without an unbounded
    acceleration (a corner taken at speed asks more than libfranka allows, :mod:`sim.verdict.motion`).
    """
    keys = np.asarray(keys, float)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(keys, axis=0), axis=1))]
    t = np.linspace(0.0, s[-1], n_nodes)
    seg = np.clip(np.searchsorted(s, t, side="right") - 1, 0, len(keys) - 2)
    length = np.where(s[seg + 1] > s[seg], s[seg + 1] - s[seg], 1.0)
    tau = np.clip((t - s[seg]) / length, 0.0, 1.0)
    profile = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)
    X = keys[seg] + profile[:, None] * (keys[seg + 1] - keys[seg])
    nodes = [int(np.clip(np.argmin(np.abs(t - s[i])), 1, n_nodes - 2)) for i in via_keys]
    X[nodes] = keys[list(via_keys)]
    return X, nodes
