"""MuJoCo scenes composed with :mod:`dm_control.mjcf`.

A scene is compiled in the **Panda base frame** (:mod:`sim.scene.arena`) and holds:

* the arena: table, floor, two lights and the named cameras
  (:data:`sim.scene.arena.CAMERAS`: ``front``, ``side``, ``top``);
* the robot (the embedded Panda or a user's MJCF, see :mod:`sim.robot.model`), attached at the
  origin; its names are prefixed ``panda/`` in the compiled model;
* the props of a skill layout (see :mod:`sim.skills`): each prop owns its MJCF and the
  scene attaches it (names prefixed ``<prop>/``); :attr:`Scene.props` keeps them, and
  code reads their state through ``scene.physics.bind(element)``.

The scene does not know what a skill is: it takes anything with an ``add_props(arena,
robot)`` method (:class:`PropSource`), so :mod:`sim.skills` imports this module and not
the other way round.

Example::

    >>> from sim.skills import PickingLayout
    >>> layout = PickingLayout(start=(0.45, -0.2, 0.35), magnets=((0.65, -0.05, 0.12),
    ...     (0.55, 0.12, 0.08)), place=(0.5, 0.2, 0.2))
    >>> scene = Scene(layout)
    >>> sorted(scene.camera_names)
    ['front', 'side', 'top']
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, Sequence

import mujoco
import numpy as np
from dm_control import mjcf

from sim.exceptions import SimInputError, UnknownCameraError
from sim.robot.model import Robot, load_robot
from sim.scene.arena import build_arena

__all__ = ["Scene", "RobotIndex", "PropSource"]


class PropSource(Protocol):
    """What a scene needs from a skill layout: attach its props, return them."""

    def add_props(self, arena: mjcf.RootElement, robot: Robot) -> Sequence[Any]: ...


@dataclass
class RobotIndex:
    """Ids and addresses of the robot's parts in a compiled model."""

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    hold_actuator_ids: np.ndarray
    tcp_site: int
    hand_body: int
    hand_geoms: np.ndarray
    arm_geoms: np.ndarray
    joint_ranges: np.ndarray
    kp: np.ndarray
    kv: np.ndarray

    @classmethod
    def from_physics(cls, physics: mjcf.Physics, robot: Robot) -> "RobotIndex":
        """Look the robot's parts up through their MJCF elements (``physics.bind``)."""
        model: mujoco.MjModel = physics.model.ptr
        spec = robot.spec
        root = robot.mjcf_model

        def ids(kind: str, names: Sequence[str]) -> list[int]:
            return [int(physics.bind(root.find(kind, n)).element_id) for n in names]

        jids = ids("joint", spec.arm_joints)
        aids = ids("actuator", spec.arm_actuators)
        hids = ids("actuator", spec.hold_actuators)
        (hand,) = ids("body", [spec.hand_body])
        (base,) = ids("body", [spec.base_body])

        def subtree(root: int) -> list[int]:
            return [b for b in range(model.nbody) if _is_descendant(model, b, root)]

        hand_bodies = subtree(hand)
        arm_bodies = subtree(base)
        geoms = np.arange(model.ngeom)
        collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        hand_geoms = geoms[np.isin(model.geom_bodyid, hand_bodies) & collides]
        arm_geoms = geoms[np.isin(model.geom_bodyid, arm_bodies) & collides]
        kp = model.actuator_gainprm[aids, 0].copy()
        kv = -model.actuator_biasprm[aids, 2].copy()
        return cls(
            qpos_adr=model.jnt_qposadr[jids].copy(),
            dof_adr=model.jnt_dofadr[jids].copy(),
            actuator_ids=np.asarray(aids),
            hold_actuator_ids=np.asarray(hids, dtype=int),
            tcp_site=ids("site", [spec.tcp_site])[0],
            hand_body=hand,
            hand_geoms=hand_geoms,
            arm_geoms=arm_geoms,
            joint_ranges=model.jnt_range[jids].copy(),
            kp=kp,
            kv=kv,
        )


