"""Robot MJCFs the tests write themselves, to the conventions of the models users bring.

Written from the embedded Panda's kinematics and primitive geometry, never copied from another
project: MuJoCo Menagerie's conventions (``franka_emika_panda/panda.xml``, ``hand.xml``,
``franka_fr3/fr3.xml``: the same joint, actuator, site and body names, primitives instead of
meshes, fingertip pads ending 0.1114 m from the flange), a model split into ``<include>`` files
with one ``meshdir``, and a 7-joint arm that is not a Franka.
"""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from pathlib import Path

from sim.robot.assets import asset_path

#: Menagerie's fingertip pad (its ``fingertip_pad_collision_1`` box): it ends 0.0584 + 0.0445 + 0.0085 =
#: 0.1114 m from the flange.
PAD = {"type": "box", "size": "0.0085 0.004 0.0085", "pos": "0 0.0055 0.0445"}
MENAGERIE_TIP = 0.0584 + 0.0445 + 0.0085

FINGER_DRIVE = """
  <tendon><fixed name="split"><joint joint="finger_joint1" coef="0.5"/>
    <joint joint="finger_joint2" coef="0.5"/></fixed></tendon>
  <equality><joint joint1="finger_joint1" joint2="finger_joint2"/></equality>"""
FINGER_ACTUATOR = """<general name="actuator8" tendon="split" forcerange="-100 100" ctrlrange="0 255"
        gainprm="0.01568627451 0 0" biasprm="0 -100 -10" biastype="affine"/>"""


def _embedded() -> ET.Element:
    return ET.parse(asset_path("panda.xml")).getroot()


def _menagerie_fingers(hand: ET.Element) -> None:
    """Replace the embedded fingers' pads by a finger box and Menagerie's pad."""
    for finger in hand.findall("body"):
        for geom in finger.findall("geom"):
            finger.remove(geom)
        ET.SubElement(finger, "geom", type="box", size="0.0105 0.009 0.02", pos="0 0.009 0.02", mass="0.01",
                      **{"class": "finger"})
        ET.SubElement(finger, "geom", mass="0.005", **PAD, **{"class": "finger"})


def _finish(root: ET.Element, actuators: list[str], extra: str = "") -> str:
    text = ET.tostring(root, encoding="unicode")
    act = "<actuator>\n    " + "\n    ".join(actuators) + "\n  </actuator>" + extra
    return text.replace("</mujoco>", act + "\n</mujoco>")


def menagerie_panda(folder: Path) -> Path:
    """``panda.xml`` to Menagerie's conventions: ``<general>`` affine servos, no tcp site, no gravcomp,
    the fingers on one tendon actuator (0-255), an ``<option>``, Menagerie's fingertip pads."""
    root = _embedded()
    for el in root.iter():
        el.attrib.pop("gravcomp", None)
    hand = root.find(".//body[@name='hand']")
    hand.remove(hand.find("site[@name='tcp']"))
    _menagerie_fingers(hand)
    root.remove(root.find("actuator"))
    root.remove(root.find("keyframe"))
    root.insert(1, ET.Element("option", integrator="implicit"))
    kp = (4500, 4500, 3500, 3500, 2000, 2000, 2000)
    kv = (450, 450, 350, 350, 200, 200, 200)
    acts = [f'<general class="panda" name="actuator{i + 1}" joint="joint{i + 1}" gainprm="{kp[i]}" '
            f'biasprm="0 -{kp[i]} -{kv[i]}" biastype="affine"/>' for i in range(7)] + [FINGER_ACTUATOR]
    text = _finish(root, acts, FINGER_DRIVE)
    text = text.replace("</mujoco>", '  <keyframe><key name="home" qpos="0 0 0 -1.57079 0 1.57079 -0.7853 0 0" '
                                     'ctrl="0 0 0 -1.57079 0 1.57079 -0.7853 0"/></keyframe>\n</mujoco>')
    path = folder / "panda.xml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def menagerie_hand(folder: Path) -> Path:
    """``hand.xml`` to Menagerie's conventions: body ``hand`` turned 180 deg about z, Menagerie's pads,
    the fingers coupled by an equality and driven by the tendon actuator ``actuator8``."""
    text = f"""<mujoco model="panda hand">
  <compiler angle="radian" autolimits="true"/>
  <option integrator="implicit"/>
  <default>
    <default class="panda">
      <geom condim="3" friction="0.8 0.02 0.001" rgba="0.92 0.93 0.94 1"/>
      <default class="finger">
        <joint axis="0 1 0" type="slide" range="0 0.04" armature="0.01" damping="5"/>
        <geom rgba="0.25 0.25 0.27 1" friction="1.2 0.02 0.001"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="hand" childclass="panda" quat="0 0 0 1">
      <inertial mass="0.73" pos="-0.01 0 0.03" diaginertia="0.001 0.0025 0.0017"/>
      <geom type="box" size="0.022 0.1 0.026" pos="0 0 0.0324"/>
      <body name="left_finger" pos="0 0 0.0584">
        <inertial mass="0.015" pos="0 0 0" diaginertia="2.375e-6 2.375e-6 7.5e-7"/>
        <joint name="finger_joint1" class="finger"/>
        <geom class="finger" type="box" size="0.0105 0.009 0.02" pos="0 0.009 0.02"/>
        <geom class="finger" type="{PAD['type']}" size="{PAD['size']}" pos="{PAD['pos']}"/>
      </body>
      <body name="right_finger" pos="0 0 0.0584" quat="0 0 0 1">
        <inertial mass="0.015" pos="0 0 0" diaginertia="2.375e-6 2.375e-6 7.5e-7"/>
        <joint name="finger_joint2" class="finger"/>
        <geom class="finger" type="box" size="0.0105 0.009 0.02" pos="0 0.009 0.02"/>
        <geom class="finger" type="{PAD['type']}" size="{PAD['size']}" pos="{PAD['pos']}"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="hand" body2="left_finger"/>
    <exclude body1="hand" body2="right_finger"/>
  </contact>{FINGER_DRIVE}
  <actuator>
    {FINGER_ACTUATOR}
  </actuator>
</mujoco>
"""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "hand.xml"
    path.write_text(text)
    return path


