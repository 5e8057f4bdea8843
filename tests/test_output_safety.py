"""Nothing a user has is lost, no run leaves a lie behind, no command ends in a traceback (issue 9).

Faults are injected the way they happen to a user: a real SIGINT to a running ``mccb run``,
two runs started into one folder, a disk that fills up in the middle of a write, a folder the
user may not write, a missing folder, a user's own ``scene_01.mp4`` beside a run. Each test
checks the user's files are byte-identical afterwards and no stale or partial result remains.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mccb.cli import main
from mccb.output import MANIFEST, RunFolder, atomic_path, read_manifest

ROOT = Path(__file__).resolve().parents[1]


def _one_line(capsys) -> str:
    """The error line: the last on stderr (progress lines may come before it), no traceback."""
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err, err
    return err.splitlines()[-1] if err else ""


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _user_files(folder: Path) -> dict[str, bytes]:
    """A user's own files in a folder: notes and two videos named like a run's."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(1)
    files = {"notes.txt": b"my notes\n", "scene_01.mp4": rng.bytes(3000), "scene_final.mp4": rng.bytes(2000)}
    for name, data in files.items():
        (folder / name).write_bytes(data)
    return files


# --- one writer: temporary name, rename when complete --------------------------------------------

def test_atomic_path_leaves_the_old_file_when_the_writer_fails(tmp_path):
    target = tmp_path / "table.csv"
    target.write_text("old\n")
    with pytest.raises(OSError):
        with atomic_path(target) as tmp:
            with open(tmp, "w") as fh:
                fh.write("half a ta")
                raise OSError(errno.ENOSPC, "No space left on device")
    assert target.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["table.csv"]


LASA_SMALL = ["lasa", "--shapes", "Line", "--methods", "cartesian", "--no-plots", "--quiet", "--workers", "1"]


def test_a_disk_that_fills_up_mid_write_leaves_no_result_under_its_final_name(tmp_path, capsys, monkeypatch):
    from mccb.evaluation import report

    out = tmp_path / "results"
    mine = _user_files(out)
    real = report.write_weights

    def fill_the_disk(path, *args, **kwargs):  # the writer gets half way, then the disk is full
        real(path, *args, **kwargs)
        with open(path, "r+b") as fh:
            fh.truncate(10)
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(report, "write_weights", fill_the_disk)
    assert main(["evaluate", *LASA_SMALL, "--out", str(out)]) == 2
    err = _one_line(capsys)
    assert err.startswith("mccb evaluate: error: No space left on device")
    assert _snapshot(out) == mine  # per_demo.csv and summary.csv, written before, were removed again
    assert sorted(p.name for p in out.iterdir()) == sorted(mine)  # no temporary files, no manifest


def test_force_replaces_exactly_the_earlier_runs_files(tmp_path):
    out = tmp_path / "out"
    mine = _user_files(out)
    with RunFolder(out, planned=["a.csv", "b.csv"]) as run:
        run.write_text("a.csv", "1\n")
        run.write_text("b.csv", "2\n")
    assert read_manifest(out)["files"] == ["a.csv", "b.csv"] and read_manifest(out)["complete"] is True
    with pytest.raises(ValueError, match="--force"):
        with RunFolder(out, planned=["a.csv"]):
            pass
    with RunFolder(out, force=True, planned=["a.csv"]) as run:
        assert not (out / "b.csv").exists()  # the earlier run's files go before any new one is written
        run.write_text("a.csv", "3\n")
    assert (out / "a.csv").read_text() == "3\n" and not (out / "b.csv").exists()
    assert read_manifest(out)["files"] == ["a.csv"]
    assert {k: v for k, v in _snapshot(out).items() if k in mine} == mine
    assert sorted(_snapshot(out)) == sorted([*mine, "a.csv", MANIFEST])


