"""The bare world every scene shares: table, floor, lights, named cameras, and the robot attached.

Every scene shares one world frame, the **Panda base frame** ``B``: origin at the arm's
mounting point on the table top, ``z`` up, ``x`` forward. The table top is the plane
``z = 0`` (the table spans ``x`` in [-0.30, 1.10] m and ``y`` in [-0.75, 0.75] m), the
floor is at ``z = -0.75`` m. :func:`build_arena` composes it with :mod:`dm_control.mjcf`;
:class:`sim.scene.scene.Scene` adds a skill's props and compiles it.

Contact filtering: world and props use ``contype=1, conaffinity=3``; the arm uses
``contype=2, conaffinity=1`` (see ``assets/panda.xml``), so the arm touches the world but
not itself.

>>> sorted(CAMERAS)
['front', 'side', 'top']
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from dm_control import mjcf

from sim.exceptions import UnknownCameraError
from sim.robot.model import Robot

__all__ = ["build_arena", "look_at_axes", "CameraPose", "parse_camera", "CAMERAS", "TABLE_X", "TABLE_Y", "TABLE_THICKNESS", "FLOOR_Z",
           "WORLD_CONTYPE", "WORLD_CONAFFINITY"]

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


def look_at_axes(pos, target) -> list[float]:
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
        wb.add("camera", name=name, pos=list(pos), xyaxes=look_at_axes(pos, target), fovy=45)
    wb.attach(robot.mjcf_model)
    return arena


#: Where a free camera looks by default: the middle of the skills' workspace (base frame, m).
WORKSPACE_CENTRE = (0.5, 0.0, 0.15)


@dataclass(frozen=True)
class CameraPose:
    """A free camera, as MuJoCo's viewer places one (``mjvCamera``): it looks at ``lookat`` (base
    frame, m) from ``distance`` m away, turned ``azimuth`` degrees about the vertical and tilted
    ``elevation`` degrees (negative: looking down), MuJoCo's own convention for both angles.

    >>> CameraPose.parse("150,-25,1.8").lookat
    (0.5, 0.0, 0.15)
    """

    azimuth: float
    elevation: float
    distance: float
    lookat: tuple[float, float, float] = WORKSPACE_CENTRE

    def __post_init__(self) -> None:
        values = (self.azimuth, self.elevation, self.distance, *self.lookat)
        if len(self.lookat) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise UnknownCameraError(f"a camera pose is azimuth, elevation, distance and a 3-D look-at point, all "
                                     f"finite numbers; got {self}")
        if not 0.05 <= self.distance <= 20.0:
            raise UnknownCameraError(f"a camera's distance must be between 0.05 and 20 m, got {self.distance}")
        if not -90.0 <= self.elevation <= 90.0:
            raise UnknownCameraError(f"a camera's elevation must be between -90 and 90 degrees, got {self.elevation}")

    @classmethod
    def parse(cls, text: str) -> "CameraPose":
        """``azimuth,elevation,distance[,x,y,z]`` (degrees, degrees, m; the look-at point in m)."""
        parts = [p.strip() for p in str(text).split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) not in (3, 6):
            raise UnknownCameraError(f"a camera pose is azimuth,elevation,distance[,x,y,z] (degrees, degrees, m), "
                                     f"got {text!r}")
        return cls(*values[:3], lookat=tuple(values[3:]) if len(values) == 6 else WORKSPACE_CENTRE)


def parse_camera(text: "str | CameraPose") -> "str | CameraPose":
    """A named camera (:data:`CAMERAS`) or a :class:`CameraPose` from ``azimuth,elevation,distance[,x,y,z]``."""
    if isinstance(text, CameraPose):
        return text
    if text in CAMERAS:
        return text
    if "," in str(text):
        return CameraPose.parse(text)
    raise UnknownCameraError(f"unknown camera {text!r}; choose from {', '.join(CAMERAS)}, or give a pose "
                             "azimuth,elevation,distance[,x,y,z]")
