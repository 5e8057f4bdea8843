"""The GMM size by leave-one-out cross-validation (mccb.components), the default's n_components="auto":
the chosen K has the least held-out error, the members are those of that K, the lift after the first
pick survives, an executor gives the same model, bad sizes are rejected."""

from __future__ import annotations

import numpy as np
import pytest

import mccb
from mccb.components import COMPONENT_CANDIDATES, FALLBACK_COMPONENTS
from mccb.parallel import LocalExecutor

VIA = [31, 64]
#: A new picking scene (RAIL frame, m): the first magnet 3 cm further and 5 cm to the right of
#: where the recordings picked it, at the same height (sim scene 0 of `mccb benchmark sim --source rail`).
SCENE = {"start": [0.5290, -0.1786, 0.3377], "goal": [0.6471, 0.2216, 0.1649],
         "via": {31: [0.7721, -0.0905, 0.1688], 64: [0.6458, 0.0515, 0.0817]}}


@pytest.fixture(scope="module")
def auto(picking_demos):
    model = mccb.MCCB().fit(picking_demos, via_nodes=VIA)  # the default: n_components="auto", the ensemble
    assert model.component_search_ is not None
    return model


def _held_out(D, j, K):
    """Demonstration j's SSE under the paper's MCCB fitted at K without it, through the public API."""
    model = mccb.MCCB(n_components=K, weights="paper").fit(np.delete(D, j, axis=0), via_nodes=VIA)
    X = model.reproduce(D[j, 0], D[j, -1], {k: D[j, k] for k in VIA})
    return float(np.sum((X - D[j]) ** 2))


def test_the_chosen_size_has_the_least_held_out_error(picking_demos, auto):
    search = auto.component_search_
    assert search.candidates == COMPONENT_CANDIDATES
    assert search.chosen == search.candidates[int(np.argmin(search.errors))] == auto.n_components_
    assert len(auto.members_) == len(picking_demos)
    assert {m.n_components_ for m in auto.members_} == {search.chosen}
    N = len(picking_demos)
    for K in (search.chosen, FALLBACK_COMPONENTS):  # the criterion, recomputed by hand for two sizes
        expected = np.mean([_held_out(picking_demos, j, K) for j in range(N)])
        assert search.errors[search.candidates.index(K)] == pytest.approx(expected, rel=1e-12)
    # the model's own encoding is the paper's MCCB at the chosen size on all the demonstrations
    paper = mccb.MCCB(n_components=search.chosen, weights="paper").fit(picking_demos, via_nodes=VIA)
    np.testing.assert_array_equal(auto.alpha_, paper.alpha_)
    np.testing.assert_array_equal(auto.with_weights("paper").reproduce(**SCENE), paper.reproduce(**SCENE))


def test_the_lift_after_the_first_pick_survives_a_moved_magnet(rail_picking_demos):
    """The recordings rise 2.0 to 3.2 cm above the first magnet after picking it (the sim's picking
    task asks for 1 cm). At the paper protocol's K = 5 the Laplacian GMR smooths that rise away and
    the reproduction rises under 1 cm; the cross-validated K keeps it."""
    picking_demos = rail_picking_demos  # the paper's recordings: their rise is what this is about
    auto = mccb.MCCB().fit(picking_demos, via_nodes=VIA)
    rise = picking_demos[:, 31:, 2].max(axis=1) - picking_demos[:, 31, 2]
    assert rise.min() > 0.02
    z = auto.reproduce(**SCENE)[:, 2]
    assert z[31:].max() - z[31] > 0.015
    at_five = mccb.MCCB(n_components=5).fit(picking_demos, via_nodes=VIA).reproduce(**SCENE)[:, 2]
    assert at_five[31:].max() - at_five[31] < 0.01


def test_an_executor_fits_the_same_model(picking_demos, auto):
    with LocalExecutor(2) as pool:
        again = mccb.MCCB().fit(picking_demos, via_nodes=VIA, executor=pool)
    np.testing.assert_array_equal(again.component_search_.errors, auto.component_search_.errors)
    np.testing.assert_array_equal(again.reproduce(**SCENE), auto.reproduce(**SCENE))