def test_a_tampered_manifest_cannot_delete_files_outside_the_run(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    outside = tmp_path / "precious.txt"
    outside.write_text("keep")
    (out / MANIFEST).write_text(json.dumps({"files": ["../precious.txt", "/etc/hostname", "x.csv"]}))
    with RunFolder(out, force=True, planned=["x.csv"]) as run:
        run.write_text("x.csv", "1")
    assert outside.read_text() == "keep"


def test_a_run_with_sub_folders_records_them_and_force_or_failure_removes_exactly_them(tmp_path):
    out = tmp_path / "out"
    mine = _user_files(out)
    (out / "cells").mkdir()
    (out / "cells" / "notes.txt").write_text("the user's")  # beside the run's sub-folders: kept
    with RunFolder(out, planned=["t.csv"]) as run:
        run.write_text("t.csv", "1\n")
        run.write_text("cells/picking/mccb/scene_00.json", "{}")
        with run.staging() as staging:  # a worker's files, sub-folders and all
            (staging / "cells" / "picking" / "dmp").mkdir(parents=True)
            (staging / "cells" / "picking" / "dmp" / "scene_00.json").write_text("{}")
    assert read_manifest(out)["files"] == ["cells/picking/dmp/scene_00.json", "cells/picking/mccb/scene_00.json",
                                           "t.csv"]
    assert not [p for p in out.iterdir() if p.name.startswith(".mccb-staging")]
    with pytest.raises(ValueError, match="--force"):
        with RunFolder(out, planned=["t.csv"]):
            pass
    with RunFolder(out, force=True, planned=["t.csv"]) as run:
        # the earlier run's cells are gone, their emptied folders too, the user's file stays
        assert sorted(p.relative_to(out).as_posix() for p in (out / "cells").rglob("*")) == ["cells/notes.txt"]
        run.write_text("t.csv", "2\n")
    with pytest.raises(RuntimeError):
        with RunFolder(out, force=True, planned=["t.csv"]) as run:
            run.write_text("cells/pushing/dmp/scene_00.json", "{}")
            raise RuntimeError("the run fails")
    assert not (out / "cells" / "pushing").exists() and (out / "cells" / "notes.txt").read_text() == "the user's"
    assert {k: v for k, v in _snapshot(out).items() if k in mine} == mine
    for bad in ("../x.csv", "cells/../../x.csv", "/tmp/x.csv", "cells/.hidden", "a//b", MANIFEST):
        with pytest.raises(ValueError, match="not a file name"):
            RunFolder(out).path(bad)


def test_a_manifest_cannot_reach_out_of_the_folder_through_a_linked_sub_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "precious.txt").write_text("keep")
    (out / "cells").symlink_to(elsewhere)
    (out / MANIFEST).write_text(json.dumps({"files": ["cells/precious.txt", "x.csv"]}))
    with RunFolder(out, force=True, planned=["x.csv"]) as run:
        run.write_text("x.csv", "1")
        with pytest.raises(ValueError, match="leads out of the folder"):
            run.write_text("cells/y.json", "{}")
    assert (elsewhere / "precious.txt").read_text() == "keep" and not (elsewhere / "y.json").exists()


def test_the_second_run_into_a_locked_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    with RunFolder(out, planned=["a.csv"]):
        with pytest.raises(ValueError, match="another mccb run is writing into"):
            with RunFolder(out, force=True, planned=["a.csv"]):
                pass
    with RunFolder(out, force=True, planned=["a.csv"]):  # released: the next run goes ahead
        pass


# --- output paths are checked before the work starts ----------------------------------------------

@pytest.fixture(scope="module")
def picking_traj(tmp_path_factory):
    from sim.skills import PickingLayout

    X, via = PickingLayout().scripted_path(40)
    folder = tmp_path_factory.mktemp("traj")
    np.save(folder / "p.npy", X)
    return folder / "p.npy", ["--skill", "picking", "--via-nodes", f"{via[0]},{via[1]}", "--duration", "5"]


@pytest.mark.parametrize("option, value, needle", [
    ("--report", "{traj}", "is also an input of this command"),
    ("--report", "{tmp}/exists.json", "exists; pass --force"),
    ("--video", "{tmp}/exists.mp4", "exists; pass --force"),
    ("--video", "{tmp}/out.txt", "must end in .mp4"),
    ("--report", "{tmp}/missing/r.json", "does not exist"),
    ("--video", "{tmp}/missing/v.mp4", "does not exist"),
    ("--report", "{tmp}/adir", "is a folder"),
    ("--video", "{tmp}/adir.mp4", "is a folder"),
])
def test_sim_track_refuses_an_output_path_before_the_rollout(picking_traj, option, value, needle, tmp_path,
                                                             capsys):
    traj, args = picking_traj
    (tmp_path / "exists.json").write_text("{}")
    (tmp_path / "exists.mp4").write_bytes(b"my video")
    (tmp_path / "adir").mkdir()
    (tmp_path / "adir.mp4").mkdir()
    before, traj_bytes = _snapshot(tmp_path), traj.read_bytes()
    assert main(["sim", "track", str(traj), *args, option, value.format(traj=traj, tmp=tmp_path)]) == 2
    err = _one_line(capsys)
    assert err.startswith("mccb sim track: error:") and needle in err
    assert _snapshot(tmp_path) == before and traj.read_bytes() == traj_bytes
    assert not (tmp_path / "missing").exists()


