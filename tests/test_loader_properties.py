"""Property-based tests of the core's loaders of user files (issue 27): whatever the bytes, a loader
returns what it reads or raises one of mccb's own exceptions -- never numpy's, json's or zipfile's,
never a RecursionError or a MemoryError.

Each loader gets arbitrary bytes, valid files with bytes flipped or cut, and well-formed containers
(zip archives, JSON documents, MATLAB files) with arbitrary content.
"""

from __future__ import annotations

import io
import json
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mccb
from mccb.commands.reproduce import read_targets, targets_to_json
from mccb.datasets import load_rail
from mccb.exceptions import MCCBError
from mccb.files import NpzArchive, read_json, read_npy

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
FOLDER = Path(tempfile.mkdtemp(prefix="mccb-properties-"))


def _file(name: str, data: bytes) -> Path:
    path = FOLDER / name
    path.write_bytes(data)
    return path


def _mutated(data: bytes, flips: list[tuple[int, int]], cut: int | None) -> bytes:
    out = bytearray(data)
    for pos, byte in flips:
        out[pos % len(out)] = byte
    return bytes(out[:cut] if cut is not None else out)


FLIPS = st.lists(st.tuples(st.integers(0, 10**7), st.integers(0, 255)), max_size=6)
CUT = st.none() | st.integers(0, 10**5)


# --------------------------------------------------------------------------- skill files
@pytest.fixture(scope="module")
def skill_bytes() -> bytes:
    t = np.linspace(0, 1, 12)
    D = np.stack([np.c_[t, np.sin(np.pi * t) * (1 + 0.1 * j)] for j in range(3)])
    path = FOLDER / "skill.npz"
    mccb.MCCB(n_components=2, weights="uniform").fit(D).save(path)
    return path.read_bytes()


def _load_skill(data: bytes) -> None:
    path = _file("s.npz", data)
    try:
        model = mccb.MCCB.load(path)
    except MCCBError:
        return
    X = model.reproduce(model.mean_[0], model.mean_[-1])
    assert np.all(np.isfinite(X))


@SETTINGS
@given(flips=FLIPS, cut=CUT)
def test_a_damaged_skill_file_loads_or_is_refused(skill_bytes, flips, cut):
    _load_skill(_mutated(skill_bytes, flips, cut))


ARRAYS = st.one_of(
    st.builds(lambda shape, v: np.full(shape, v), st.lists(st.integers(0, 4), max_size=3).map(tuple),
              st.floats(allow_nan=True, allow_infinity=True) | st.integers(-5, 5)),
    st.builds(lambda s: np.array(s), st.text(max_size=8)),
    st.builds(lambda v: np.array(v, dtype=complex), st.complex_numbers(allow_nan=False, max_magnitude=1e3)),
)
KEYS = st.sampled_from(["format", "format_version", "coordinates", "hyper", "shape", "weights_", "alpha_", "beta_",
                        "weights_spec", "weights_explicit", "via_nodes_", "n_members", "cartesian/mean",
                        "cartesian/covariance", "members/0/shape", "x/operator_shape", "junk", "../etc"])


@SETTINGS
@given(skill_entries=st.dictionaries(KEYS, ARRAYS, max_size=8), keep=st.booleans())
def test_a_skill_archive_of_any_entries_loads_or_is_refused(skill_bytes, skill_entries, keep):
    arrays = dict(np.load(io.BytesIO(skill_bytes))) if keep else {}
    arrays.update(skill_entries)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for key, value in arrays.items():
            entry = io.BytesIO()
            np.save(entry, value)
            z.writestr(key + ".npy", entry.getvalue())
    _load_skill(buf.getvalue())


@SETTINGS
@given(data=st.binary(max_size=2000))
def test_any_bytes_as_a_skill_file_are_refused(data):
    with pytest.raises(MCCBError):
        mccb.MCCB.load(_file("b.npz", data))


# --------------------------------------------------------------------------- targets files
JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
                    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
                    max_leaves=20)
