"""Robots nobody here prepared (issue 25): Menagerie-convention Panda and FR3, an <include> model, a hand
mounted inside the wrist, an arm that is not a Franka; the tool centre found at the fingertips; the
robot in the verdict (self-collision, acceleration, jerk, rest) with the robot's own limits."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

import sim
from mccb.cli import main
from robot_models import MENAGERIE_TIP, included_panda, menagerie_fr3, menagerie_panda, other_arm
from sim.exceptions import RobotModelError
from sim.robot.collision import PENETRATION_TOLERANCE
from sim.robot.franka import FR3, PANDA
from sim.robot.model import load_robot
from sim.scene.scene import Scene
from sim.skills import PickingLayout, PressingLayout
from sim.verdict.checks import format_failed
from sim.verdict.motion import commanded_motion


def _track(robot, layout=None, duration=4.5, nodes=60):
    layout = layout or PressingLayout()
    X, via = layout.scripted_path(nodes)
    return sim.track(X, layout=layout, via_nodes=via, duration=duration, settings=sim.RolloutSettings(robot=robot))


def test_the_tool_centre_is_found_at_menageries_fingertip_pads_and_pressing_passes(tmp_path):
    path = menagerie_panda(tmp_path / "franka_emika_panda")
    robot = load_robot(f"menagerie:{path}")
    assert robot.spec.tcp_placed == "at the fingertip pads"
    assert robot.spec.tcp_from_flange_m == pytest.approx(MENAGERIE_TIP, abs=1e-9)  # 0.1114, not Franka's 0.1034
    assert robot.check.tcp_between_fingers and robot.check.tool_angle_deg < 1.0
    result = _track(f"menagerie:{path}")
    assert result.success, format_failed(result.report)
    assert result.report["robot_check"]["tcp_from_flange_m"] == pytest.approx(0.1114)


def test_menageries_fr3_runs_without_an_adapter_file_with_the_fr3s_limits(tmp_path, capsys):
    path = menagerie_fr3(tmp_path / "franka_fr3")
    robot = load_robot(f"menagerie:{path}")
    assert robot.adapter.name == "menagerie-fr3" and robot.spec.limits == FR3
    assert robot.spec.hand_body == "panda_hand/hand"  # Menagerie's hand.xml beside it, mounted at the site
    assert robot.spec.tcp_from_flange_m == pytest.approx(MENAGERIE_TIP, abs=1e-9)
    X, via = PickingLayout().scripted_path(60)
    np.save(tmp_path / "x.npy", X)
    out = tmp_path / "r.json"
    code = main(["sim", "track", str(tmp_path / "x.npy"), "--skill", "picking", "--via-nodes",
                 ",".join(map(str, via)), "--duration", "5", "--report", str(out), "--robot", f"menagerie:{path}"])
    report = json.loads(out.read_text())
    assert code == 0, format_failed(report)
    assert report["robot"] == "menagerie-fr3" and report["robot_check"]["arm"] == "fr3"
    assert "control-parameters-joint-fr3.csv" in report["robot_check"]["limits_source"]


def test_an_fr3_without_a_hand_file_gets_the_embedded_hand(tmp_path):
    path = menagerie_fr3(tmp_path / "alone", hand=False)
    robot = load_robot(path)
    assert robot.adapter.hand_xml.endswith("franka_hand.xml")
    assert robot.spec.tcp_from_flange_m == pytest.approx(0.1034, abs=1e-9)  # the embedded pads' tips


def test_the_embedded_fr3_has_the_pandas_kinematics_and_the_fr3s_limits():
    panda, fr3 = Scene(None), Scene(None, robot="fr3")
    np.testing.assert_allclose(fr3.tcp_position(), panda.tcp_position(), atol=1e-12)
    np.testing.assert_allclose(fr3.index.joint_ranges, np.c_[FR3.q_min, FR3.q_max])
    assert fr3.robot.spec.velocity_limits == FR3.velocity and panda.robot.spec.limits == PANDA


def test_a_hand_mounted_inside_the_wrist_never_passes(tmp_path, capsys):
    """The issue's adapter mistake: the FR3's hand at link7's origin, 0.107 m inside the wrist."""
    path = menagerie_fr3(tmp_path / "franka_fr3")
    adapter = tmp_path / "wrist.json"
    adapter.write_text(json.dumps({"xml": str(path), "arm": "fr3", "arm_joints": [f"fr3_joint{i}" for i in range(1, 8)],
                                   "base_body": "fr3_link0", "flange_body": "fr3_link7", "hand_xml": "franka_fr3/hand.xml"}))
    with pytest.raises(RobotModelError, match=r"home pose the geoms of .* penetrate each other by .* mm"):
        load_robot(adapter)
    X, via = PickingLayout().scripted_path(40)
    np.save(tmp_path / "x.npy", X)
    assert main(["sim", "track", str(tmp_path / "x.npy"), "--skill", "picking", "--via-nodes",
                 ",".join(map(str, via)), "--robot", str(adapter)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mccb sim track: error: ") and "collides with itself" in err[0]


def test_a_model_with_includes_and_one_meshdir_loads_and_tracks(tmp_path):
    path = included_panda(tmp_path / "kitchen")
    scene = Scene(None, robot=f"menagerie:{path}")
    assert scene.model.nmesh == 1 and scene.robot.spec.tcp_from_flange_m == pytest.approx(MENAGERIE_TIP, abs=1e-9)
    result = _track(f"menagerie:{path}", layout=PickingLayout())
    assert result.success, format_failed(result.report)


def test_a_robots_compiler_settings_never_reach_the_props(tmp_path):
    """metaworld's Sawyer: its <compiler inertiagrouprange> took the props' mass away."""
    text = menagerie_panda(tmp_path / "p").read_text().replace(
        '<compiler angle="radian" autolimits="true" />', '<compiler angle="radian" autolimits="true" '
        'inertiagrouprange="0 0" boundmass="0.01"/>')
    assert "inertiagrouprange" in text
    path = tmp_path / "grouped.xml"
    path.write_text(text)
    plain, grouped = Scene(PickingLayout()), Scene(PickingLayout(), robot=f"menagerie:{path}")
    for name in ("magnet_0/", "block_1/"):
        body = [b for b in range(plain.model.nbody) if plain.model.body(b).name.startswith(name)][0]
        assert grouped.model.body(plain.model.body(body).name).mass == pytest.approx(plain.model.body_mass[body])
    alone = mujoco.MjModel.from_xml_path(str(path))  # the robot keeps what its own compiler made of it
    np.testing.assert_allclose(grouped.model.body("panda/link4").mass, alone.body("link4").mass)


def test_a_robot_written_in_degrees_is_read_in_degrees(tmp_path):
    text = menagerie_panda(tmp_path / "p").read_text()
    text = text.replace('<compiler angle="radian" autolimits="true" />', '<compiler angle="degree" autolimits="true"/>')
    text = text.replace('range="-3.0718 -0.0698"', f'range="{np.degrees(-3.0718)} {np.degrees(-0.0698)}"')
    text = text.replace('range="-1.7628 1.7628"', f'range="{np.degrees(-1.7628)} {np.degrees(1.7628)}"')
    text = text.replace('range="-0.0175 3.7525"', f'range="{np.degrees(-0.0175)} {np.degrees(3.7525)}"')
    text = text.replace('range="-2.8973 2.8973"', f'range="{np.degrees(-2.8973)} {np.degrees(2.8973)}"')
    path = tmp_path / "degrees.xml"
    path.write_text(text)
    scene = Scene(None, robot=f"menagerie:{path}")
    np.testing.assert_allclose(scene.index.joint_ranges, np.c_[PANDA.q_min, PANDA.q_max], atol=1e-9)


def test_an_arm_that_is_not_a_franka_is_refused_or_runs_on_its_own_limits(tmp_path, capsys):
    path = other_arm(tmp_path)
    names = [f"j{i}" for i in range(1, 8)]
    adapter = tmp_path / "arm.json"
    adapter.write_text(json.dumps({"xml": str(path), "arm_joints": names}))
    with pytest.raises(RobotModelError, match=r"is not a Franka arm: the link offset of joint 3 is 0.4000 m, "
                                              r"a Franka's 0.3160 m.*\"arm\": null"):
        load_robot(adapter)
    adapter.write_text(json.dumps({"xml": str(path), "arm_joints": names, "arm": None}))
    with pytest.raises(RobotModelError, match="not a Franka.*lacks velocity_limits, acceleration_limits, "
                                              "jerk_limits, home"):
        load_robot(adapter)
    own = {"velocity_limits": [1.5] * 7, "acceleration_limits": [6.0] * 7, "jerk_limits": [3000.0] * 7,
           "home": [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.785]}
    adapter.write_text(json.dumps({"xml": str(path), "arm_joints": names, "arm": None, **own}))
    robot = load_robot(adapter)
    assert robot.spec.limits.velocity == (1.5,) * 7 and robot.spec.home == tuple(own["home"])
    X, via = PressingLayout().scripted_path(40)
    np.save(tmp_path / "x.npy", X)
    code = main(["sim", "track", str(tmp_path / "x.npy"), "--skill", "pressing", "--via-nodes", str(via[0]),
                 "--duration", "2", "--robot", str(adapter)])
    assert code in (0, 1)  # a verdict, never a traceback
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("extra, match", [
    ('<body name="mocap" mocap="true"><geom size="0.01" contype="0" conaffinity="0"/></body>',
     r"has a mocap body \('mocap'\)"),
    ('<body name="loose"><freejoint name="float"/><geom size="0.01"/></body>', r"has a free joint \('float'\)"),
])
def test_mocap_bodies_and_free_joints_are_refused_by_name(tmp_path, extra, match):
    path = other_arm(tmp_path, extra)
    with pytest.raises(RobotModelError, match=match):
        load_robot(json_adapter(tmp_path, path))


def json_adapter(folder, path):
    adapter = folder / "a.json"
    adapter.write_text(json.dumps({"xml": str(path), "arm_joints": [f"j{i}" for i in range(1, 8)], "arm": None,
                                   "velocity_limits": [1.0] * 7, "acceleration_limits": [5.0] * 7,
                                   "jerk_limits": [1000.0] * 7, "home": [0, -0.6, 0, -2.2, 0, 1.6, 0.785]}))
    return adapter


def test_a_home_pose_that_points_the_tool_sideways_is_refused(tmp_path):
    """The Kitchen Panda's joints 6-7 have another zero: Franka's ready pose points its tool sideways (here joint 6 a quarter turn on)."""
    adapter = tmp_path / "sideways.json"
    adapter.write_text(json.dumps({"xml": str(menagerie_panda(tmp_path / "p")),
                                   "home": [0.0, -0.785, 0.0, -2.356, 0.0, 3.1416, 0.785]}))
    with pytest.raises(RobotModelError, match=r"tool points 90.0 deg away from straight down"):
        load_robot(adapter)


def test_self_collision_agrees_with_mujocos_geom_distances():
    """A folded pose: the checker's deepest overlap is the deepest signed distance of the same pairs."""
    robot = load_robot()
    checker = robot.self_collision
    q = np.array([0.0, 1.7, 0.0, -3.0, 0.0, 3.7, 0.0])
    depth, pair = checker.deepest(q)
    assert pair is not None and depth > PENETRATION_TOLERANCE
    m, d = checker.model, checker.data  # left at q by deepest()
    b1, b2 = m.body(pair[0]).id, m.body(pair[1]).id
    g1s, g2s = np.flatnonzero(m.geom_bodyid == b1), np.flatnonzero(m.geom_bodyid == b2)
    dist = min(mujoco.mj_geomDistance(m, d, int(g1), int(g2), 0.1, None) for g1 in g1s for g2 in g2s)
    assert depth == pytest.approx(-dist, abs=2e-4)
    assert checker.deepest(robot.spec.home) == (0.0, None)


def test_commanded_acceleration_and_jerk_agree_with_a_closed_form():
    """qd(t) = c (1 - cos w t) over one period (at rest, unaccelerated, at both ends): the differences
    of the sampled velocity approach the largest acceleration c w and jerk c w^2."""
    c, w = 0.3, 4.0
    dt = 2 * np.pi / w / 1600
    t = np.arange(1, 1600) * dt
    qd = np.zeros((len(t), 7))
    qd[:, 2] = c * (1 - np.cos(w * t))
    fig = commanded_motion(qd, dt, [2.4] * 7, [4.8] * 7, [1.0] * 7)
    assert fig["max_joint_acceleration_rad_s2"][2] == pytest.approx(c * w, rel=1e-3)
    assert fig["max_joint_jerk_rad_s3"][2] == pytest.approx(c * w ** 2, rel=1e-2)
    assert fig["max_joint_acceleration_ratio"] == pytest.approx(c * w / 2.4, rel=1e-3)
    assert fig["rest_ratio"] < 0.01


def test_a_faster_duration_crosses_the_acceleration_limit(tmp_path, capsys):
    X, via = PressingLayout().scripted_path(60)
    np.save(tmp_path / "x.npy", X)
    out = tmp_path / "r.json"
    assert main(["sim", "track", str(tmp_path / "x.npy"), "--skill", "pressing", "--via-nodes", str(via[0]),
                 "--duration", "0.8", "--robot", "fr3", "--report", str(out)]) == 1
    report = json.loads(out.read_text())
    failed = {c["name"] for c in report["checks"] if not c["passed"]}
    assert "joint_acceleration" in failed
    assert report["commanded_motion"]["max_joint_acceleration_ratio"] > 1.0