def test_sim_track_replaces_its_report_only_with_force(picking_traj, tmp_path, capsys):
    traj, args = picking_traj
    report = tmp_path / "r.json"
    report.write_text("{}")
    assert main(["sim", "track", str(traj), *args, "--report", str(report), "--force"]) == 0
    assert json.loads(report.read_text())["success"] is True
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_a_rollout_that_cannot_fit_in_memory_is_refused_up_front(picking_traj, tmp_path, capsys):
    traj, args = picking_traj
    args = [a if a != "5" else "1e7" for a in args]
    assert main(["sim", "track", str(traj), *args, "--report", str(tmp_path / "r.json")]) == 2
    err = _one_line(capsys)
    assert err.startswith("mccb sim track: error: --duration: 1 scene(s) of 1e+07 s need about")
    import re

    need, limit = map(float, re.findall(r"([0-9.e+]+) GB", err))
    assert need > limit > 0 and need > 100  # 1e9 control steps cannot be a small number
    assert list(tmp_path.iterdir()) == []


def test_a_run_with_more_scenes_than_memory_is_refused_before_learning(tmp_path, capsys):
    assert main(["run", "pushing", "--scenes", "100000000", "--out", str(tmp_path / "r")]) == 2
    err = _one_line(capsys)
    assert err.startswith("mccb run: error: --scenes: 100000000 scene(s)") and "limit" in err
    assert not (tmp_path / "r").exists()


