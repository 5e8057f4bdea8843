"""MuJoCo scenes composed with :mod:`dm_control.mjcf`.

Every scene shares one world frame, the **Panda base frame** ``B``: origin at the arm's
mounting point on the table top, ``z`` up, ``x`` forward. The table top is the plane
``z = 0`` (the table spans ``x`` in [-0.30, 1.10] m and ``y`` in [-0.75, 0.75] m), the
floor is at ``z = -0.75`` m. A scene holds:

* the table, floor, two lights and the named cameras :data:`CAMERAS`
  (``front``, ``side``, ``top``);
* the robot (the embedded Panda or a user's MJCF, see :mod:`sim.robot`), attached at the
  origin; its names are prefixed ``panda/`` in the compiled model;
* the props of a skill layout (see :mod:`sim.skills`): each prop owns its MJCF and the
  scene attaches it (names prefixed ``<prop>/``); :attr:`Scene.props` keeps them, and
  code reads their state through ``scene.physics.bind(element)``.

The scene does not know what a skill is: it takes anything with an ``add_props(arena,
robot)`` method (:class:`PropSource`), so :mod:`sim.skills` imports this module and not
the other way round.

Contact filtering: world and props use ``contype=1, conaffinity=3``; the arm uses
``contype=2, conaffinity=1`` (see ``assets/panda.xml``), so the arm touches the world but
not itself.

Example::

    >>> from sim.skills import PickingLayout
    >>> layout = PickingLayout(start=(0.45, -0.2, 0.35), magnets=((0.65, -0.05, 0.12),
    ...     (0.55, 0.12, 0.08)), place=(0.5, 0.2, 0.2))
    >>> scene = Scene(layout)
    >>> sorted(scene.camera_names)
    ['front', 'side', 'top']
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, Sequence

import mujoco
import numpy as np
from dm_control import mjcf

from sim.exceptions import UnknownCameraError
from sim.robot import Robot, load_robot


class PropSource(Protocol):
    """What a scene needs from a skill layout: attach its props, return them."""

    def add_props(self, arena: mjcf.RootElement, robot: Robot) -> Sequence[Any]: ...

#: Table-top extent in the base frame (m): x range, y range; the top is z = 0.
TABLE_X = (-0.30, 1.10)
TABLE_Y = (-0.75, 0.75)
TABLE_THICKNESS = 0.04
FLOOR_Z = -0.75
#: World (non-arm) contact bits.
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 3

#: Named cameras: name -> (position, look-at point), base frame (m). ``front`` faces the
#: robot across the table; ``side`` looks along ``+y`` at the workspace (contacts at the
#: props seen from the side); ``top`` looks down steeply from above the table's front-right
#: corner, so the props stay in view beside the arm instead of under it. Each skill names
#: its default in ``SkillLayout.default_camera``.
CAMERAS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "front": ((1.90, 0.0, 0.90), (0.40, 0.0, 0.22)),
    "side": ((0.50, -1.40, 0.55), (0.48, 0.0, 0.18)),
    "top": ((1.00, -0.58, 1.25), (0.52, 0.0, 0.08)),
}


def _look_at_axes(pos, target) -> list[float]:
    """``xyaxes`` of a camera at ``pos`` looking at ``target`` with world ``z`` up."""
    f = np.asarray(target, float) - np.asarray(pos, float)
    f /= np.linalg.norm(f)
    up = np.array([0.0, 0.0, 1.0]) if abs(f[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    right = np.cross(f, up)
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, f)
    return [*right.tolist(), *cam_up.tolist()]


def build_arena(robot: Robot, timestep: float = 0.002) -> mjcf.RootElement:
    """Return the bare scene (table, floor, lights, cameras, robot) as an MJCF root."""
    arena = mjcf.RootElement(model="mccb_scene")
    arena.compiler.angle = "radian"
    arena.option.timestep = timestep
    arena.option.integrator = "implicitfast"
    arena.option.cone = "elliptic"
    arena.option.noslip_iterations = 0
    arena.visual.__getattr__("global").offwidth = 1280
    arena.visual.__getattr__("global").offheight = 960
    arena.visual.headlight.ambient = [0.35, 0.35, 0.35]
    arena.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    arena.visual.headlight.specular = [0.05, 0.05, 0.05]
    arena.asset.add("texture", name="sky", type="skybox", builtin="gradient", width=64, height=64,
                    rgb1=[0.55, 0.65, 0.78], rgb2=[0.12, 0.14, 0.18])
    arena.asset.add("texture", name="grid", type="2d", builtin="checker", width=256, height=256,
                    rgb1=[0.30, 0.33, 0.36], rgb2=[0.24, 0.26, 0.29])
    arena.asset.add("material", name="floor", texture="grid", texrepeat=[6, 6], reflectance=0.0)
    arena.asset.add("material", name="table", rgba=[0.72, 0.60, 0.45, 1.0])
    wb = arena.worldbody
    wb.add("light", name="key", pos=[0.6, -0.6, 2.2], dir=[-0.1, 0.3, -1.0], directional=True,
           diffuse=[0.5, 0.5, 0.5], specular=[0.1, 0.1, 0.1], castshadow=False)
    wb.add("light", name="fill", pos=[-0.6, 0.8, 1.8], dir=[0.4, -0.4, -1.0], directional=True,
           diffuse=[0.25, 0.25, 0.25], castshadow=False)
    wb.add("geom", name="floor", type="plane", size=[3, 3, 0.1], pos=[0, 0, FLOOR_Z],
           material="floor", contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY)
    cx, cy = (TABLE_X[0] + TABLE_X[1]) / 2, (TABLE_Y[0] + TABLE_Y[1]) / 2
    hx, hy = (TABLE_X[1] - TABLE_X[0]) / 2, (TABLE_Y[1] - TABLE_Y[0]) / 2
    wb.add("geom", name="table", type="box", size=[hx, hy, TABLE_THICKNESS / 2],
           pos=[cx, cy, -TABLE_THICKNESS / 2], material="table",
           contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY, friction=[0.8, 0.01, 0.001])
    leg_h = -FLOOR_Z - TABLE_THICKNESS
    for i, (x, y) in enumerate([(TABLE_X[0] + 0.05, TABLE_Y[0] + 0.05), (TABLE_X[0] + 0.05, TABLE_Y[1] - 0.05),
                                (TABLE_X[1] - 0.05, TABLE_Y[0] + 0.05), (TABLE_X[1] - 0.05, TABLE_Y[1] - 0.05)]):
        wb.add("geom", name=f"table_leg{i}", type="box", size=[0.03, 0.03, leg_h / 2],
               pos=[x, y, FLOOR_Z + leg_h / 2], material="table", contype=0, conaffinity=0)
    for name, (pos, target) in CAMERAS.items():
        wb.add("camera", name=name, pos=list(pos), xyaxes=_look_at_axes(pos, target), fovy=45)
    wb.attach(robot.mjcf_model)
    return arena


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
        robot_xml: a Panda MJCF (e.g. Menagerie's ``panda.xml``); ``None`` uses the
            embedded model.
        timestep: physics timestep (s).

    Attributes:
        model, data: the compiled :class:`mujoco.MjModel` and its :class:`mujoco.MjData`.
        robot: the :class:`~sim.robot.Robot` and ``index`` its :class:`RobotIndex`.
        mjcf_model: the :mod:`dm_control.mjcf` root it was compiled from, and
            ``physics`` its :class:`dm_control.mjcf.Physics` (``physics.bind(element)``).
        props: the layout's attached props (:class:`sim.skills.props.Prop`).
    """

    def __init__(self, layout: PropSource | None = None, robot_xml: str | Path | None = None,
                 timestep: float = 0.002, robot: "Robot | str | Path | None" = None):
        self.layout = layout
        # robot: a loaded Robot, or anything sim.robots.resolve_robot takes (name, path, adapter)
        self.robot = robot if isinstance(robot, Robot) else load_robot(robot if robot is not None else robot_xml)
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
