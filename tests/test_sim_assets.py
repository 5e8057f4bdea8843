"""The embedded Panda: Franka's kinematics and limits, servos that hold, and other Panda MJCFs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import sim
from sim.exceptions import RobotModelError
from sim.robot.assets import asset_path
from sim.robot.franka import TCP_OFFSET
from sim.robot.model import load_robot
from sim.scene.scene import Scene
from sim.skills import PickingLayout

ROOT = Path(__file__).resolve().parents[1]
# Franka's modified DH parameters (a, d, alpha) and limits.
DH = [(0, 0.333, 0), (0, 0, -np.pi / 2), (0, 0.316, np.pi / 2), (0.0825, 0, np.pi / 2),
      (-0.0825, 0.384, -np.pi / 2), (0, 0, np.pi / 2), (0.088, 0, np.pi / 2)]
FLANGE = 0.107
Q_MIN = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
Q_MAX = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
TORQUE = [87, 87, 87, 87, 12, 12, 12]


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _t(x=0.0, z=0.0):
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def _dh_tcp(q):
    T = np.eye(4)
    for (a, d, alpha), qi in zip(DH, q):
        T = T @ _rx(alpha) @ _t(x=a) @ _rz(qi) @ _t(z=d)
    return T @ _t(z=FLANGE) @ _rz(-np.pi / 4) @ _t(z=TCP_OFFSET)


def test_asset_is_found_and_uses_primitives_only():
    path = asset_path("panda.xml")
    assert path.is_file() and path.name == "panda.xml"
    model = mujoco.MjModel.from_xml_path(str(path))
    assert set(np.unique(model.geom_type)) <= {int(mujoco.mjtGeom.mjGEOM_CAPSULE),
                                               int(mujoco.mjtGeom.mjGEOM_CYLINDER),
                                               int(mujoco.mjtGeom.mjGEOM_BOX)}
    assert model.nmesh == 0


def test_forward_kinematics_match_frankas_dh_table():
    model = mujoco.MjModel.from_xml_path(str(asset_path("panda.xml")))
    data = mujoco.MjData(model)
    tcp = model.site("tcp").id
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(Q_MIN, Q_MAX)
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        T = _dh_tcp(q)
        np.testing.assert_allclose(data.site_xpos[tcp], T[:3, 3], atol=1e-6)
        np.testing.assert_allclose(data.site_xmat[tcp].reshape(3, 3), T[:3, :3], atol=1e-6)


def test_limits_masses_and_servos_are_frankas():
    model = mujoco.MjModel.from_xml_path(str(asset_path("panda.xml")))
    for i in range(7):
        j = model.joint(f"joint{i + 1}")
        np.testing.assert_allclose(j.range, [Q_MIN[i], Q_MAX[i]])
        a = model.actuator(f"actuator{i + 1}")
        np.testing.assert_allclose(a.forcerange, [-TORQUE[i], TORQUE[i]])
        assert a.gainprm[0] > 0 and a.biasprm[1] == -a.gainprm[0]  # position servo
    moving = [model.body(f"link{i}").id for i in range(1, 8)] + [model.body("hand").id]
    assert np.all(model.body_gravcomp[moving] == 1.0)
    assert 16.0 < model.body_mass.sum() < 19.0  # Franka: about 18 kg with the hand
    text = asset_path("panda.xml").read_text()
    assert re.search(r'panda_velocity_limits" data="2.175 2.175 2.175 2.175 2.61 2.61 2.61"', text)


def test_servos_hold_the_arm_under_gravity():
    scene = Scene(PickingLayout())
    q0 = scene.data.qpos[scene.index.qpos_adr].copy()
    for _ in range(500):
        mujoco.mj_step(scene.model, scene.data)
    assert np.abs(scene.data.qpos[scene.index.qpos_adr] - q0).max() < 1e-3


MENAGERIE_FINGERS = """  <general name="actuator8" tendon="split" forcerange="-100 100" ctrlrange="0 255"
        gainprm="0.01568627451 0 0" biasprm="0 -100 -10" biastype="affine"/>
  </actuator>
  <tendon><fixed name="split"><joint joint="finger_joint1" coef="0.5"/>
    <joint joint="finger_joint2" coef="0.5"/></fixed></tendon>
  <equality><joint joint1="finger_joint1" joint2="finger_joint2"/></equality>"""


def _menagerie_style(tmp_path: Path) -> Path:
    """Our Panda rewritten with Menagerie's conventions: no tcp site, <general> affine servos,
    no gravcomp, the fingers coupled by an equality and driven by one tendon actuator with a
    0-255 control range, an <option>, and a 9-dof home keyframe."""
    text = asset_path("panda.xml").read_text()
    text = re.sub(r'\s*<site name="tcp"[^>]*/>', "", text)
    text = re.sub(r'<position class="panda" name="(actuator\d)" joint="(joint\d)" kp="(\d+)" kv="(\d+)"',
                  r'<general class="panda" name="\1" joint="\2" gainprm="\3" biasprm="0 -\3 -\4" biastype="affine"',
                  text)
    text = text.replace('gravcomp="1"', "")
    text = re.sub(r'\s*<position class="finger"[^>]*/>', "", text)
    text = text.replace("</actuator>", MENAGERIE_FINGERS)
    text = text.replace('<compiler angle="radian" autolimits="true"/>',
                        '<compiler angle="radian" autolimits="true"/>\n  <option integrator="implicit"/>')
    text = re.sub(r'ctrl="[^"]*"', 'ctrl="0 -0.785398 0 -2.356194 0 1.570796 0.785398 0"', text)
    path = tmp_path / "panda_menagerie_style.xml"
    path.write_text(text)
    return path


def test_a_user_panda_mjcf_gets_a_tcp_site_and_tracks(tmp_path):
    path = _menagerie_style(tmp_path)
    robot = load_robot(path)
    assert robot.mjcf_model.find("site", "tcp").pos.tolist() == [0.0, 0.0, TCP_OFFSET]
    layout = PickingLayout()
    X, via = layout.scripted_path(40)
    result = sim.track(X, layout=layout, via_nodes=via, duration=5.0, settings=sim.RolloutSettings(robot=path))
    assert result.success and result.report["robot_model"] == str(path)
    m = result.scene.model
    assert m.body_gravcomp[m.body("panda/link4").id] == 1.0
    assert m.body_gravcomp[m.body("panda/hand").id] == 1.0
    assert robot.spec.hold_actuators == ("actuator8",)
    assert result.scene.data.ctrl[m.actuator("panda/actuator8").id] == 0.0  # gripper closed


def test_bad_robot_files_are_refused(tmp_path):
    with pytest.raises(RobotModelError, match="does not exist"):
        load_robot(tmp_path / "nothing.xml")
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body name='x'>")
    with pytest.raises(RobotModelError, match="cannot load robot MJCF .*MuJoCo says XML parse error"):
        load_robot(broken)
    armless = tmp_path / "armless.xml"
    armless.write_text("<mujoco><worldbody><body name='hand'><joint name='j'/><geom size='0.1'/></body>"
                       "</worldbody></mujoco>")
    with pytest.raises(RobotModelError, match="joint1..joint7"):
        load_robot(armless)


def test_an_installed_sim_finds_its_mjcf_through_the_package(tmp_path):
    # What the wheel installs: setuptools' build_py lays the packages out from pyproject
    # (assets/ becomes sim/assets/), and sim, imported from there, finds the MJCF in it.
    site = tmp_path / "site"
    build = "import setuptools, sys; sys.argv = ['setup.py', '-q', 'build_py', '--build-lib', sys.argv[1]]; " \
            "setuptools.setup()"
    subprocess.run([sys.executable, "-c", build, str(site)], cwd=ROOT, check=True, capture_output=True,
                   timeout=240)
    assert (site / "sim" / "assets" / "panda.xml").is_file()
    code = "from sim.robot.assets import asset_path; print(asset_path('panda.xml'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=tmp_path, env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"}, timeout=120)
    assert Path(out.stdout.strip()) == site / "sim" / "assets" / "panda.xml"
