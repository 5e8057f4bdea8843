"""Exit 0 only with sound output; sizes checked before memory is allocated (issue 27).

The fuzzing round's cases, each as a user meets it: a skill file with a forged or degenerate
entry, targets that overflow, a model changed after fit, complex or ragged input, a header
that claims a billion rows, a pool asked for a thousand workers.
"""

from __future__ import annotations

import io
import json
import os
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import scipy.io

import mccb
from mccb.cli import main
from mccb.exceptions import InvalidInputError, ModelFileError, SolverError
from mccb.files import read_npy
from mccb.parallel import LocalExecutor


@pytest.fixture(scope="module")
def fitted():
    t = np.linspace(0, 1, 30)
    D = np.stack([np.c_[t, np.sin(np.pi * t) * (1 + 0.1 * j), t ** 2] for j in range(3)])
    return D, mccb.MCCB(n_components=3, weights="uniform").fit(D)


def _saved(tmp_path: Path, arrays: dict, name: str = "s.npz") -> Path:
    np.savez(tmp_path / name, **arrays)
    return tmp_path / name


def _cli(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    return code, err


def test_an_unknown_entry_is_refused_unread_however_large_it_claims_to_be(fitted, tmp_path):
    path = tmp_path / "s.npz"
    fitted[1].save(path)
    with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED) as z, z.open("extra.npy", "w", force_zip64=True) as fh:
        buf = io.BytesIO()
        np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": (32 * 2**20,)})
        fh.write(buf.getvalue())
        for _ in range(256):  # 256 MiB of zeros, a few hundred KiB compressed
            fh.write(bytes(2**20))
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError, match=r"does not have \('extra'\); refused unread"):
        mccb.MCCB.load(path)
    assert time.perf_counter() - t0 < 1.0  # nothing was inflated


def test_a_forged_header_allocates_nothing(fitted, tmp_path):
    arrays = fitted[1].to_arrays()
    arrays["cartesian/mean"] = np.zeros((30 * 1000, 3))  # 1000 times the rows its model of 30 nodes has
    with pytest.raises(ModelFileError, match=r"'cartesian/mean' has shape \(30000, 3\), more than a model of its size"):
        mccb.MCCB.load(_saved(tmp_path, arrays))


@pytest.mark.parametrize("field, change, needle", [
    ("weights_", lambda a: np.full_like(a, 1e308), "field 'weights_' is degenerate"),
    ("cartesian/covariance", lambda a: a * 1e-300, "field 'cartesian/covariance' is degenerate"),
])
def test_a_degenerate_model_is_refused_naming_the_field(fitted, tmp_path, field, change, needle, capsys):
    arrays = fitted[1].to_arrays()
    arrays[field] = change(arrays[field])
    path = _saved(tmp_path, arrays)
    with pytest.raises(ModelFileError, match=needle):
        mccb.MCCB.load(path)
    code, err = _cli(capsys, "reproduce", path, "--start", "0,0,0", "--goal", "1,0,1", "--out", tmp_path / "t.npy")
    assert code == 2 and needle in err and not (tmp_path / "t.npy").exists()


@pytest.mark.parametrize("make, what", [
    (lambda p: scipy.io.savemat(p, {"demos": np.zeros(3)}), "it is a MATLAB .mat file"),
    (lambda p: p.write_text("0.1 0.2 0.3\n"), "it is a text file"),
])
def test_a_mat_or_text_file_given_as_a_skill_is_named_as_such(tmp_path, make, what, capsys):
    path = tmp_path / "skill.npz"
    make(path)
    code, err = _cli(capsys, "reproduce", path, "--start", "0,0,0", "--goal", "1,0,1", "--out", tmp_path / "t.npy")
    assert code == 2 and what in err and "pickle" not in err, err


@pytest.mark.parametrize("extra, needle", [
    (["--start", "1e300,0,0", "--goal", "-1e300,0,0"], "start: a value of magnitude 1e+300 is beyond"),
    (["--start", "0,0,0", "--goal", "1,0,1", "--max-step", "1e308"], "max_step 1e+308 is larger than mccb computes"),
    (["--start", "0,0,0", "--goal", "1,0,1", "--lower", "-1e308,-1e308,-1e308"], "lower bound 1e+308 is larger"),
])
def test_overflowing_targets_exit_2_and_write_nothing(fitted, tmp_path, extra, needle, capsys):
    skill = tmp_path / "s.npz"
    fitted[1].save(skill)
    code, err = _cli(capsys, "reproduce", skill, *extra, "--out", tmp_path / "t.npy")
    assert code == 2 and err.startswith("mccb reproduce: error:") and needle in err, err
    assert not (tmp_path / "t.npy").exists()


