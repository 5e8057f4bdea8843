"""Task predicates: paths that do the task succeed, paths that miss a prop fail."""

from __future__ import annotations

import numpy as np

import sim
from sim.skills import PickingLayout, PressingLayout, PushingLayout

DURATION = 5.0  # the scripted paths within Franka's joint accelerations (picking at 3 s asked 2.1x)


def _track(layout, X, via):
    return sim.track(X, layout=layout, via_nodes=via, duration=DURATION)


def test_picking_path_through_both_magnets_succeeds():
    layout = PickingLayout()
    X, via = layout.scripted_path(50)
    rep = _track(layout, X, via).report
    assert rep["success"] is True
    assert [v["hit"] for v in rep["via_points"]] == [True, True]
    assert [m["captured"] for m in rep["task"]["magnets"]] == [True, True]
    assert all(m["lift_m"] >= 0.01 for m in rep["task"]["magnets"])
    # Captured magnets ride with the tool to the place point.
    final = np.array([m["final_position_m"] for m in rep["task"]["magnets"]])
    assert np.all(np.linalg.norm(final[:, :2] - np.asarray(layout.place)[:2], axis=1) < 0.05)


def test_picking_path_that_misses_a_magnet_fails():
    layout = PickingLayout()
    X, via = layout.scripted_path(50)
    X = X.copy()
    X[via[0] - 3: via[0] + 4, 2] += 0.05  # pass 5 cm above the first magnet
    rep = _track(layout, X, via).report
    assert rep["success"] is False
    assert [v["hit"] for v in rep["via_points"]] == [False, True]
    assert rep["via_points"][0]["min_distance_m"] > 0.03
    assert [m["captured"] for m in rep["task"]["magnets"]] == [False, True]


def test_picking_hovering_within_the_via_tolerance_does_not_capture():
    # 12 mm above the magnet is a via hit with a 2 cm tolerance, but does not touch it.
    layout = PickingLayout()
    X, via = layout.scripted_path(50)
    X = X.copy()
    X[via[0] - 1: via[0] + 2, 2] += 0.012
    rep = sim.track(X, layout=layout, via_nodes=via, duration=DURATION,
                    settings=sim.RolloutSettings().with_via_tolerance(0.02)).report
    assert rep["via_points"][0]["hit"] is True
    assert rep["task"]["magnets"][0]["captured"] is False
    assert rep["success"] is False


def test_picking_capture_without_lifting_fails():
    layout = PickingLayout()
    X, via = layout.scripted_path(50)
    X = X.copy()
    m1 = np.asarray(layout.magnets[1])
    X[via[1]:] = m1  # stay on the second magnet to the end
    rep = _track(layout, X, via).report
    assert rep["task"]["magnets"][1]["captured"] is True
    assert rep["task"]["magnets"][1]["lifted"] is False
    assert rep["success"] is False


def test_pressing_both_pegs_succeeds_and_a_shallow_press_fails():
    layout = PressingLayout()
    X, via = layout.scripted_path(50)
    good = _track(layout, X, via).report
    assert good["success"] is True
    assert all(p["pressed_fraction"] >= 0.9 for p in good["task"]["pegs"])

    shallow = X.copy()
    shallow[via[0] - 2: via[0] + 3, 2] = np.maximum(shallow[via[0] - 2: via[0] + 3, 2],
                                                   layout.pegs[0][2] + 0.5 * layout.travel)
    bad = _track(layout, shallow, via).report
    assert bad["success"] is False
    frac = [p["pressed_fraction"] for p in bad["task"]["pegs"]]
    assert frac[0] < 0.7 and frac[1] >= 0.9


def test_pushing_to_the_end_closes_the_lid_and_stopping_short_fails():
    layout = PushingLayout()
    X, via = layout.scripted_path(50)
    good = _track(layout, X, via).report
    assert good["success"] is True and good["task"]["lid_gap_m"] <= 0.01

    short = X.copy()
    y_stop = layout.push_end[1] - 0.03
    short[:, 1] = np.minimum(short[:, 1], y_stop)
    bad = _track(layout, short, via).report
    assert bad["success"] is False
    assert 0.02 < bad["task"]["lid_gap_m"] < 0.04
