"""--force removes only what an earlier run's manifest lists, inside --out, through no link (issue 27).

Each case is set up the way a user gets there -- a link to their data where a run writes its
cells, their own figure or notes beside a run, a run killed so hard its workers kept the lock
-- and checks every file of theirs is byte-identical afterwards.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from mccb.cli import main
from mccb.exceptions import InvalidInputError, NoSpaceError, OutputLockedError, OutputPathError
from mccb.output import LOCK, MANIFEST, RunFolder, atomic_path, check_input_file, read_manifest, write_text

CELLS = "cells/*/*/*"


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _data(folder: Path) -> dict[str, bytes]:
    """A user's data three levels deep, as ``cells/*/*/*`` would match it through a link."""
    for rel in ("2023/january/results.csv", "2023/february/results.csv", "raw/a/b.bin"):
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_bytes(f"data of {rel}\n".encode())
    return _tree(folder)


def _a_run(out: Path, cell: str = "cells/pressing/mccb/scene_00.json") -> None:
    with RunFolder(out, planned=["benchmark.csv"], patterns=(CELLS,)) as run:
        run.write_text("benchmark.csv", "a,b\n")
        run.write_text(cell, "{}")


@pytest.mark.parametrize("force", [False, True])
def test_a_link_where_the_cells_go_is_refused_and_what_it_points_at_is_kept(tmp_path, force):
    data = tmp_path / "data"
    mine = _data(data)
    out = tmp_path / "b"
    out.mkdir()
    (out / "cells").symlink_to(data)
    with pytest.raises(OutputPathError, match=r"b/cells is a link; mccb writes only inside --out"):
        with RunFolder(out, force=force, planned=["benchmark.csv"], patterns=(CELLS,)):
            pass
    assert _tree(data) == mine and (out / "cells").is_symlink()
    assert sorted(p.name for p in out.iterdir()) == ["cells"]  # no lock, no manifest left


def test_an_earlier_runs_sub_folder_replaced_by_a_link_is_refused(tmp_path):
    data = tmp_path / "data"
    mine = _data(data)
    out = tmp_path / "b"
    _a_run(out)
    (out / "cells" / "pressing" / "mccb" / "scene_00.json").unlink()
    (out / "cells" / "pressing" / "mccb").rmdir()
    (out / "cells" / "pressing").rmdir()
    (out / "cells" / "pressing").symlink_to(data)
    with pytest.raises(OutputPathError, match="cells/pressing is a link"):
        with RunFolder(out, force=True, planned=["benchmark.csv"], patterns=(CELLS,)):
            pass
    assert _tree(data) == mine
    assert (out / "benchmark.csv").read_text() == "a,b\n"  # the refusal removed nothing


def test_files_that_only_match_a_pattern_are_not_an_earlier_run_and_are_never_removed(tmp_path):
    out = tmp_path / "b"
    _a_run(out)
    theirs = out / "cells" / "2023" / "january" / "results.csv"
    theirs.parent.mkdir(parents=True)
    theirs.write_text("the user's\n")
    for force in (False, True):
        with pytest.raises(OutputPathError) as info:
            with RunFolder(out, force=force, planned=["benchmark.csv"], patterns=(CELLS,)):
                pass
        assert "holds files mccb did not write" in str(info.value)
        assert "cells/2023/january/results.csv" in str(info.value) and "earlier run" not in str(info.value)
    assert theirs.read_text() == "the user's\n" and (out / "benchmark.csv").exists()
    theirs.unlink()  # moved away: --force replaces the earlier run, exactly its manifest's files
    with RunFolder(out, force=True, planned=["benchmark.csv"], patterns=(CELLS,)) as run:
        assert not (out / "cells" / "pressing").exists() and not (out / "benchmark.csv").exists()
        run.write_text("benchmark.csv", "c\n")
    assert read_manifest(out)["files"] == ["benchmark.csv"] and (out / "cells" / "2023" / "january").is_dir()