def test_a_list_of_sizes_with_a_fixed_weighting(picking_demos):
    model = mccb.MCCB(n_components=[4, 6], weights="uniform").fit(picking_demos, via_nodes=VIA)
    K = model.component_search_.chosen
    assert K in (4, 6) and model.members_ == []  # one model: fixed weights are no ensemble
    same = mccb.MCCB(n_components=K, weights="uniform").fit(picking_demos, via_nodes=VIA)
    np.testing.assert_array_equal(model.reproduce(**SCENE), same.reproduce(**SCENE))


def test_saved_and_loaded_at_the_chosen_size(tmp_path, auto):
    auto.save(tmp_path / "skill.npz")
    loaded = mccb.MCCB.load(tmp_path / "skill.npz")
    assert loaded.n_components == loaded.n_components_ == auto.n_components_
    assert len(loaded.members_) == len(auto.members_)
    np.testing.assert_array_equal(loaded.reproduce(**SCENE), auto.reproduce(**SCENE))


def test_few_demonstrations_use_the_paper_protocols_size(picking_demos):
    model = mccb.MCCB().fit(picking_demos[:4], via_nodes=VIA)
    assert model.n_components_ == FALLBACK_COMPONENTS and model.component_search_ is None
    with pytest.raises(mccb.InvalidInputError, match="at least 5"):
        mccb.MCCB(n_components=[4, 6]).fit(picking_demos[:4], via_nodes=VIA)


@pytest.mark.parametrize("bad", ["bogus", [], [0, 3], [3, 3], 2.5, True, [4, "x"], 0])
def test_bad_sizes_are_rejected(picking_demos, bad):
    with pytest.raises(mccb.InvalidInputError, match="n_components"):
        mccb.MCCB(n_components=bad).fit(picking_demos, via_nodes=VIA)


def test_sizes_past_the_nodes_are_refused_or_left_out():
    t = np.linspace(0.0, 1.0, 7)
    D = np.stack([np.c_[t, np.sin(np.pi * t) * (1 + 0.1 * j)] for j in range(5)])
    with pytest.raises(mccb.InvalidInputError, match="too few"):
        mccb.MCCB(n_components=[4, 7]).fit(D)
    model = mccb.MCCB().fit(D)  # "auto" tries only the sizes under 7 nodes
    assert model.component_search_.candidates == (4, 5, 6)


def test_long_demonstrations_choose_on_a_subsample_and_fit_the_members_whole(picking_demos):
    raw = [np.asarray(d) for d in picking_demos[:5]]
    D = mccb.preprocess(raw, n_nodes=400)
    via = [124, 256]
    model = mccb.MCCB(n_components=[4, 6]).fit(D, via_nodes=via)
    search = model.component_search_
    keep = mccb.components.selection_nodes(400, [0, *via, 399])
    assert search.n_nodes == len(keep) <= mccb.components.SELECTION_NODES and set(via) <= set(keep.tolist())
    # the errors are those of the subsample's own leave-one-out models ...
    Ds = D[:, keep]
    short = mccb.MCCB(n_components=search.candidates, weights="ensemble").fit(Ds, via_nodes=np.searchsorted(keep, via))
    np.testing.assert_array_equal(short.component_search_.errors, search.errors)
    # ... and the members are the paper's MCCB at the chosen size on the whole demonstrations
    assert model.n_nodes_ == 400 and all(m.n_nodes_ == 400 for m in model.members_)
    j, K = 3, search.chosen
    member = mccb.MCCB(n_components=K, weights="paper").fit(np.delete(D, j, axis=0), via_nodes=via)
    points = (D[j, 0], D[j, -1], {k: D[j, k] for k in via})
    np.testing.assert_array_equal(model.members_[j].reproduce(*points), member.reproduce(*points))