def test_targets_files_deeply_nested_or_in_utf16_are_handled(fitted, tmp_path, capsys):
    skill, out = tmp_path / "s.npz", tmp_path / "t.npy"
    fitted[1].save(skill)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000)
    code, err = _cli(capsys, "reproduce", skill, "--targets", deep, "--out", out)
    assert code == 2 and "nests lists or objects 100000 levels deep" in err
    utf16 = tmp_path / "u.json"
    utf16.write_bytes(json.dumps({"schema": "mccb.targets/1", "start": [0, 0, 0], "goal": [1, 0, 1]}).encode("utf-16"))
    code, err = _cli(capsys, "reproduce", skill, "--targets", utf16, "--out", out)
    assert code == 0 and np.all(np.isfinite(np.load(out)))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": "mccb.targets/1", "start": [0, 0, "x"], "goal": [1, 0, 1]}))
    code, err = _cli(capsys, "reproduce", skill, "--targets", bad, "--out", tmp_path / "u.npy", "--force")
    assert code == 2 and "field 'start[2]' must be a finite number, got 'x'" in err


def test_the_api_refuses_overflow_and_complex_input(fitted):
    D, model = fitted
    with pytest.raises(InvalidInputError, match="magnitude 1.2e\\+300 is beyond"):
        mccb.MCCB(n_components=3, weights="uniform").fit(D * 1e300)
    with pytest.raises(InvalidInputError, match="complex numbers"):
        mccb.MCCB(n_components=3, weights="uniform").fit(D + 1j)
    with pytest.raises(InvalidInputError, match="complex numbers"):
        model.reproduce([0, 0, 1j], [1, 0, 1])
    with pytest.raises(InvalidInputError, match="ragged list"):
        mccb.preprocess([[[0, 0], [1, 1]], [[0, 0], [1]]], n_nodes=10)
    with pytest.raises(InvalidInputError, match="n_nodes = 1000000 is more than the 100000"):
        mccb.preprocess(list(D), n_nodes=10**6)


def test_a_non_finite_reproduction_is_never_returned(fitted):
    _, model = fitted
    broken = mccb.MCCB(n_components=3, weights="uniform").fit(fitted[0])
    broken.weights_ = np.array([np.inf, 1.0, 1.0])  # as a model whose weights overflowed would be
    broken._init_solvers()
    with pytest.raises((SolverError, InvalidInputError), match="NaN or inf"):
        broken.reproduce([0, 0, 0], [1, 0, 1])


def test_a_model_changed_after_fit_is_not_saved_as_what_it_is_not(fitted, tmp_path):
    D, _ = fitted
    model = mccb.MCCB(n_components=3, weights="uniform").fit(D)
    model.set_params(weights="cartesian")
    with pytest.raises(InvalidInputError, match="weights was changed after fit \\('uniform' -> 'cartesian'\\)"):
        model.save(tmp_path / "s.npz")
    assert not (tmp_path / "s.npz").exists()
    model.set_params(weights="uniform")
    model.save(tmp_path / "s.npz")  # set back: saved
    assert str(np.load(tmp_path / "s.npz")["weights_spec"]) == "uniform"


def test_a_random_state_object_is_refused_before_the_fit(fitted):
    with pytest.raises(InvalidInputError, match="random_state must be an integer"):
        mccb.MCCB(n_components=3, random_state=np.random.RandomState(0)).fit(fitted[0])


def test_a_npy_header_claiming_a_billion_rows_is_refused_before_reading(tmp_path):
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": (10**9, 3)})
    path = tmp_path / "t.npy"
    path.write_bytes(buf.getvalue() + bytes(800))
    with pytest.raises(InvalidInputError, match=r"states a \(1000000000, 3\) array .* but the file holds 800 bytes"):
        read_npy(path, "trajectory")
    np.save(tmp_path / "c.npy", np.zeros((4, 3)) + 1j)
    with pytest.raises(InvalidInputError, match="complex numbers"):
        read_npy(tmp_path / "c.npy", "trajectory")


def test_a_pool_starts_no_more_processes_than_tasks():
    t0 = time.perf_counter()
    with LocalExecutor(1000) as ex:
        pids = ex.map(_pid, range(3))
    assert len(set(pids)) <= 3 and time.perf_counter() - t0 < 10


def _pid(_: int) -> int:
    time.sleep(0.2)
    return os.getpid()


def _rail_file(path: Path, n_demos: int, duration: float) -> Path:
    cell = np.empty((1, n_demos), dtype=object)
    for k in range(n_demos):
        t = np.linspace(0, duration, 200)
        cell[0, k] = {"pos": np.stack([t, np.sin(t + k), 0.1 * t]), "time": t[None]}
    scipy.io.savemat(path, {"demos": cell})
    return path


def test_a_demonstration_lasting_a_millisecond_is_refused(tmp_path):
    path = _rail_file(tmp_path / "subject_5_picking.mat", 3, 0.00085)
    with pytest.raises(InvalidInputError, match=r"demonstration 1 \(field 'time'\) lasts 0.85 ms, less than the 50 ms"):
        mccb.datasets.load_rail(path, return_time=True)


def test_loo_on_one_demonstration_says_how_many_it_needs(tmp_path, capsys):
    rail = tmp_path / "rail"
    rail.mkdir()
    _rail_file(rail / "subject_5_picking.mat", 1, 3.0)
    code, err = _cli(capsys, "evaluate", "picking", "--protocol", "loo", "--rail-dir", rail, "--no-plots", "--quiet",
                     "--workers", "1", "--out", tmp_path / "o")
    assert code == 2 and "holds 1 demonstration; the loo protocol needs at least 3" in err, err
    assert not (tmp_path / "o").exists()