def test_a_planned_name_that_no_manifest_lists_is_refused_even_with_force(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.csv").write_text("my own table\n")
    with pytest.raises(OutputPathError, match=r"mccb did not write .*\(summary.csv\)"):
        with RunFolder(out, force=True, planned=["summary.csv"]):
            pass
    assert (out / "summary.csv").read_text() == "my own table\n" and sorted(os.listdir(out)) == ["summary.csv"]


def test_a_file_that_appears_during_the_run_is_not_overwritten(tmp_path):
    out = tmp_path / "o"
    with pytest.raises(OutputPathError, match="mccb did not write it"):
        with RunFolder(out, planned=["a.csv"]) as run:
            (out / "fig.png").write_bytes(b"the user's figure")  # saved there while the run works
            with run.staging() as staging:
                (staging / "fig.png").write_bytes(b"the run's figure")
    assert (out / "fig.png").read_bytes() == b"the user's figure"
    assert sorted(os.listdir(out)) == ["fig.png"]


def test_evaluate_force_keeps_a_users_figure_and_names_it(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "my_boxplots.png").write_bytes(b"\x89PNG the user's")
    args = ["evaluate", "lasa", "--shapes", "Line", "--methods", "uniform", "--quiet", "--workers", "1",
            "--out", str(out)]
    for extra in ([], ["--force"]):
        assert main([*args, *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("mccb evaluate: error:") and "my_boxplots.png" in err and "did not write" in err
        assert "Traceback" not in err and "earlier run (" not in err
    assert (out / "my_boxplots.png").read_bytes() == b"\x89PNG the user's" and os.listdir(out) == ["my_boxplots.png"]


@pytest.mark.parametrize("make, needle", [
    (lambda p, t: p.symlink_to(t / "gone"), "is a link to"),
    (lambda p, t: p.symlink_to(p), "is a link loop"),
])
def test_an_out_that_is_a_dangling_link_or_a_loop_is_named_as_such(tmp_path, make, needle):
    out = tmp_path / "o"
    make(out, tmp_path)
    with pytest.raises(OutputPathError, match=needle):
        with RunFolder(out):
            pass
    assert out.is_symlink() and not (tmp_path / "gone").exists()


def test_input_files_that_are_devices_or_dangling_links_are_named_as_such(tmp_path):
    (tmp_path / "zero.json").symlink_to("/dev/zero")
    (tmp_path / "gone.json").symlink_to(tmp_path / "nowhere.json")
    with pytest.raises(InvalidInputError, match="is a device, not a file"):
        check_input_file(tmp_path / "zero.json", "--robot")
    with pytest.raises(ValueError, match="is a link to .*nowhere.json, which does not exist"):
        check_input_file(tmp_path / "gone.json", "--robot")
    (tmp_path / "big.json").write_bytes(b" " * 2000)
    with pytest.raises(ValueError, match="has 2000 bytes, more than such a file may have"):
        check_input_file(tmp_path / "big.json", "--limits", max_bytes=1000)


# --- the lock ------------------------------------------------------------------------------------

def _holder_process(lock: Path, pid: int) -> subprocess.Popen:
    """A process that holds ``lock`` (as a dead run's orphaned worker would) and names ``pid`` in it."""
    code = textwrap.dedent(f"""
        import fcntl, json, sys, time
        fh = open({str(lock)!r}, "a+")
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        fh.write(json.dumps({{"pid": {pid}, "start": None, "host": {socket.gethostname()!r}}}))
        fh.flush()
        print("held", flush=True)
        time.sleep(120)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_lock_whose_holder_died_is_taken_over_and_a_live_one_is_not(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    dead = subprocess.Popen(["true"])
    dead.wait()  # its pid names no process any more
    orphan = _holder_process(out / LOCK, dead.pid)
    try:
        with RunFolder(out, planned=["a.csv"]) as run:  # the dead run's lock is taken over
            run.write_text("a.csv", "1\n")
            assert json.loads((out / LOCK).read_text())["pid"] == os.getpid()
    finally:
        orphan.kill()
        orphan.wait()
    assert read_manifest(out)["files"] == ["a.csv"]
    live = _holder_process(out / LOCK, os.getpid())  # names a live process: another run is writing
    try:
        with pytest.raises(OutputLockedError, match="another mccb run is writing into"):
            with RunFolder(out, force=True, planned=["a.csv"]):
                pass
    finally:
        live.kill()
        live.wait()
    assert (out / "a.csv").read_text() == "1\n"


def test_forked_workers_that_outlive_the_run_do_not_keep_its_lock(tmp_path):
    out = tmp_path / "o"
    code = textwrap.dedent(f"""
        import os, time
        from mccb.output import RunFolder
        with RunFolder({str(out)!r}, planned=["a.csv"]):
            child = os.fork()
            if child == 0:  # a pool's worker, still busy when the run is killed
                null = os.open(os.devnull, os.O_WRONLY)
                os.dup2(null, 1)
                os.dup2(null, 2)
                time.sleep(60)
                os._exit(0)
            print(child, flush=True)
            os._exit(9)  # killed outright: no clean-up at all
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    worker = int(proc.stdout.strip())
    try:
        assert proc.returncode == 9 and os.path.exists(f"/proc/{worker}")  # the worker lives on
        assert (out / LOCK).exists() and read_manifest(out)["complete"] is False
        with RunFolder(out, force=True, planned=["a.csv"]) as run:  # not locked by the worker
            run.write_text("a.csv", "2\n")
        assert (out / "a.csv").read_text() == "2\n"
    finally:
        os.kill(worker, signal.SIGKILL)


# --- a full disk ---------------------------------------------------------------------------------

@pytest.fixture
def small_disk(tmpfs):
    """A 16 KiB file system (tmpfs), the way a nearly full disk behaves."""
    return tmpfs("16k")


def test_a_full_disk_says_so_names_the_file_and_leaves_nothing_partial(small_disk):
    (small_disk / "keep.txt").write_text("mine")
    with pytest.raises(NoSpaceError, match=r"No space left on device: cannot write .*big\.bin") as info:
        with atomic_path(small_disk / "big.bin") as tmp:
            tmp.write_bytes(os.urandom(1 << 20))
    assert info.value.errno == errno.ENOSPC
    with pytest.raises(NoSpaceError, match="cannot write"):
        write_text(small_disk / "t.txt", "x" * (1 << 20))
    assert sorted(os.listdir(small_disk)) == ["keep.txt"]


def test_a_run_that_fills_the_disk_exits_2_with_one_line_and_leaves_the_folder_as_it_was(small_disk, capsys):
    out = small_disk / "o"
    assert main(["evaluate", "lasa", "--shapes", "Line", "--methods", "uniform", "--quiet", "--workers", "1",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("mccb evaluate: error: No space left on device: cannot write") and str(out) in err
    assert not out.exists() and os.listdir(small_disk) == []
