"""Reading a robot's MJCF as MuJoCo reads it, and keeping its global settings to the robot.

:func:`read_mjcf` reads a robot (or hand) file in three steps:

1. **MuJoCo reads it** (:class:`mujoco.MjSpec`, then compiled alone): any file MuJoCo loads is
   accepted -- ``<include>`` at any depth (found, as MuJoCo finds it, beside the main file, else
   beside the including one), one ``meshdir`` for every included file -- and one MuJoCo refuses is
   a :class:`~sim.exceptions.RobotModelError` quoting MuJoCo's reason. The compiled model is the
   robot's own truth for what follows.
2. **The composer's element tree** (:mod:`dm_control.mjcf`, which the scene is built with) is
   made from the file with its includes inlined, so its ``meshdir`` is MuJoCo's.
3. **The robot's settings stay the robot's.** Attaching a model to the scene merges its
   ``<compiler>`` into the scene's, so a robot's ``inertiagrouprange`` would take the props'
   mass away (metaworld's Sawyer) and an arm written in degrees would be read in radians. So what
   the robot's compiler settings mean is baked into its elements: angles in degrees or another
   ``eulerseq`` become radians and quaternions, and where an inertia setting is given
   (``inertiafromgeom``, ``inertiagrouprange``, ``boundmass``, ``boundinertia``,
   ``settotalmass``, ``balanceinertia``) every body gets the explicit inertial MuJoCo computed
   for the robot alone; then the robot's ``<compiler>`` keeps only its asset folders and
   ``angle="radian"``, and its ``<option>``, ``<visual>`` and ``<statistic>`` are dropped
   (the scene owns the physics and the rendering). Default classes are the robot's already: the
   composer scopes them to it. (``autolimits="false"``, ``fusestatic`` and ``discardvisual``
   are not carried over: in the scene the robot's joints with a range are limited, and its
   static bodies and visual geoms kept.)

Example::

    >>> from sim.robot.assets import asset_path
    >>> root, alone = read_mjcf(asset_path("panda.xml"), "robot MJCF")
    >>> alone.njnt, root.find("joint", "joint4").range.tolist()
    (9, [-3.0718, -0.0698])
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from mccb.exceptions import InvalidInputError
from mccb.output import check_input_file
from sim.exceptions import RobotModelError

__all__ = ["read_mjcf", "inline_includes", "MAX_MJCF_BYTES", "INERTIA_SETTINGS"]

#: Largest robot or hand MJCF read (Menagerie's are under 20 KiB).
MAX_MJCF_BYTES = 16 * 1024 * 1024
#: Compiler settings that change how MuJoCo computes inertias.
INERTIA_SETTINGS = ("inertiafromgeom", "inertiagrouprange", "boundmass", "boundinertia", "settotalmass",
                    "balanceinertia")
_ASSET_DIRS = ("meshdir", "texturedir", "assetdir")
_MAX_INCLUDES = 1000


def _check_file(path: Path, what: str) -> Path:
    try:
        return check_input_file(path, what, max_bytes=MAX_MJCF_BYTES)
    except InvalidInputError as exc:
        raise RobotModelError(str(exc)) from None


def inline_includes(path: Path, what: str = "robot MJCF") -> tuple[str, bool]:
    """The text of the MJCF ``path`` with every ``<include>`` replaced by the included file's elements.

    Returns the text and whether it had includes. An included file is looked for beside the main
    file, then beside the file that includes it (MuJoCo's order).

    Raises:
        RobotModelError: a file is missing, not XML, or includes itself.
    """
    main_dir = path.parent
    count = [0]

    def load(p: Path, chain: tuple[Path, ...]) -> ET.Element:
        try:
            tree = ET.parse(_check_file(p, what))
        except ET.ParseError as exc:
            raise RobotModelError(f"cannot parse {what} {str(p)!r}: {exc}") from None
        root = tree.getroot()
        expand(root, p, chain + (p.resolve(),))
        return root

    def expand(element: ET.Element, p: Path, chain: tuple[Path, ...]) -> None:
        for i, child in list(enumerate(element)):
            if child.tag == "include":
                count[0] += 1
                name = child.get("file")
                if not name or count[0] > _MAX_INCLUDES:
                    raise RobotModelError(f"{what} {str(p)!r} has an <include> without a file, or too many")
                target = main_dir / name if (main_dir / name).exists() else p.parent / name
                if target.resolve() in chain:
                    raise RobotModelError(f"{what} {str(p)!r} includes {name!r}, which includes it again")
                included = load(target, chain)
                index = list(element).index(child)
                element.remove(child)
                for k, grandchild in enumerate(list(included)):
                    element.insert(index + k, grandchild)
            else:
                expand(child, p, chain)

    text = path.read_text(encoding="utf-8", errors="replace")
    if "<include" not in text:
        return text, False
    root = load(path, ())
    _merge_singletons(root)
    return ET.tostring(root, encoding="unicode"), True


def _merge_singletons(root: ET.Element) -> None:
    """One ``<compiler>`` (``<option>``, ``<size>``) from several, the later attributes winning, as MuJoCo does."""
    for tag in ("compiler", "option", "size"):
        found = [c for c in root if c.tag == tag]
        for extra in found[1:]:
            found[0].attrib.update(extra.attrib)
            for sub in list(extra):
                found[0].append(sub)
            root.remove(extra)


def _mujoco_reads(path: Path, what: str) -> tuple[mujoco.MjSpec, mujoco.MjModel]:
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        for key in list(spec.keys):  # keyframes are dropped (a scene adds props); the home pose is read apart
            spec.delete(key)
        return spec, spec.compile()
    except Exception as exc:  # MuJoCo raises ValueError, mujoco.FatalError, ... with its reason
        raise RobotModelError(f"cannot load {what} {str(path)!r}: MuJoCo says {' '.join(str(exc).split())}") from None


def read_mjcf(path: str | Path, what: str = "robot MJCF") -> tuple[mjcf.RootElement, mujoco.MjModel]:
    """The composer's tree of the MJCF ``path``, its settings baked in, and MuJoCo's model of it alone.

    Raises:
        RobotModelError: the file is missing, not a file, too large, or MuJoCo or the composer
            cannot read it (the message says which, and why).
    """
    path = Path(path)
    _check_file(path, what)
    spec, alone = _mujoco_reads(path, what)
    text, _ = inline_includes(path, what)
    try:
        root = mjcf.from_xml_string(text, model_dir=str(path.parent))
    except Exception as exc:  # dm_control raises many types for what its schema does not know
        raise RobotModelError(f"cannot parse {what} {str(path)!r}: {exc}") from None
    _keep_settings_to_the_robot(root, spec, alone, path, what)
    return root, alone


# ----------------------------------------------------------------------------- baking
def _quat_of_euler(euler: np.ndarray, seq: str) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.asarray(euler, float), seq)
    return quat


def _quat_of_axisangle(axisangle: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    axis = np.asarray(axisangle[:3], float)
    mujoco.mju_axisAngle2Quat(quat, axis / np.linalg.norm(axis), float(axisangle[3]))
    return quat


def _bake_angles(root: mjcf.RootElement, alone: mujoco.MjModel, degree: bool, seq: str) -> None:
    """Euler angles and axis-angles as quaternions; with ``degree``, joint angles in radians as MuJoCo
    compiled them (each joint's range, reference and spring reference set on the joint itself)."""
    scale = np.pi / 180.0 if degree else 1.0
    for el in _with_children(root.worldbody):
        euler = _get(el, "euler")
        if euler is not None:
            el.euler = None
            el.quat = _quat_of_euler(np.asarray(euler, float) * scale, seq)
        axisangle = _get(el, "axisangle")
        if axisangle is not None:
            aa = np.asarray(axisangle, float).copy()
            aa[3] *= scale
            el.axisangle = None
            el.quat = _quat_of_axisangle(aa)
    if not degree:
        return
    joints = root.worldbody.find_all("joint")
    if len(joints) != alone.njnt:
        return  # (free joints are refused later, by name)
    angular = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_BALL))
    for j, el in enumerate(joints):
        if int(alone.jnt_type[j]) not in angular:
            continue
        adr = int(alone.jnt_qposadr[j])
        if alone.jnt_limited[j]:
            el.range = alone.jnt_range[j].copy()
        if int(alone.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE):
            el.ref = float(alone.qpos0[adr])
            el.springref = float(alone.qpos_spring[adr])


