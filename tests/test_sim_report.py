"""The report: documented schema, JSON file, reachability and physics warnings."""

from __future__ import annotations

import json

import numpy as np

import sim
from sim.verdict.rollout_report import REQUIRED_KEYS, SCHEMA
from sim.scene.scene import Scene
from sim.skills import PickingLayout
from sim.control.tracker import Tracker, TrackerConfig
from sim.control.trajectory import TimedTrajectory


def test_report_has_the_documented_schema_and_is_plain_json():
    layout = PickingLayout()
    X, via = layout.scripted_path(40)
    result = sim.track(X, layout=layout, via_nodes=via, duration=2.5)
    rep = result.report
    assert set(REQUIRED_KEYS) <= set(rep)
    assert rep["schema"] == SCHEMA and rep["skill"] == "picking"
    assert isinstance(rep["success"], bool) and rep["success"] is result.success
    assert json.loads(json.dumps(rep, allow_nan=False)) == rep  # plain JSON types, nothing lost
    assert len(rep["via_points"]) == 2
    for v, node, target in zip(rep["via_points"], via, layout.via_points()):
        assert set(v) >= {"node", "target", "min_distance_m", "hit", "time_s", "window_s"}
        assert v["node"] == node
        np.testing.assert_allclose(v["target"], target, atol=1e-6)
        lo, hi = v["window_s"]
        assert lo <= v["time_s"] <= hi
        assert v["hit"] == (v["min_distance_m"] <= rep["via_tolerance_m"])
    for key in ("goal_error_m", "start_error_m", "tracking_rmse_m", "max_tracking_error_m",
                "max_joint_limit_violation", "duration_s"):
        assert isinstance(rep[key], float) and rep[key] >= 0.0, key
    assert rep["duration_s"] == 2.5 and rep["n_nodes"] == 40
    assert set(rep["contacts"]) == {"hand_table", "arm_table", "hand_props", "arm_props"}
    for watch in rep["contacts"].values():
        assert set(watch) == {"in_contact_s", "first_contact_time_s", "max_normal_force_n"}
    assert rep["contacts"]["hand_table"]["in_contact_s"] == 0.0
    assert rep["physics_warnings"] == {} and rep["unstable"] is False
    assert rep["layout"]["skill"] == "picking" and len(rep["layout"]["magnets"]) == 2
    assert rep["video"] is None and rep["video_frames"] is None


def test_unreachable_targets_finish_the_rollout_and_are_named():
    layout = PickingLayout()
    X, via = layout.scripted_path(40)
    X = X.copy()
    far = 13
    assert far not in via
    X[far] = [1.25, 0.0, 0.25]  # beyond the Panda's reach
    rep = sim.track(X, layout=layout, via_nodes=via, duration=3.0).report
    assert far in rep["unreachable_nodes"]
    assert set(rep["unreachable_nodes"]) <= set(range(far - 3, far + 4))
    assert rep["max_joint_limit_violation"] < 0.01
    assert np.isfinite(rep["goal_error_m"])


def test_an_unstable_simulation_is_reported():
    # Servo gains far beyond what a 10 ms explicit step can integrate make the arm diverge.
    layout = PickingLayout()
    scene = Scene(layout, timestep=0.01)
    scene.model.opt.integrator = 0  # Euler
    scene.model.actuator_gainprm[scene.index.actuator_ids, 0] *= 2000
    scene.model.actuator_biasprm[scene.index.actuator_ids, 1] *= 2000
    scene.model.actuator_forcerange[scene.index.actuator_ids] *= 1e6
    X, _ = layout.scripted_path(20)
    rollout = Tracker(scene, TrackerConfig(control_dt=0.01)).rollout(TimedTrajectory(X, 1.0))
    assert rollout.unstable
    assert rollout.warnings, "MuJoCo's warnings should be collected"


