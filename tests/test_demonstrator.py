"""The sim demonstrator: reproducible, physically recorded demonstrations in the RAIL format."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import mccb
from sim.jobs.demonstrator import Demonstrator, min_jerk
from sim.jobs.demonstrations import embedded_path, load_demonstrations

#: The via nodes the shipped demonstrations were recorded with (the paper's picking nodes;
#: pressing's first press and pushing's descent behind the lid), written out, not derived.
SHIPPED_VIA_NODES = {"picking": [31, 64], "pressing": [45], "pushing": [64]}


def test_min_jerk_starts_and_ends_at_rest():
    tau = np.linspace(0, 1, 1001)
    s = min_jerk(tau)
    assert s[0] == 0.0 and s[-1] == 1.0
    v = np.gradient(s, tau)
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3
    assert np.all(np.diff(s) >= 0)


@pytest.fixture(scope="module")
def two_picking_demos():
    return Demonstrator("picking", n_demos=2, seed=3).demonstrate()


def test_demonstrations_are_reproducible_from_the_seed(two_picking_demos):
    again = Demonstrator("picking", n_demos=2, seed=3).demonstrate()
    for a, b in zip(two_picking_demos.positions, again.positions):
        np.testing.assert_array_equal(a, b)
    other = Demonstrator("picking", n_demos=2, seed=4).demonstrate()
    assert np.max(np.abs(other.positions[0] - two_picking_demos.positions[0])) > 1e-3


def test_demonstrations_touch_the_magnets_at_the_via_nodes(two_picking_demos):
    D = mccb.preprocess(two_picking_demos.positions, n_nodes=100)
    ref_layout = two_picking_demos.layouts[0]
    for node, magnet in zip(SHIPPED_VIA_NODES["picking"], ref_layout.via_points()):
        assert np.linalg.norm(D[0, node] - magnet) < 0.01
    # varied like a person's: the two demonstrations differ by centimetres, not by nothing
    gap = np.max(np.linalg.norm(D[0] - D[1], axis=1))
    assert 0.005 < gap < 0.2


def test_saved_files_round_trip_through_the_loaders(two_picking_demos, tmp_path):
    mat = two_picking_demos.save_mat(tmp_path / "demos.mat")
    loaded = mccb.datasets.load_rail(mat)
    assert len(loaded) == 2 and loaded[0].shape == (1000, 3)
    np.testing.assert_allclose(loaded[1], two_picking_demos.positions[1])
    npz = two_picking_demos.save_npz(tmp_path / "demos.npz")
    for path in (mat, npz):  # read back, and refused for learning: two are too few (load_demonstrations)
        with pytest.raises(ValueError, match="2 demonstration.*at least 3"):
            load_demonstrations("picking", path)
    three = replace(two_picking_demos, positions=[*two_picking_demos.positions, two_picking_demos.positions[0]],
                    times=[*two_picking_demos.times, two_picking_demos.times[0]])
    for path in (three.save_mat(tmp_path / "three.mat"), three.save_npz(tmp_path / "three.npz")):
        data = load_demonstrations("picking", path)
        assert data.via_nodes == [31, 64] and len(data.raw) == 3
        assert data.duration == pytest.approx(8.5)


@pytest.mark.parametrize("skill", ["picking", "pressing", "pushing"])
def test_embedded_demonstrations_ship_with_the_package(skill):
    assert embedded_path(skill).is_file()
    data = load_demonstrations(skill)
    assert len(data.raw) == 6 and all(p.shape == (1000, 3) for p in data.raw)
    assert data.via_nodes == SHIPPED_VIA_NODES[skill]
    assert data.source == "embedded"


def test_bad_configuration_is_rejected():
    with pytest.raises(ValueError, match="n_demos"):
        Demonstrator("picking", n_demos=1)
    with pytest.raises(ValueError, match="timing_jitter"):
        Demonstrator("pushing", timing_jitter=-0.1)
    with pytest.raises(ValueError, match="unknown skill 'juggling'; choose from picking, pressing, pushing"):
        Demonstrator("juggling")


@pytest.mark.parametrize("skill", ["picking", "pressing", "pushing"])
def test_the_embedded_demonstrations_are_what_the_demonstrator_records(skill):
    """The shipped files are not stale: re-recording (seed 0) gives the same paths.

    The paths are what the physics achieved, so they carry MuJoCo's own rounding: between releases
    the contact solver moves them by micrometres (4.7e-6 m on pressing from the version the files were
    recorded with to mujoco 4.2.0). The tolerance, 0.1 mm, is 20 times that drift and 100 times below
    the verdict's via tolerance (1 cm): a changed demonstrator (centimetres) still fails it, an upgrade
    of MuJoCo does not.
    """
    shipped = mccb.datasets.load_rail(embedded_path(skill))
    again = Demonstrator(skill, n_demos=2, seed=0).demonstrate()
    for a, b in zip(again.positions, shipped[:2]):
        np.testing.assert_allclose(a, b, atol=1e-4, rtol=0)