def _with_children(top: mjcf.Element) -> list[mjcf.Element]:
    out, stack = [], [top]
    while stack:
        el = stack.pop()
        out.append(el)
        stack.extend(el.all_children())
    return out


def _get(el: mjcf.Element, attr: str):
    try:
        return el.get_attributes().get(attr)
    except AttributeError:
        return None


def _bake_inertia(root: mjcf.RootElement, alone: mujoco.MjModel, path: Path, what: str) -> None:
    """Every body's inertial as MuJoCo computed it for the robot alone."""
    bodies = root.worldbody.find_all("body")
    if len(bodies) != alone.nbody - 1:
        raise RobotModelError(f"{what} {str(path)!r}: its compiler settings change its bodies (fusestatic?), "
                              "which mccb cannot keep to the robot; remove them")
    for i, body in enumerate(bodies, start=1):
        if body.name and alone.body(i).name and body.name != alone.body(i).name:
            raise RobotModelError(f"{what} {str(path)!r}: body {body.name!r} is not MuJoCo's body {i}")
        inertial = body.inertial if body.inertial is not None else body.add("inertial", pos=[0, 0, 0], mass=1.0)
        for attr in ("fullinertia", "diaginertia"):
            setattr(inertial, attr, None)
        inertial.pos = alone.body_ipos[i].copy()
        inertial.quat = alone.body_iquat[i].copy()
        inertial.mass = float(alone.body_mass[i])
        inertial.diaginertia = alone.body_inertia[i].copy()


def _keep_settings_to_the_robot(root: mjcf.RootElement, spec: mujoco.MjSpec, alone: mujoco.MjModel, path: Path,
                                what: str) -> None:
    compiler = root.compiler
    given = compiler.get_attributes()
    seq = str(given.get("eulerseq", "xyz"))
    degree = bool(spec.compiler.degree)
    if degree or seq != "xyz":
        _bake_angles(root, alone, degree, seq)
    if any(k in given for k in INERTIA_SETTINGS):
        _bake_inertia(root, alone, path, what)
    for attr in list(given):
        if attr not in _ASSET_DIRS:
            setattr(compiler, attr, None)
    compiler.angle = "radian"
    for section in ("option", "visual", "statistic"):
        element = getattr(root, section, None)
        if element is None:
            continue
        for attr in list(element.get_attributes()):
            setattr(element, attr, None)
        for child in list(element.all_children()):
            child.remove()