def _is_descendant(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = model.body_parentid[body]
    return root == 0


class Scene:
    """A compiled scene: robot, table, cameras and (optionally) a skill layout's props.

    Args:
        layout: the skill layout whose props to add, or ``None`` for the bare arena (used
            by the IK model, and handy for a user's own experiments).
        robot: the robot: a loaded :class:`~sim.robot.model.Robot`, or what
            :func:`~sim.robot.adapters.resolve_robot` takes (a built-in adapter's name, a Panda
            MJCF path such as Menagerie's ``panda.xml``, an adapter); ``None`` uses the
            embedded model. (``robot_xml=PATH``, the older spelling, still works for a
            release, with a ``DeprecationWarning``.)
        timestep: physics timestep (s).

    Attributes:
        model, data: the compiled :class:`mujoco.MjModel` and its :class:`mujoco.MjData`.
        robot: the :class:`~sim.robot.model.Robot` and ``index`` its :class:`RobotIndex`.
        mjcf_model: the :mod:`dm_control.mjcf` root it was compiled from, and
            ``physics`` its :class:`dm_control.mjcf.Physics` (``physics.bind(element)``).
        props: the layout's attached props (:class:`sim.skills.props.Prop`).
    """

    def __init__(self, layout: PropSource | None = None, robot: "Robot | str | Path | None" = None,
                 timestep: float = 0.002, **deprecated: Any):
        robot = _deprecated_robot_xml(robot, deprecated)
        self.layout = layout
        # robot: a loaded Robot, or anything sim.robot.adapters.resolve_robot takes (name, path, adapter)
        self.robot = robot if isinstance(robot, Robot) else load_robot(robot)
        self.mjcf_model = build_arena(self.robot, timestep=timestep)
        self.props = [] if layout is None else list(layout.add_props(self.mjcf_model, self.robot))
        self.physics = mjcf.Physics.from_mjcf_model(self.mjcf_model)
        # Plain mujoco structs: the rest of sim uses the mujoco API directly.
        self.model: mujoco.MjModel = self.physics.model.ptr
        self.data: mujoco.MjData = self.physics.data.ptr
        self.index = RobotIndex.from_physics(self.physics, self.robot)
        self.reset()

    @property
    def camera_names(self) -> list[str]:
        return [self.model.camera(i).name for i in range(self.model.ncam)]

    def camera_id(self, name: str) -> int:
        """Id of the named camera, or :class:`UnknownCameraError` listing the choices."""
        names = self.camera_names
        if name not in names:
            raise UnknownCameraError(f"unknown camera {name!r}; choose from {', '.join(names)}")
        return names.index(name)

    def set_arm(self, q: np.ndarray) -> None:
        """Put the arm at joint angles ``q`` (7,) at rest, servos holding it, and run forward."""
        self.data.qpos[self.index.qpos_adr] = q
        self.data.qvel[self.index.dof_adr] = 0.0
        self.data.ctrl[self.index.actuator_ids] = q
        mujoco.mj_forward(self.model, self.data)

    def reset(self) -> None:
        """Reset physics to the model's initial state, the arm at its home pose, gripper closed."""
        mujoco.mj_resetData(self.model, self.data)
        for a in self.index.hold_actuator_ids:
            self.data.ctrl[a] = self.model.actuator_ctrlrange[a, 0]
        self.set_arm(np.asarray(self.robot.spec.home))

    def tcp_position(self) -> np.ndarray:
        """The tool-centre point in the base frame (m), shape (3,)."""
        return self.data.site_xpos[self.index.tcp_site].copy()


def _deprecated_robot_xml(robot: Any, deprecated: dict[str, Any]) -> Any:
    """``robot``, or the older ``robot_xml=`` keyword (deprecated: one way to name the robot)."""
    unknown = sorted(set(deprecated) - {"robot_xml"})
    if unknown:
        raise TypeError(f"Scene() got unexpected keyword argument(s) {', '.join(unknown)}")
    if "robot_xml" not in deprecated:
        return robot
    warnings.warn("Scene(robot_xml=PATH) is deprecated; pass robot=PATH (any robot sim.robot.resolve_robot takes)",
                  DeprecationWarning, stacklevel=3)
    if robot is not None and deprecated["robot_xml"] is not None:
        raise SimInputError("give robot or robot_xml, not both")
    return deprecated["robot_xml"] if robot is None else robot