def menagerie_fr3(folder: Path, hand: bool = True) -> Path:
    """``fr3.xml`` to Menagerie's conventions: the arm alone (bodies ``base``/``fr3_link0..7``, joints and
    position actuators ``fr3_joint1..7`` with the FR3's ranges, an ``attachment_site`` 0.107 m out on
    ``fr3_link7``, a 7-value home keyframe); with ``hand``, Menagerie's ``hand.xml`` beside it."""
    from sim.robot.franka import FR3

    root = _embedded()
    link7 = root.find(".//body[@name='link7']")
    link7.remove(link7.find("body[@name='hand']"))
    ET.SubElement(link7, "site", name="attachment_site", pos="0 0 0.107")
    root.remove(root.find("contact"))
    root.remove(root.find("actuator"))
    root.remove(root.find("keyframe"))
    for el in root.iter():
        if el.tag in ("body", "joint") and el.get("name", "").startswith(("link", "joint")):
            el.set("name", "fr3_" + el.get("name"))
        if el.tag == "joint" and el.get("name", "").startswith("fr3_joint"):
            i = int(el.get("name")[-1]) - 1
            el.set("range", f"{FR3.q_min[i]} {FR3.q_max[i]}")
    worldbody = root.find("worldbody")
    link0 = worldbody.find("body")
    worldbody.remove(link0)
    base = ET.SubElement(worldbody, "body", name="base")
    base.append(link0)
    base.set("childclass", link0.attrib.pop("childclass"))
    kp = (4500, 4500, 3500, 3500, 2000, 2000, 2000)
    kv = (450, 450, 350, 350, 200, 200, 200)
    acts = [f'<position class="panda" name="fr3_joint{i + 1}" joint="fr3_joint{i + 1}" kp="{kp[i]}" kv="{kv[i]}" '
            f'ctrlrange="{FR3.q_min[i]} {FR3.q_max[i]}"/>' for i in range(7)]
    text = _finish(root, acts).replace(
        "</mujoco>", '  <keyframe><key name="home" qpos="0 0 0 -1.57079 0 1.57079 -0.7853"/></keyframe>\n</mujoco>')
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "fr3.xml"
    path.write_text(text)
    if hand:
        menagerie_hand(folder)
    return path


def _stl_box(path: Path, half: tuple[float, float, float]) -> None:
    """A binary STL box (12 triangles), centred on the origin."""
    x, y, z = half
    v = [(sx * x, sy * y, sz * z) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6),
             (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    with open(path, "wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", len(faces)))
        for f in faces:
            fh.write(struct.pack("<3f", 0, 0, 0))
            for i in f:
                fh.write(struct.pack("<3f", *v[i]))
            fh.write(b"\0\0")


def included_panda(folder: Path) -> Path:
    """The Menagerie-convention Panda split as the Kitchen's and metaworld's files are: the main file
    sets ``meshdir="meshes"`` and includes ``parts/defaults.xml`` and ``parts/arm.xml`` (which includes
    ``parts/actuators.xml``); the arm's base carries a mesh geom whose file lies under ``meshes/``."""
    text = menagerie_panda(folder / "tmp").read_text()
    root = ET.fromstring(text)
    (folder / "parts").mkdir(parents=True, exist_ok=True)
    (folder / "meshes").mkdir(exist_ok=True)
    _stl_box(folder / "meshes" / "base_cover.stl", (0.04, 0.04, 0.01))
    pieces = {"defaults.xml": ["default"], "arm.xml": ["worldbody", "contact", "tendon", "equality"],
              "actuators.xml": ["actuator"]}
    for name, tags in pieces.items():
        part = ET.Element("mujoco")
        for tag in tags:
            el = root.find(tag)
            root.remove(el)
            part.append(el)
        if name == "arm.xml":
            asset = ET.Element("asset")
            ET.SubElement(asset, "mesh", name="base_cover", file="base_cover.stl")
            part.insert(0, asset)
            link0 = part.find("worldbody/body")
            ET.SubElement(link0, "geom", type="mesh", mesh="base_cover", pos="0 0 0.01", mass="0.1")
            ET.SubElement(part, "include", file="parts/actuators.xml")
        (folder / "parts" / name).write_text(ET.tostring(part, encoding="unicode"))
    root.find("compiler").set("meshdir", "meshes")
    ET.SubElement(root, "include", file="parts/defaults.xml")
    ET.SubElement(root, "include", file="parts/arm.xml")
    path = folder / "panda_included.xml"
    path.write_text(ET.tostring(root, encoding="unicode"))
    return path


def other_arm(folder: Path, extra: str = "") -> Path:
    """A 7-joint arm that is not a Franka: the embedded Panda with a 0.40 m upper arm (Franka: 0.316),
    joints ``j1..j7``, its hand and fingers kept (``extra`` is added to its worldbody)."""
    text = asset_path("panda.xml").read_text()
    text = text.replace('<body name="link3" pos="0 -0.316 0"', '<body name="link3" pos="0 -0.40 0"')
    for i in range(1, 8):
        text = text.replace(f'"joint{i}"', f'"j{i}"')
    text = text.replace("<worldbody>", "<worldbody>" + extra)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "other_arm.xml"
    path.write_text(text)
    return path
