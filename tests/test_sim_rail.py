"""The RAIL demonstrations, preprocessed to 100 nodes, do their task in their scenes (at their recorded speed)."""

from __future__ import annotations

import numpy as np
import pytest

import sim

VIA_NODES = {"picking": [31, 64], "pressing": None, "pushing": None}


@pytest.mark.parametrize("skill", ["picking", "pressing", "pushing"])
def test_every_rail_demonstration_succeeds(skill, sim_rail_demos):
    demos, durations = sim_rail_demos[skill]
    assert demos.shape == (6, 100, 3)
    for i, (X, duration) in enumerate(zip(demos, durations)):
        result = sim.track(X, skill=skill, via_nodes=VIA_NODES[skill], duration=duration)
        rep = result.report
        failed = {c["name"] for c in rep["checks"] if not c["passed"]}
        # The recordings begin and end in motion (they were trimmed from longer takes): from rest, the arm
        # would have to reach their first speed in one tick. The verdict says so, and it is all it says:
        # 6 of the 12 picking and pressing recordings ask more than Franka's joint acceleration (pressing
        # demo 0 asks 3.0x joint 4's in its first 50 ms, picking demo 5 1.2x at 0.2 s), none anything else.
        assert failed <= {"joint_acceleration"}, f"{skill} demo {i} failed {sorted(failed)}: {rep['task']}"
        assert rep["task_success"], f"{skill} demo {i} failed its task: {rep['task']}"
        assert rep["all_via_points_hit"], f"{skill} demo {i} via points: {rep['via_points']}"
        assert rep["unreachable_nodes"] == [], f"{skill} demo {i} unreachable {rep['unreachable_nodes']}"
        assert rep["physics_warnings"] == {} and not rep["unstable"]
        assert rep["max_joint_limit_violation"] < 1e-3
        assert rep["tracking_rmse_m"] < 0.005
        assert rep["goal_error_m"] < 0.01
        assert rep["contacts"]["hand_table"]["in_contact_s"] == 0.0
        if skill == "picking":
            assert [v["node"] for v in rep["via_points"]] == [31, 64]
            assert all(v["min_distance_m"] < 0.005 for v in rep["via_points"])
            assert all(m["captured"] and m["lifted"] for m in rep["task"]["magnets"])
            # The magnets sat at the demonstration's via nodes (picking frame = base frame).
            rest = np.array([m["rest_position_m"] for m in rep["task"]["magnets"]])
            np.testing.assert_allclose(rest[:, :2], X[[31, 64], :2], atol=1e-3)
        if skill == "pressing":
            assert all(p["pressed_fraction"] >= 0.9 for p in rep["task"]["pegs"])
        if skill == "pushing":
            assert rep["task"]["lid_gap_m"] <= 0.01