def test_contact_watches_and_trace_agree_with_a_plain_loop_over_the_contacts():
    """The rollout's contact summaries and the trace's forces (sorted by table lookups) against
    a per-contact loop with set membership, run on the same ticks (pressing: the hand pushes
    the pegs)."""
    import mujoco

    from sim.skills import PressingLayout
    from sim.report.traces import trace_arrays

    layout = PressingLayout()
    scene = Scene(layout)
    idx, m, d = scene.index, scene.model, scene.data
    hand = {int(g) for g in idx.hand_geoms}
    robot = {int(g) for g in idx.arm_geoms} | hand
    table = m.geom("table").id
    props = {g for g in range(m.ngeom) if g not in robot and g not in (table, m.geom("floor").id)
             and (m.geom_contype[g] or m.geom_conaffinity[g])}
    plain = {"ticks": 0, "max": 0.0, "first": None, "props": [], "table": []}
    force = np.zeros(6)

    def loop(k, t, rollout):
        touched, fp, ft = False, 0.0, 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            if c.exclude != 0 or c.dist > 0:
                continue
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in robot or g2 in robot:
                mujoco.mj_contactForce(m, d, i, force)
                f = abs(float(force[0]))
                other = g2 if g1 in robot else g1
                if other == table:
                    ft = max(ft, f)
                elif other in props:
                    fp = max(fp, f)
            if (g1 in hand and g2 in props) or (g2 in hand and g1 in props):
                touched = True
                plain["max"] = max(plain["max"], abs(float(force[0])))
        plain["ticks"] += touched
        if touched and plain["first"] is None:
            plain["first"] = round(t, 4)
        plain["props"].append(fp)
        plain["table"].append(ft)

    X, _ = layout.scripted_path(60)
    tracker = Tracker(scene)
    rollout = tracker.rollout(TimedTrajectory(layout.frame.to_base(X), 3.0), monitor=layout.monitor(scene),
                              on_tick=loop)
    trace = trace_arrays(rollout, layout)
    watch = rollout.contacts["hand_props"]
    assert plain["ticks"] > 0 and max(plain["props"]) > 0  # the check has contacts to compare
    assert watch["in_contact_s"] == round(plain["ticks"] * tracker.config.control_dt, 4)
    assert watch["max_normal_force_n"] == round(plain["max"], 3)
    assert watch["first_contact_time_s"] == plain["first"]
    np.testing.assert_array_equal(trace["force_props"], plain["props"])
    np.testing.assert_array_equal(trace["force_table"], plain["table"])


def test_a_trace_encoded_in_the_worker_is_the_file_save_scene_writes(tmp_path):
    from sim.report.files import save_scene, scene_files
    from sim.report.traces import encode_trace, load_trace

    layout = PickingLayout()
    X, via = layout.scripted_path(60)
    result = sim.track(X, layout=layout, via_nodes=via, duration=3.0, trace=True)
    scene = {"scene": 0, "seed": [0, 0], "table_bound_used": False, "reproduction": X.tolist(), "report": result.report}
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    save_scene(tmp_path / "a", scene, result.trace)  # compressed here
    save_scene(tmp_path / "b", scene, None, trace_npz=encode_trace(result.trace))  # compressed by the worker
    names = scene_files(0)
    a, b = load_trace(tmp_path / "a" / names["trace"]), load_trace(tmp_path / "b" / names["trace"])
    assert sorted(a) == sorted(b) == sorted(result.trace)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        np.testing.assert_array_equal(b[k], result.trace[k])
    assert (tmp_path / "a" / names["json"]).read_text() == (tmp_path / "b" / names["json"]).read_text()


def test_the_trace_force_is_the_largest_over_the_hand_and_the_rest_of_the_arm():
    """force_props / force_table: one robot contact's largest force per tick, whether the hand's or
    another link's (the two contact watches of each, :attr:`sim.control.tracker.Rollout.contact_force`)."""
    from types import SimpleNamespace

    from sim.report.traces import trace_arrays

    P = np.zeros((3, 3))
    rollout = SimpleNamespace(times=np.array([0.0, 0.01, 0.02]), planned=P, achieved=P, duration=0.02, contact_force={
        "hand_props": np.array([1.0, 0.0, 3.0]), "arm_props": np.array([0.0, 2.0, 1.0]),
        "hand_table": np.array([0.0, 4.0, 0.0]), "arm_table": np.array([5.0, 0.0, 0.0])})
    trace = trace_arrays(rollout, PickingLayout())
    np.testing.assert_array_equal(trace["force_props"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(trace["force_table"], [5.0, 4.0, 0.0])
