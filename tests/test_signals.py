"""SIGTERM and SIGHUP end a command the way Ctrl-C does (issue 27).

``mccb evaluate`` runs as a real process with a pool of two workers; the signal goes to that
process alone, as ``kill $!``, ``timeout`` or a cancelled CI job sends it. Afterwards: the
exit code is 128 + N, stderr's last line says so (no traceback), the workers are gone, the
folder is as the user left it (no partial file, no temporary file, no lock) and the next run
into it goes ahead.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mccb.output import LOCK

SHAPES = "Angle,BendedLine,CShape,GShape"  # about 13 s on two workers: long enough to be stopped


def _mccb(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mccb.cli", *args], cwd=cwd, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for t in os.listdir(f"/proc/{pid}/task")
                for c in Path(f"/proc/{pid}/task/{t}/children").read_text().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        return "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()
    except OSError:
        return False


def _wait_for(condition, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t_end = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, f"the command ended early: {proc.communicate()}"
        assert time.monotonic() < t_end, "timed out"
        time.sleep(0.05)


def _evaluate(out: Path, workers: int) -> list[str]:
    return ["evaluate", "lasa", "--shapes", SHAPES, "--no-plots", "--quiet", "--workers", str(workers),
            "--out", str(out)]


def _check_ended(proc: subprocess.Popen, sig: int, workers: list[int]) -> str:
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, stderr
    assert "Traceback" not in stderr, stderr
    last = stderr.strip().splitlines()[-1]
    assert last == f"mccb evaluate: interrupted by {signal.Signals(sig).name}; the partial outputs were removed"
    assert not [w for w in workers if _alive(w)], "workers left running"
    return last


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_stops_the_workers_releases_the_folder_and_removes_the_partial_outputs(tmp_path, sig):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    proc = _mccb(*_evaluate(out, workers=2), cwd=tmp_path)
    _wait_for(lambda: (out / LOCK).exists() and len(_children(proc.pid)) >= 2, proc)
    workers = _children(proc.pid)
    time.sleep(1.0)  # the workers are busy with their shapes
    proc.send_signal(sig)  # to the command only, as `kill $!` does
    _check_ended(proc, sig, workers)
    assert sorted(os.listdir(out)) == ["notes.txt"] and (out / "notes.txt").read_text() == "mine\n"
    rerun = subprocess.run([sys.executable, "-m", "mccb.cli", "evaluate", "lasa", "--shapes", "Line", "--methods",
                            "cartesian", "--no-plots", "--quiet", "--workers", "1", "--out", str(out)],
                           capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert rerun.returncode == 0, rerun.stderr  # not locked, nothing of the stopped run in the way


def test_sigterm_with_one_worker_leaves_no_partial_file(tmp_path):
    out = tmp_path / "o"  # created by the run, so removed again with its partial files
    proc = _mccb(*_evaluate(out, workers=1), cwd=tmp_path)
    _wait_for(lambda: (out / LOCK).exists(), proc)
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    _check_ended(proc, signal.SIGTERM, [])
    assert not out.exists()


def test_ctrl_c_while_the_libraries_load_is_one_line(tmp_path):
    """The numerical libraries load after the handlers are in place: Ctrl-C then is no traceback."""
    proc = _mccb(*_evaluate(tmp_path / "o", workers=1), cwd=tmp_path)
    time.sleep(0.4)  # python is up, numpy, scipy and scikit-learn are loading (about 2 s)
    assert proc.poll() is None
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr
    assert stderr.strip().splitlines() == ["mccb evaluate: interrupted; the partial outputs were removed"]
    assert not (tmp_path / "o").exists()