FIELDS = st.fixed_dictionaries({"schema": st.just("mccb.targets/1")}, optional={
    "start": JSON, "goal": JSON, "via": JSON | st.lists(st.fixed_dictionaries({"node": JSON, "point": JSON}), max_size=3),
    "lower": JSON, "upper": JSON, "max_step": JSON})


def _read_targets(data: bytes) -> None:
    try:
        found = read_targets(_file("t.json", data))
    except MCCBError:
        return
    for key in ("start", "goal"):
        if key in found:
            assert all(np.isfinite(found[key]))


@SETTINGS
@given(value=JSON | FIELDS, encoding=st.sampled_from(["utf-8", "utf-16", "utf-32", "latin-1"]))
def test_a_targets_file_of_any_json_is_read_or_refused(value, encoding):
    try:
        data = json.dumps(value).encode(encoding)
    except UnicodeEncodeError:
        return
    _read_targets(data)


@SETTINGS
@given(flips=FLIPS, cut=CUT, depth=st.integers(0, 3000))
def test_a_damaged_targets_file_is_read_or_refused(flips, cut, depth):
    good = json.dumps(targets_to_json([0, 0, 0], [1, 0, 0], {5: [0.5, 0.2, 0.1]}, lower=[-np.inf, 0, 0])).encode()
    _read_targets(b"[" * depth + _mutated(good, flips, cut))


@SETTINGS
@given(data=st.binary(max_size=500))
def test_any_bytes_as_a_json_file_are_read_or_refused(data):
    try:
        read_json(_file("j.json", data), "--limits")
    except MCCBError:
        pass


# --------------------------------------------------------------------------- .npy and .npz arrays
def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


@SETTINGS
@given(array=ARRAYS, flips=FLIPS, cut=CUT)
def test_a_npy_file_is_read_or_refused(array, flips, cut):
    data = _mutated(_npy(array), flips, cut) if flips or cut is not None else _npy(array)
    try:
        X = read_npy(_file("x.npy", data), "trajectory")
    except MCCBError:
        return
    assert X.dtype == float and np.all(np.isfinite(X))


@SETTINGS
@given(entries=st.dictionaries(st.sampled_from(["positions", "times", "junk", "skill"]), ARRAYS, max_size=4),
       flips=FLIPS)
def test_a_npz_archive_is_read_or_refused(entries, flips):
    buf = io.BytesIO()
    np.savez(buf, **entries)
    path = _file("d.npz", _mutated(buf.getvalue(), flips, None) if flips else buf.getvalue())
    try:
        with NpzArchive(path, "--demos d.npz", {"positions", "times", "skill"}) as archive:
            archive.read_all()
    except MCCBError:
        pass


# --------------------------------------------------------------------------- RAIL .mat files
def _demo(pos, time):
    return {"pos": pos, "time": time}


MAT_VALUES = st.one_of(ARRAYS, st.builds(lambda T, seed: np.random.default_rng(seed).normal(size=(3, T)),
                                         st.integers(0, 6), st.integers(0, 9)))


@SETTINGS
@given(demos=st.lists(st.tuples(MAT_VALUES, MAT_VALUES | st.builds(lambda T: np.linspace(0, 2, T), st.integers(0, 6))),
                      max_size=3), as_cell=st.booleans(), flips=FLIPS)
def test_a_rail_file_of_any_content_loads_or_is_refused(demos, as_cell, flips):
    buf = io.BytesIO()
    records = [_demo(p, t) for p, t in demos]
    cell = np.empty((1, len(records)), dtype=object)
    for k, r in enumerate(records):
        cell[0, k] = r
    try:
        scipy.io.savemat(buf, {"demos": cell if as_cell else records} if records else {"other": np.zeros(2)})
    except (ValueError, TypeError):
        return  # not even a .mat file scipy can write
    path = _file("r.mat", _mutated(buf.getvalue(), flips, None) if flips else buf.getvalue())
    try:
        positions, times = load_rail(path, return_time=True)
    except MCCBError:
        return
    assert all(p.ndim == 2 and p.shape[1] == 3 and np.all(np.isfinite(p)) for p in positions)
    assert all(t[-1] - t[0] >= 0.05 for t in times)
