"""The simulator's files as a user hands them over, and the files it writes on a full disk (issue 27).

Limits files, trajectories and demonstration archives are read field by field with a message naming the
file and the field; a video is renamed into place only when its container is complete; a benchmark
the memory cannot hold is refused before it starts.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from mccb.cli import main
from sim.exceptions import InvalidLimitsError, SimError, SimInputError
from sim.jobs.demonstrations import load_demonstrations
from sim.report.video import check_mp4
from sim.skills import PushingLayout
from sim.verdict.limits import Limits


def _err(capsys) -> str:
    """The one error line on stderr (progress lines aside)."""
    err = capsys.readouterr().err.strip()
    lines = [line for line in err.splitlines() if line.startswith("mccb ")]
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


def test_a_limits_file_is_read_field_by_field(tmp_path):
    path = tmp_path / "limits.json"
    path.write_text(json.dumps({"max_contact_force_n": 35, "max_unreachable_nodes": 2}), encoding="utf-16")
    limits = Limits.from_json(path)  # UTF-16 is JSON too
    assert limits.max_contact_force_n == 35.0 and limits.max_unreachable_nodes == 2
    for text, match in (("[" * 100_000, "levels deep"), ('{"max_contact_force_n": -1}', "at least 0"),
                        ('{"max_unreachable_nodes": 1.5}', "must be an integer"),
                        ('{"max_speed": 1}', "unknown field.*max_speed"), ("[1, 2]", "JSON object"),
                        ('{"goal_tolerance_m": "1 cm"}', "finite number")):
        path.write_text(text)
        with pytest.raises(InvalidLimitsError, match=match):
            Limits.from_json(path)


def test_a_trajectory_file_is_checked_before_it_is_read(tmp_path, capsys):
    forged = tmp_path / "forged.npy"
    np.save(forged, np.zeros((4, 3)))
    forged.write_bytes(forged.read_bytes().replace(b"(4, 3)", b"(9, 3)"))  # the header claims rows the file lacks
    cplx = tmp_path / "complex.npy"
    np.save(cplx, np.zeros((4, 3)) + 1j)
    archive = tmp_path / "several.npy"
    np.savez(archive.with_suffix(".npz"), a=np.zeros((4, 3)))
    os.replace(archive.with_suffix(".npz"), archive)
    for path, match in ((forged, "truncated or not what it claims"), (cplx, "complex"), (archive, "zip archive")):
        assert main(["sim", "track", str(path), "--skill", "pushing"]) == 2
        assert match in _err(capsys)


def test_demonstrations_of_different_lengths_load_from_one_array_each(tmp_path):
    shipped = load_demonstrations("pushing")
    arrays = {}
    for j, demo in enumerate(shipped.raw[:4]):
        keep = len(demo) - 37 * j  # each a different length
        arrays[f"positions_{j}"] = demo[:keep]
        arrays[f"times_{j}"] = np.linspace(0.0, 5.0 * keep / len(demo), keep)
    path = tmp_path / "ragged.npz"
    np.savez(path, **arrays)
    data = load_demonstrations("pushing", path)
    assert len(data.raw) == 4 and data.D.shape == (4, 100, 3)
    assert sorted(len(r) for r in data.raw) == sorted(len(a) for k, a in arrays.items() if k.startswith("pos"))


def test_a_bad_demonstrations_archive_names_the_file_the_demonstration_and_the_sample(tmp_path):
    shipped = load_demonstrations("pushing")
    pos = np.stack(shipped.raw[:3])
    times = np.tile(np.linspace(0.0, 5.0, pos.shape[1]), (3, 1))
    nan = pos.copy()
    nan[1, 9, 2] = np.nan
    cases = {"nan.npz": ({"positions": nan, "times": times}, r"demonstration 2: positions holds NaN.*sample 10"),
             "short.npz": ({"positions": pos, "times": times * 1.7e-4}, r"demonstration 1 lasts 0\.85 ms"),
             "extra.npz": ({"positions": pos, "times": times, "notes": np.zeros(3)}, r"'notes'.*refused unread"),
             "half.npz": ({"positions_0": pos[0], "times_0": times[0], "positions_1": pos[1]}, "times_0 .. times")}
    for name, (arrays, match) in cases.items():
        path = tmp_path / name
        np.savez(path, **arrays)
        with pytest.raises(SimInputError, match=match) as info:
            load_demonstrations("pushing", path)
        assert str(path) in str(info.value)
    ragged = tmp_path / "objects.npz"
    np.savez(ragged, positions=np.array([pos[0], pos[1][:50]], dtype=object), times=times[:2])
    with pytest.raises(SimInputError, match="Python objects"):
        load_demonstrations("pushing", ragged)


def test_a_truncated_video_is_refused(tmp_path):
    import sim

    X, via = PushingLayout().scripted_path(20)
    video = tmp_path / "v.mp4"
    sim.track(X, layout=PushingLayout(), via_nodes=via, duration=1.0, video=video,
              settings=sim.RolloutSettings(fps=5, width=160, height=120))
    check_mp4(video)  # complete
    data = video.read_bytes()
    for cut, name in ((data[: len(data) // 2], "half.mp4"), (b"", "empty.mp4"), (data[:-10], "tail.mp4")):
        (tmp_path / name).write_bytes(cut)
        with pytest.raises(SimError, match="incomplete"):
            check_mp4(tmp_path / name)


@pytest.fixture
def small_disk(tmpfs):
    """A 48 KiB file system (tmpfs): a video and a report do not fit."""
    return tmpfs("48k")


def test_filming_onto_a_full_disk_exits_2_and_keeps_no_video_nor_report(tmp_path, small_disk, capsys):
    X, via = PushingLayout().scripted_path(30)
    np.save(tmp_path / "x.npy", X)
    code = main(["sim", "track", str(tmp_path / "x.npy"), "--skill", "pushing", "--via-nodes", str(via[0]),
                 "--duration", "2", "--video", str(small_disk / "v.mp4"), "--report", str(small_disk / "r.json")])
    assert code == 2
    err = _err(capsys)
    assert "No space left on device" in err and str(small_disk / "v.mp4") in err
    assert os.listdir(small_disk) == []


def test_a_benchmark_the_memory_cannot_hold_is_refused_before_it_starts(tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["benchmark", "sim", "--scenes", "100000", "--out", str(out)]) == 2
    err = _err(capsys)
    assert "--scenes 100000" in err and "GB" in err and "half the available memory" in err
    assert not out.exists()


def test_too_few_demonstrations_are_refused_with_the_number_needed(tmp_path, capsys):
    shipped = load_demonstrations("pushing")
    pos = np.stack(shipped.raw[:2])
    path = tmp_path / "two.npz"
    np.savez(path, positions=pos, times=np.tile(np.linspace(0.0, 5.0, pos.shape[1]), (2, 1)))
    assert main(["run", "pushing", "--demos", str(path), "--out", str(tmp_path / "run")]) == 2
    err = _err(capsys)
    assert "2 demonstration(s)" in err and "at least 3" in err and "ensemble 5" in err
    assert not (tmp_path / "run").exists()
