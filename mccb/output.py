"""Output files and folders of the commands: nothing a user has is lost, no run leaves a lie behind.

Three pieces, used by every writer of every command:

* :func:`atomic_path` / :func:`write_text` / :func:`write_bytes` -- a file is
  written under a temporary name in its own folder and renamed onto its final
  name (:func:`os.replace`, atomic on POSIX) only once it is complete, so a full
  disk, a crash or Ctrl-C never leaves a truncated file under the final name.
* :func:`check_output_file` -- an output *file* (``--report``, ``--video``,
  ``sim demonstrate --out``) is checked before any work starts: its folder
  exists and is writable, it is not a folder, its suffix fits, it is not one of
  the inputs, and an existing file is replaced only with ``--force``.
* :class:`RunFolder` -- an output *folder* (``mccb run --out``, ``mccb
  benchmark sim --out``, ``mccb evaluate --out``) holds a manifest
  (:data:`MANIFEST`) of the files a run wrote (plain names, or relative paths
  such as ``cells/picking/mccb/scene_00.json`` for a run with sub-folders). ``--force`` removes exactly
  the files the earlier run's manifest lists, each resolved inside the folder
  without following a link; nothing else in the folder is touched, and a folder
  holding files mccb did not write where the run would write (its planned names,
  its patterns' matches) is refused with their names, with or without
  ``--force``. An exclusive lock (:data:`LOCK`, ``fcntl.flock``, not inherited by
  forked workers, naming its holder's process) keeps a second run out while one is
  writing; a lock whose holder died is taken over. If the run fails or is
  interrupted, the files it wrote are removed again, so the folder never holds a
  mix of two runs or a complete-looking report of a run that did not finish.

A full disk (``ENOSPC``, ``EDQUOT``) while writing is reported as
:class:`NoSpaceError` naming the file, the partial file removed.

Example
-------
>>> import pathlib, tempfile
>>> out = pathlib.Path(tempfile.mkdtemp()) / "results"
>>> with RunFolder(out, planned=["table.csv"]) as run:
...     _ = run.write_text("table.csv", "a,b\\n1,2\\n")
>>> sorted(p.name for p in out.iterdir())
['.mccb-manifest.json', 'table.csv']
>>> read_manifest(out)["files"]
['table.csv']
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import fnmatch
import json
import os
import shutil
import socket
import stat
import tempfile
from pathlib import Path
from typing import Callable, Iterator, Sequence

from mccb.exceptions import InvalidInputError, NoSpaceError, OutputLockedError, OutputPathError

__all__ = [
    "MANIFEST",
    "LOCK",
    "OutputPathError",
    "OutputLockedError",
    "NoSpaceError",
    "atomic_path",
    "write_text",
    "write_bytes",
    "check_output_file",
    "check_input_file",
    "read_manifest",
    "RunFolder",
]

#: Name of the manifest of a run folder (JSON: ``schema``, ``command``, ``complete``, ``files``).
MANIFEST = ".mccb-manifest.json"
#: Name of the lock file of a run folder.
LOCK = ".mccb.lock"
MANIFEST_SCHEMA = "mccb.manifest/1"


#: Prefix of a run's scratch folder (:meth:`RunFolder.staging`); only mccb makes such folders.
STAGING_PREFIX = ".mccb-staging-"
#: Prefix of the manifest's temporary files (:func:`atomic_path` of :data:`MANIFEST`).
MANIFEST_TMP_PREFIX = f".{Path(MANIFEST).stem}.tmp-"
_NO_SPACE = (errno.ENOSPC, errno.EDQUOT)

def _tmp_name(path: Path) -> Path:
    # Same folder (so the rename is atomic), hidden, and the suffix kept: writers such as
    # imageio or numpy pick the format from it (``.scene_00.mp4`` -> ``.scene_00.tmp-123-ab.mp4``).
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.tmp-", suffix=path.suffix, dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; the final file gets the usual mode
    finally:
        os.close(fd)
    return Path(name)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def no_space(exc: BaseException) -> bool:
    """Whether ``exc`` is a full disk or an exhausted quota."""
    return isinstance(exc, OSError) and exc.errno in _NO_SPACE


def no_space_error(path: str | os.PathLike) -> NoSpaceError:
    """The one message for a full disk: what could not be written and what to do."""
    return NoSpaceError(errno.ENOSPC, f"No space left on device: cannot write {path}; free some space or choose "
                        "another folder", os.fspath(path))


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, verify: Callable[[Path], None] | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` when the block succeeds.

    Write the file to the yielded path with any writer (``np.savez``, ``scipy.io.savemat``,
    an MP4 encoder, ...). If the block raises -- a full disk, a bad value, Ctrl-C -- the
    temporary file is removed and ``path`` is left as it was (absent, or the old file).

    Args:
        path: The final name.
        verify: Called with the temporary path once the block is done, before the rename;
            it raises if the file is not complete (e.g. a video whose container is not
            closed), and the file is then removed like any failed write.

    Raises:
        NoSpaceError: the disk or the quota is full (naming ``path``, not the temporary name).

    >>> import pathlib, tempfile
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.txt"
    >>> with atomic_path(p) as tmp:
    ...     _ = tmp.write_text("done")
    >>> p.read_text()
    'done'
    """
    path = Path(path)
    try:
        tmp = _tmp_name(path)
    except OSError as exc:
        if no_space(exc):
            raise no_space_error(path) from None
        raise
    try:
        yield tmp
        if verify is not None:
            verify(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if no_space(exc) and not isinstance(exc, NoSpaceError):
            raise no_space_error(path) from None
        raise


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_path`)."""
    return write_bytes(path, text.encode("utf-8"))


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically, flushed to disk before the rename."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return path


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


def _stat_problem(exc: OSError, p: Path) -> str:
    """What a failed ``stat`` of ``p`` means, for a user."""
    if exc.errno == errno.ELOOP:
        return "is a link loop (it leads back to itself)"
    if exc.errno == errno.ENOTDIR:
        return "cannot exist: a part of its path is a file, not a folder"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "cannot be reached (permission denied)"
    if exc.errno == errno.ENOENT and p.is_symlink():
        return f"is a link to {os.readlink(p)}, which does not exist"
    if exc.errno == errno.ENOENT:
        return "does not exist"
    return f"cannot be read ({exc.strerror or exc})"


def check_input_file(path: str | os.PathLike, option: str, max_bytes: int | None = None) -> Path:
    """An input file that exists, is a file (not a folder, a device or a dangling link) and is readable.

    Args:
        path: The file.
        option: What named it, for the message (``"--targets"``).
        max_bytes: Largest size accepted (None: any).

    Raises:
        InvalidInputError: naming the option, the path and what is wrong.
    """
    p = Path(path).expanduser()
    try:
        st = p.stat()
    except OSError as exc:
        raise InvalidInputError(f"{option} {path} {_stat_problem(exc, p)}") from None
    if stat.S_ISDIR(st.st_mode):
        raise InvalidInputError(f"{option} {path} is a folder; give a file")
    if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) or stat.S_ISSOCK(st.st_mode):
        what = "a socket" if stat.S_ISSOCK(st.st_mode) else "a device"
        raise InvalidInputError(f"{option} {path} is {what}, not a file; give a file")
    if not os.access(p, os.R_OK):
        raise InvalidInputError(f"{option} {path} is not readable")
    if max_bytes is not None and stat.S_ISREG(st.st_mode) and st.st_size > max_bytes:
        raise InvalidInputError(f"{option} {path} has {st.st_size} bytes, more than such a file may have "
                                f"({max_bytes}); is it the right file?")
    return p


def check_output_file(path: str | os.PathLike, option: str, *, force: bool = False,
                      suffixes: Sequence[str] = (), inputs: Sequence[str | os.PathLike] = ()) -> Path:
    """Check an output file before any work starts, and return it.

    Args:
        path: The file (e.g. the value of ``--report``).
        option: The option that named it, for the message (``"--report"``).
        force: Whether an existing file may be replaced.
        suffixes: Allowed suffixes (lower case, with the dot), or empty for any.
        inputs: Paths the command reads; the output may not be one of them.

    Raises:
        OutputPathError: naming the option and what to fix.
    """
    p = Path(path).expanduser()
    if suffixes and p.suffix.lower() not in suffixes:
        raise OutputPathError(f"{option} {path}: the file name must end in {' or '.join(suffixes)}")
    for src in inputs:
        if src is not None and _same_file(p, Path(src).expanduser()):
            raise OutputPathError(f"{option} {path} is also an input of this command; choose another file")
    if p.is_dir():
        raise OutputPathError(f"{option} {path} is a folder; give a file name inside it")
    parent = p.parent
    if not parent.is_dir():
        what = "is a file" if parent.exists() else "does not exist"
        raise OutputPathError(f"{option} {path}: the folder {parent} {what}; create it or choose another path")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"{option} {path}: the folder {parent} is not writable")
    if p.exists() and not force:
        raise OutputPathError(f"{option} {path} exists; pass --force to replace it, or choose another file")
    return p


def _run_name(name: object) -> bool:
    """A name a run may write: a plain file name or a relative ``a/b/c`` path inside the folder.

    No absolute path, no ``..`` or ``.`` part, no hidden part (temporary files, staging folders),
    not the manifest or the lock.
    """
    if not isinstance(name, str) or not name or name in (MANIFEST, LOCK) or "\\" in name:
        return False
    parts = name.split("/")
    return all(p and not p.startswith(".") for p in parts)


def _inside(out: Path, path: Path) -> bool:
    """Whether ``path``'s folder is ``out`` or below it (no sub-folder is a link out of it)."""
    try:
        return path.parent.resolve().is_relative_to(out.resolve())
    except (OSError, RuntimeError):  # RuntimeError: a link loop (Python < 3.13)
        return False


def _lstat(path: Path) -> os.stat_result | None:
    try:
        return os.lstat(path)
    except OSError:
        return None


def _blocked_folder(out: Path, name: str) -> str | None:
    """The first folder part of ``name`` below ``out`` that is a link or not a folder, or None.

    A part that does not exist yet is fine (the run creates it); nothing is followed.
    """
    parts = name.split("/")[:-1]
    for i in range(len(parts)):
        rel = "/".join(parts[:i + 1])
        st = _lstat(out / rel)
        if st is None:
            return None
        if not stat.S_ISDIR(st.st_mode):
            return rel
    return None


def _plain_file(out: Path, name: str) -> bool:
    """Whether ``name`` is a regular file reached from ``out`` through real folders only (no link)."""
    if _blocked_folder(out, name) is not None:
        return False
    st = _lstat(out / name)
    return st is not None and stat.S_ISREG(st.st_mode)


def _matches(out: Path, pattern: str) -> tuple[list[str], list[str]]:
    """The entries below ``out`` that match ``pattern`` (``*_boxplots.png``, ``cells/*/*/*``), walking
    no link and no hidden name, and the links (or files) met where the pattern needs a folder."""
    parts = pattern.split("/")
    found: list[str] = []
    blocked: list[str] = []

    def walk(folder: Path, rel: tuple[str, ...], i: int) -> None:
        try:
            entries = sorted(os.scandir(folder), key=lambda e: e.name)
        except OSError:
            return
        for entry in entries:
            if entry.name.startswith(".") or not fnmatch.fnmatchcase(entry.name, parts[i]):
                continue
            name = "/".join((*rel, entry.name))
            if i == len(parts) - 1:
                if not entry.is_dir(follow_symlinks=False):
                    found.append(name)
            elif entry.is_dir(follow_symlinks=False):
                walk(Path(entry.path), (*rel, entry.name), i + 1)
            else:
                blocked.append(name)

    walk(out, (), 0)
    return found, blocked


def read_manifest(folder: str | os.PathLike) -> dict | None:
    """The manifest of a run folder, or None if it has none (or an unreadable one)."""
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("files"), list):
        return None
    # Only names inside the folder: a tampered manifest must not delete files elsewhere.
    data["files"] = [f for f in data["files"] if _run_name(f) and _inside(Path(folder), Path(folder) / f)]
    return data


# -- the lock's holder -----------------------------------------------------------------------------
_HELD: set = set()  # the lock files this process holds


def _close_inherited_locks() -> None:
    """In a forked child (a pool's worker): close the inherited lock files, so that the lock lives
    and dies with the run's own process, not with workers that outlive it."""
    for fh in list(_HELD):
        with contextlib.suppress(OSError):
            fh.close()
    _HELD.clear()


os.register_at_fork(after_in_child=_close_inherited_locks)


def _proc_stat(pid: int) -> list[str] | None:
    """The fields of ``/proc/PID/stat`` after the command name (state first), or None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rfind(")") + 2:].split()


def _holder() -> dict:
    """Who holds a lock: this process, its start time (so a reused pid is not taken for it) and host."""
    fields = _proc_stat(os.getpid())
    return {"pid": os.getpid(), "start": fields[19] if fields else None, "host": socket.gethostname()}


def _holder_alive(record: object) -> bool:
    """Whether the process a lock file names may still be running (True when in doubt)."""
    if not isinstance(record, dict) or not isinstance(record.get("pid"), int) or record["pid"] <= 0:
        return True  # written by an older mccb, or not yet written: assume a live holder
    if record.get("host") != socket.gethostname():
        return True  # another machine's process (a shared file system): cannot tell
    pid = record["pid"]
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    fields = _proc_stat(pid)
    if fields is None:
        return True
    if fields[0] in ("Z", "X"):  # exited, not yet reaped
        return False
    return record.get("start") is None or fields[19] == record["start"]


class RunFolder:
    """An output folder that knows which files its runs wrote (a context manager).

    Entering it (before the long work starts): creates the folder if missing, takes
    the exclusive lock, and refuses a folder where the run would write a file mccb did
    not write (a ``planned`` name or a ``patterns`` match that no manifest lists) or
    through a link, and -- unless ``force`` -- a folder that holds an earlier run (the
    files its manifest lists). With ``force`` the earlier run's files are removed
    first (only those, each a plain file inside the folder), so an interrupted run
    never leaves the old report beside new files. Leaving it normally writes the
    manifest; leaving it by an exception (or Ctrl-C, or a signal) removes what this run
    wrote, and the folder itself if this run created it.

    Names are plain file names, or relative paths (``cells/picking/mccb/scene_00.json``)
    whose sub-folders are created as needed and removed again when a removal leaves
    them empty. No link is followed: a sub-folder that is a link is refused.

    Args:
        out: The folder (``--out``).
        force: Replace an earlier run (``--force``).
        planned: Names the run is going to write (known in advance).
        patterns: Glob patterns of names it may write that are not known in advance
            (e.g. ``*_boxplots.png``, or ``cells/*/*/*`` for files in sub-folders): a match
            that no manifest lists is a file mccb did not write, and the folder is refused.
        command: Recorded in the manifest.
        option: The option that named the folder, for messages.
        inputs: Files the run reads; refused if the run would replace or remove one.
    """

    def __init__(self, out: str | os.PathLike, force: bool = False, planned: Sequence[str] = (),
                 patterns: Sequence[str] = (), command: str = "mccb", option: str = "--out",
                 inputs: Sequence[str | os.PathLike] = ()):
        self.out = Path(out).expanduser()
        self.force = bool(force)
        self.planned = list(planned)
        self.patterns = list(patterns)
        self.command = command
        self.option = option
        self.inputs = [Path(p).expanduser() for p in inputs if p is not None]
        self.written: list[str] = []
        self._lock_fh = None
        self._created = False
        self._owns_manifest = False  # the folder's manifest is this run's (not an earlier run's)

    # -- entering ---------------------------------------------------------------------------
    def __enter__(self) -> "RunFolder":
        out = self.out
        if out.is_symlink() and not out.exists():  # a dangling link or a link loop
            try:
                os.stat(out)
            except OSError as exc:
                raise OutputPathError(f"{self.option} {out} {_stat_problem(exc, out)}") from None
        if out.exists() and not out.is_dir():
            raise OutputPathError(f"{self.option} {out} is a file, not a folder")
        if not out.exists():
            parent = next((p for p in out.parents if p.exists()), None)
            if parent is not None and not parent.is_dir():
                raise OutputPathError(f"{self.option} {out}: {parent} is a file, not a folder")
            try:
                out.mkdir(parents=True)
                self._created = True
            except FileExistsError:
                pass
            except OSError as exc:
                if no_space(exc):
                    raise no_space_error(out) from None
                raise OutputPathError(f"cannot create the output folder {out}: {exc.strerror or exc}") from None
        if not os.access(out, os.W_OK | os.X_OK):
            self._cleanup_folder()
            raise OutputPathError(f"the output folder {out} is not writable")
        try:
            self._lock()
            self._remove_leftovers()
            earlier = self._check_folder()
            for name in earlier:  # --force: the old report goes first, before any new file exists
                self._remove(name)
            self._write_manifest(complete=False)
        except BaseException:
            self._release(failed=True)
            raise
        return self

    def _lock(self) -> None:
        """Take ``LOCK`` exclusively (non-blocking); it is removed again when the run ends.

        A lock file that a finishing run unlinked between our ``open`` and ``flock`` is
        not the folder's lock any more: check the locked inode is still the one at the
        path, and retry if not. A lock held although the process it names has died (its
        workers, or anything else it started, kept the file open) is taken over.
        """
        path = self.out / LOCK
        for _ in range(100):
            try:
                fh = open(path, "a+")
            except OSError as exc:
                if no_space(exc):
                    raise no_space_error(path) from None
                raise OutputPathError(f"cannot write in the output folder {self.out}: {exc.strerror or exc}") \
                    from None
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    fh.close()
                    raise
                if _holder_alive(self._read_holder(fh)):
                    fh.close()
                    raise OutputLockedError(f"another mccb run is writing into {self.out} (it holds {LOCK}); "
                                            f"wait for it to finish or choose another {self.option}") from None
                self._take_over(fh, path)
                fh.close()
                continue
            try:
                same = os.path.samestat(os.fstat(fh.fileno()), os.stat(path))
            except FileNotFoundError:
                same = False
            if same:
                fh.seek(0)
                fh.truncate()
                fh.write(json.dumps(_holder()) + "\n")
                fh.flush()
                self._lock_fh = fh
                _HELD.add(fh)
                return
            fh.close()
        raise OutputLockedError(f"could not take the lock {path}; another mccb run keeps replacing it")

    @staticmethod
    def _read_holder(fh) -> object:
        try:
            fh.seek(0)
            return json.loads(fh.read(4096) or "null")
        except (OSError, ValueError):
            return None

    def _take_over(self, fh, path: Path) -> None:
        """Remove a dead holder's lock file (if it is still the one at ``path``), under the folder's
        own flock, so two runs taking it over at once cannot remove each other's new lock."""
        folder = os.open(self.out, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(folder, fcntl.LOCK_EX)
            with contextlib.suppress(FileNotFoundError):
                if os.path.samestat(os.fstat(fh.fileno()), os.stat(path)):
                    path.unlink()
        finally:
            os.close(folder)  # releases the folder's flock

    def _remove_leftovers(self) -> None:
        """Scratch folders and manifest drafts of a run that was killed outright (SIGKILL, power
        loss): only mccb makes names with these prefixes, and no run is writing (we hold the lock)."""
        with contextlib.suppress(OSError):
            for entry in os.scandir(self.out):
                if entry.name.startswith(STAGING_PREFIX) and entry.is_dir(follow_symlinks=False):
                    shutil.rmtree(entry.path, ignore_errors=True)
                elif entry.name.startswith(MANIFEST_TMP_PREFIX) and entry.is_file(follow_symlinks=False):
                    os.unlink(entry.path)

    def _check_folder(self) -> list[str]:
        """The earlier run's files to remove; raises if the folder cannot be used as it is."""
        out = self.out
        manifest = read_manifest(out)
        listed = [n for n in (manifest["files"] if manifest else []) if os.path.lexists(out / n)]
        earlier = [n for n in listed if _plain_file(out, n)]
        foreign = {n for n in listed if n not in earlier}  # replaced by a link or a folder since
        blocked = {b for n in self.planned if (b := _blocked_folder(out, n)) is not None}
        foreign.update(n for n in self.planned if os.path.lexists(out / n) and n not in earlier
                       and _blocked_folder(out, n) is None)
        for pattern in self.patterns:
            found, links = _matches(out, pattern)
            foreign.update(n for n in found if n not in earlier)
            blocked.update(links)
        if blocked:
            name = sorted(blocked)[0]
            what = "a link" if (out / name).is_symlink() else "not a folder"
            raise OutputPathError(f"{out / name} is {what}; mccb writes only inside {self.option} and follows no "
                                  f"link out of it: remove it, or choose another {self.option}")
        for src in self.inputs:
            hit = next((n for n in {*earlier, *self.planned} if _same_file(out / n, src)), None)
            if hit is not None:
                raise OutputPathError(f"{src} is an input of this run, but the run would replace "
                                      f"{out / hit}; choose another {self.option} or move the input")
        if foreign:
            raise OutputPathError(f"{out} holds files mccb did not write where this run writes ({_shown(foreign)}); "
                                  f"move them away or choose another {self.option} (--force replaces only the files "
                                  "an earlier mccb run's manifest lists)")
        if earlier and not self.force:
            what = "an earlier run" if manifest.get("complete") else "an earlier, unfinished run"
            raise OutputPathError(f"{out} already holds {what} ({_shown(earlier)}); pass --force to replace "
                                  f"it, or choose another {self.option}")
        return sorted(earlier)

    # -- writing ----------------------------------------------------------------------------
    def path(self, name: str) -> Path:
        """The final path of ``name`` in the folder (not yet recorded as written)."""
        if not _run_name(name):
            raise ValueError(f"not a file name or a relative a/b path inside the folder: {name!r}")
        path = self.out / name
        if "/" in name and (_blocked_folder(self.out, name) is not None or not _inside(self.out, path)):
            raise OutputPathError(f"{name!r} leads out of the folder {self.out} (a sub-folder is a link or a file)")
        return path

    def _target(self, name: str) -> Path:
        """:meth:`path`, its sub-folders created (each a real folder, no link), and not a file this run
        did not write."""
        path = self.path(name)
        parts = name.split("/")[:-1]
        for i in range(len(parts)):
            folder = self.out.joinpath(*parts[:i + 1])
            with contextlib.suppress(FileExistsError):
                try:
                    folder.mkdir()
                except OSError as exc:
                    if no_space(exc):
                        raise no_space_error(folder) from None
                    raise
            st = _lstat(folder)
            if st is None or not stat.S_ISDIR(st.st_mode):  # a link made in the meantime
                raise OutputPathError(f"{name!r} leads out of the folder {self.out} (a sub-folder is a link or a file)")
        if os.path.lexists(path) and name not in self.written:
            raise OutputPathError(f"{path} appeared during the run and mccb did not write it; it is left as it is "
                                  f"(move it away and run again)")
        return path

    def _remove(self, name: str) -> None:
        """Remove ``name`` (a plain file inside the folder, reached through no link) and the sub-folders
        its removal leaves empty (never ``out`` itself)."""
        if not _plain_file(self.out, name):
            return
        path = self.out / name
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
        for parent in path.parents:
            if parent == self.out or not _inside(self.out, parent):
                break
            try:
                parent.rmdir()  # only if empty
            except OSError:
                break

    @contextlib.contextmanager
    def file(self, name: str, verify: Callable[[Path], None] | None = None) -> Iterator[Path]:
        """Yield a temporary path for ``name``; on success (and ``verify(tmp)`` passing, if given) it is
        renamed into place and recorded."""
        final = self._target(name)
        with atomic_path(final, verify=verify) as tmp:
            yield tmp
        self._record(name)

    def write_text(self, name: str, text: str) -> Path:
        """Write ``name`` atomically and record it."""
        path = write_text(self._target(name), text)
        self._record(name)
        return path

    def adopt(self, tmp: str | os.PathLike, name: str) -> Path:
        """Move a finished file (in the same file system) into the folder as ``name`` and record it."""
        final = self._target(name)
        os.replace(tmp, final)
        self._record(name)
        return final

    @contextlib.contextmanager
    def staging(self) -> Iterator[Path]:
        """A hidden scratch folder inside the run folder, for writers that name their own files.

        Every file left in it when the block succeeds is moved into the run folder and
        recorded, under the same relative path (sub-folders included; links are not
        followed nor moved); the scratch folder is removed in any case.
        """
        tmpdir = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=self.out))
        try:
            yield tmpdir
            for root, dirs, files in os.walk(tmpdir):  # followlinks=False
                dirs.sort()
                for f in sorted(files):
                    p = Path(root) / f
                    if p.is_file() and not p.is_symlink():
                        self.adopt(p, p.relative_to(tmpdir).as_posix())
        finally:
            shutil.rmtree(tmpdir, ignore_errors=True)

    def _record(self, name: str) -> None:
        if name not in self.written:
            self.written.append(name)
            self._write_manifest(complete=False)  # a killed run still names its files

    def _write_manifest(self, complete: bool) -> None:
        data = {"schema": MANIFEST_SCHEMA, "command": self.command, "complete": complete,
                "files": sorted(self.written)}
        write_text(self.out / MANIFEST, json.dumps(data, indent=1) + "\n")
        self._owns_manifest = True

    # -- leaving ----------------------------------------------------------------------------
    def __exit__(self, exc_type, exc, tb) -> None:
        self._release(failed=exc_type is not None)

    def _release(self, failed: bool) -> None:
        try:
            if self._lock_fh is not None:
                if failed:
                    for name in self.written:
                        with contextlib.suppress(OSError):
                            self._remove(name)
                    self.written.clear()
                    if self._owns_manifest:
                        with contextlib.suppress(OSError):
                            (self.out / MANIFEST).unlink()
                else:
                    self._write_manifest(complete=True)
        finally:
            if self._lock_fh is not None:
                with contextlib.suppress(OSError):
                    (self.out / LOCK).unlink()  # still ours: we hold it
                _HELD.discard(self._lock_fh)
                self._lock_fh.close()
                self._lock_fh = None
            if failed:
                self._cleanup_folder()

    def _cleanup_folder(self) -> None:
        """Remove the folder again if this run created it and left nothing of value in it."""
        if not self._created:
            return
        with contextlib.suppress(OSError):
            self.out.rmdir()  # only if empty


def _shown(names) -> str:
    names = sorted(names)
    return ", ".join(names[:4]) + (f", ... ({len(names)} in all)" if len(names) > 4 else "")