def test_a_folder_or_a_text_file_given_as_the_trajectory_is_named_as_such(tmp_path, capsys):
    (tmp_path / "d.npy").mkdir()
    (tmp_path / "t.npy").write_text("0.1 0.2 0.3\n")
    assert main(["sim", "track", str(tmp_path / "d.npy"), "--skill", "picking"]) == 2
    assert "is a folder; give a file" in _one_line(capsys)
    assert main(["sim", "track", str(tmp_path / "t.npy"), "--skill", "picking"]) == 2
    err = _one_line(capsys)
    assert "is not a NumPy .npy file" in err and "pickle" not in err
    assert main(["run", "picking", "--demos", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    assert "--demos" in (err := _one_line(capsys)) and "is a folder" in err


def test_demonstrate_into_a_missing_folder_is_refused(tmp_path, capsys):
    assert main(["sim", "demonstrate", "pressing", "--out", str(tmp_path / "no" / "d.mat")]) == 2
    assert "does not exist" in _one_line(capsys)
    assert main(["sim", "demonstrate", "pressing", "--out", str(tmp_path)]) == 2
    assert "must end in .mat or .npz" in _one_line(capsys)
    (tmp_path / "d.mat").mkdir()
    assert main(["sim", "demonstrate", "pressing", "--out", str(tmp_path / "d.mat")]) == 2
    assert "is a folder" in _one_line(capsys)


def test_a_folder_the_user_may_not_write_is_refused_in_one_line(picking_traj, tmp_path):
    """A read-only folder (mode 0555). Root may write anywhere, so as root the commands run without
    the capability to override file permissions (``setpriv``), as an ordinary user would."""
    import shutil

    traj, args = picking_traj
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "mine.txt").write_text("mine")
    os.chmod(ro, 0o555)
    prefix = []
    if os.geteuid() == 0:
        assert shutil.which("setpriv"), "setpriv (util-linux) is needed to drop root's override of permissions"
        prefix = ["setpriv", "--bounding-set", "-dac_override,-dac_read_search", "--"]
    cases = [
        (["sim", "track", str(traj), *args, "--report", str(ro / "r.json")], "is not writable"),
        (["sim", "demonstrate", "pressing", "--out", str(ro / "d.mat")], "is not writable"),
        (["run", "pushing", "--out", str(ro / "run")], "cannot create the output folder"),
        (["run", "pushing", "--out", str(ro)], "is not writable"),
    ]
    try:
        for argv, needle in cases:
            proc = subprocess.run([*prefix, sys.executable, "-m", "mccb.cli", *argv], capture_output=True,
                                  text=True, cwd=tmp_path, timeout=300)
            assert proc.returncode == 2, proc.stderr
            last = proc.stderr.strip().splitlines()[-1]
            assert last.startswith("mccb ") and needle in last and "Traceback" not in proc.stderr, proc.stderr
        assert sorted(p.name for p in ro.iterdir()) == ["mine.txt"]
        assert (ro / "mine.txt").read_text() == "mine"
    finally:
        os.chmod(ro, 0o755)


def test_non_integer_via_nodes_in_a_demonstrations_file_are_refused(tmp_path, capsys):
    t = np.linspace(0, 1, 50)
    positions = np.stack([np.c_[0.4 + 0.2 * t, 0.1 * np.sin(np.pi * t) + 0.01 * k, 0.2 - 0.1 * t]
                          for k in range(3)])
    path = tmp_path / "demos.npz"
    np.savez(path, positions=positions, times=np.stack([t * 3] * 3), skill=np.array("pressing"),
             via_nodes=np.array([45.5]))
    assert main(["run", "pressing", "--demos", str(path), "--out", str(tmp_path / "r")]) == 2
    assert "via_nodes must be whole node indices, got [45.5]" in _one_line(capsys)
    assert not (tmp_path / "r").exists()


# --- mccb run: the run's own files only, and nothing complete-looking after a failure -------------

def test_a_run_never_writes_over_its_own_demonstrations(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    demos = out / "skill.npz"  # the user keeps demonstrations under the name the run gives its model
    assert main(["sim", "demonstrate", "pushing", "--n-demos", "3", "--out", str(demos)]) == 0
    before = demos.read_bytes()
    capsys.readouterr()
    assert main(["run", "pushing", "--demos", str(demos), "--out", str(out), "--force"]) == 2
    assert "is an input of this run" in _one_line(capsys)
    assert demos.read_bytes() == before and sorted(p.name for p in out.iterdir()) == ["skill.npz"]


def test_run_keeps_the_users_videos_and_force_replaces_only_its_own(tmp_path, capsys):
    out = tmp_path / "run"
    mine = _user_files(out)
    assert main(["run", "pushing", "--scenes", "2", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["videos"] == ["scene_00.mp4"]
    assert {k: v for k, v in _snapshot(out).items() if k in mine} == mine
    page = ["demonstrations.npy", "fig_paths.png", "fig_via.png", "fig_weights.png", "report.html"]  # report.html's
    scene = ["scene_{:02d}.json", "scene_{:02d}_paths.png", "scene_{:02d}_time.png", "scene_{:02d}_trace.npz"]
    assert read_manifest(out)["files"] == sorted(["report.json", "scene_00.mp4", "skill.npz", *page,
                                                  *(f.format(k) for k in (0, 1) for f in scene)])
    capsys.readouterr()
    assert main(["run", "pushing", "--scenes", "1", "--video", "none", "--out", str(out), "--force"]) == 0
    # our old video and scene 1's files gone
    assert sorted(_snapshot(out)) == sorted([*mine, "report.json", "skill.npz", *page, *(f.format(0) for f in scene),
                                             MANIFEST])
    assert {k: v for k, v in _snapshot(out).items() if k in mine} == mine
    assert json.loads((out / "report.json").read_text())["n_scenes"] == 1


def test_a_failure_after_learning_leaves_no_half_run(tmp_path, capsys, monkeypatch):
    import sim.api

    out = tmp_path / "run"
    mine = _user_files(out)

    def broken_track(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(sim.api.Simulator, "track", broken_track)  # the disk fills up at the first scene
    assert main(["run", "pushing", "--scenes", "1", "--out", str(out)]) == 2
    assert "No space left on device" in _one_line(capsys)
    assert _snapshot(out) == mine  # skill.npz, written before the scene, was removed again


def _mccb(*args, cwd):
    """``mccb ARGS`` in its own process group, as a terminal runs it (Ctrl-C reaches the whole group)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen([sys.executable, "-m", "mccb.cli", *args], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


def _ctrl_c(proc) -> None:
    os.killpg(proc.pid, signal.SIGINT)  # the process, its video encoder and its workers, like a terminal


def _children(proc) -> list[str]:
    try:
        tasks = os.listdir(f"/proc/{proc.pid}/task")
        return [c for t in tasks for c in Path(f"/proc/{proc.pid}/task/{t}/children").read_text().split()]
    except OSError:
        return []


def _wait_for(condition, proc, timeout=240.0):
    t_end = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, f"the run ended early: {proc.communicate()}"
        assert time.monotonic() < t_end, "timed out"
        time.sleep(0.05)


@pytest.mark.slow
def test_ctrl_c_during_a_forced_run_exits_130_and_leaves_no_stale_report(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "pushing", "--scenes", "1", "--video", "none", "--out", str(out)]) == 0  # an earlier run
    mine = _user_files(out)
    def stamp(path):
        st = path.stat()
        return st.st_ino, st.st_mtime_ns

    old_skill = stamp(out / "skill.npz")
    proc = _mccb("run", "pushing", "--scenes", "3", "--out", str(out), "--force", cwd=tmp_path)
    # --force removed the earlier run's files; the new skill.npz is written just before the scenes start
    _wait_for(lambda: (out / "skill.npz").is_file() and stamp(out / "skill.npz") != old_skill, proc)
    time.sleep(1.0)  # inside the rollouts, the filmed scene's encoder running
    _ctrl_c(proc)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == "mccb run: interrupted; the partial outputs were removed"
    assert "Traceback" not in stderr
    assert _snapshot(out) == mine  # the old report is gone with its run, the new one never written
    assert sorted(p.name for p in out.iterdir()) == sorted(mine)


@pytest.mark.slow
def test_ctrl_c_during_the_benchmark_stops_its_workers_and_exits_130(tmp_path):
    out = tmp_path / "bench"
    mine = _user_files(out)
    proc = _mccb("benchmark", "sim", "--skills", "pushing,pressing", "--methods", "mccb,dmp", "--scenes", "2",
                 "--workers", "2", "--out", str(out), cwd=tmp_path)
    _wait_for(lambda: len(_children(proc)) >= 2, proc)  # the workers are up
    workers = _children(proc)
    time.sleep(2.0)  # and busy
    _ctrl_c(proc)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1] == "mccb benchmark sim: interrupted; the partial outputs were removed"
    assert sorted(p.name for p in out.iterdir()) == sorted(mine) and _snapshot(out) == mine
    def running(pid: str) -> bool:
        try:
            return "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()
        except OSError:
            return False

    time.sleep(0.5)
    assert not [w for w in workers if running(w)], "workers left running"


@pytest.mark.slow
def test_two_runs_into_one_folder_the_second_exits_2(tmp_path):
    out = tmp_path / "run"
    mine = _user_files(out)
    # a first run long enough to still be writing when the second arrives; it is stopped afterwards
    first = _mccb("run", "pushing", "--scenes", "60", "--video", "none", "--out", str(out), cwd=tmp_path)
    _wait_for(lambda: (out / ".mccb.lock").exists(), first)  # the first run holds the folder
    second = subprocess.run([sys.executable, "-m", "mccb.cli", "run", "pushing", "--scenes", "1", "--force",
                             "--out", str(out)], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert first.poll() is None, "the first run ended before the second was refused; the test proves nothing"
    assert second.returncode == 2
    assert second.stderr.strip().splitlines()[-1] == (
        f"mccb run: error: another mccb run is writing into {out} (it holds .mccb.lock); wait for it to finish "
        "or choose another --out")
    manifest = read_manifest(out)
    assert manifest["command"] == "mccb run" and manifest["complete"] is False  # still the first run's
    # what the first run has written so far: its model, report.html's inputs, no report
    written = set(manifest["files"])
    assert written <= {"skill.npz", "demonstrations.npy"} | {f"scene_{k:02d}{e}" for k in range(60)
                                                             for e in (".json", "_trace.npz")}, written
    _ctrl_c(first)
    first.communicate(timeout=120)
    assert first.returncode == 130
    assert _snapshot(out) == mine and sorted(p.name for p in out.iterdir()) == sorted(mine)


def test_workers_are_capped_at_the_number_of_tasks(tmp_path, monkeypatch, capsys):
    import mccb.parallel

    class NoPool:
        def __init__(self, *a, **k):
            raise AssertionError("a process pool was started for a single task")

    monkeypatch.setattr(mccb.parallel, "ProcessPoolExecutor", NoPool)  # the pool every command runs through
    assert main(["benchmark", "sim", "--skills", "pushing", "--methods", "dmp", "--scenes", "1",
                 "--workers", "1000", "--out", str(tmp_path / "b")]) == 0
    assert (tmp_path / "b" / "benchmark.csv").read_text().startswith("source,skill,method")


def test_a_stray_cell_file_is_never_overwritten(tmp_path, capsys):
    """Issue 27: a file no manifest lists is not an earlier run's, so --force does not remove it either."""
    out = tmp_path / "bench"
    stray = out / "cells" / "pressing" / "mccb" / "scene_00.json"
    stray.parent.mkdir(parents=True)
    stray.write_text("my own notes on this scene\n")  # no manifest lists it: not a run's file
    args = ["benchmark", "sim", "--skills", "pressing", "--methods", "mccb", "--scenes", "1", "--out", str(out)]
    for extra in ([], ["--force"]):
        assert main([*args, *extra]) == 2
        err = capsys.readouterr().err
        assert "cells/pressing/mccb/scene_00.json" in err and "mccb did not write" in err, err
        assert stray.read_text() == "my own notes on this scene\n"
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [
        "cells", "cells/pressing", "cells/pressing/mccb", "cells/pressing/mccb/scene_00.json"]
