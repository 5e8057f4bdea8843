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
  those (and the files the new run is about to write); nothing else in the
  folder is touched. An exclusive lock (:data:`LOCK`, ``fcntl.flock``) keeps a
  second run out while one is writing. If the run fails or is interrupted, the
  files it wrote are removed again, so the folder never holds a mix of two runs
  or a complete-looking report of a run that did not finish.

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
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator, Sequence

from mccb.exceptions import InvalidInputError

__all__ = [
    "MANIFEST",
    "LOCK",
    "OutputPathError",
    "OutputLockedError",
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


class OutputPathError(InvalidInputError):
    """An output file or folder cannot be used: missing or unwritable folder, a folder given as a file, ..."""


class OutputLockedError(OutputPathError):
    """Another mccb run holds the lock of the output folder."""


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


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` when the block succeeds.

    Write the file to the yielded path with any writer (``np.savez``, ``scipy.io.savemat``,
    an MP4 encoder, ...). If the block raises -- a full disk, a bad value, Ctrl-C -- the
    temporary file is removed and ``path`` is left as it was (absent, or the old file).

    >>> import pathlib, tempfile
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.txt"
    >>> with atomic_path(p) as tmp:
    ...     _ = tmp.write_text("done")
    >>> p.read_text()
    'done'
    """
    path = Path(path)
    tmp = _tmp_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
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


def check_input_file(path: str | os.PathLike, option: str) -> Path:
    """An input file that exists and is a file; a folder is reported as a folder."""
    p = Path(path).expanduser()
    if p.is_dir():
        raise InvalidInputError(f"{option} {path} is a folder; give a file")
    if not p.exists():
        raise InvalidInputError(f"{option} {path} does not exist")
    if not os.access(p, os.R_OK):
        raise InvalidInputError(f"{option} {path} is not readable")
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
    except OSError:
        return False


def read_manifest(folder: str | os.PathLike) -> dict | None:
    """The manifest of a run folder, or None if it has none (or an unreadable one)."""
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("files"), list):
        return None
    # Only names inside the folder: a tampered manifest must not delete files elsewhere.
    data["files"] = [f for f in data["files"] if _run_name(f) and _inside(Path(folder), Path(folder) / f)]
    return data


class RunFolder:
    """An output folder that knows which files its runs wrote (a context manager).

    Entering it (before the long work starts): creates the folder if missing, takes
    the exclusive lock, and refuses -- unless ``force`` -- a folder that holds an
    earlier run (a manifest, or any ``planned`` name or ``patterns`` match). With
    ``force`` the earlier run's files are removed first, so an interrupted run
    never leaves the old report beside new files. Leaving it normally writes the
    manifest; leaving it by an exception (or Ctrl-C) removes what this run wrote,
    and the folder itself if this run created it.

    Names are plain file names, or relative paths (``cells/picking/mccb/scene_00.json``)
    whose sub-folders are created as needed and removed again when a removal leaves
    them empty.

    Args:
        out: The folder (``--out``).
        force: Replace an earlier run (``--force``).
        planned: Names the run is going to write (known in advance).
        patterns: Glob patterns of names it may write that are not known in advance
            (e.g. ``*_boxplots.png``, or ``cells/*/*/*`` for files in sub-folders); an earlier
            run's matches count as its files.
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
                raise OutputPathError(f"cannot create the output folder {out}: {exc.strerror or exc}") from None
        if not os.access(out, os.W_OK | os.X_OK):
            self._cleanup_folder()
            raise OutputPathError(f"the output folder {out} is not writable")
        try:
            self._lock()
            earlier = self._earlier_files()
            for src in self.inputs:
                hit = next((n for n in {*earlier, *self.planned} if _same_file(out / n, src)), None)
                if hit is not None:
                    raise OutputPathError(f"{src} is an input of this run, but the run would replace "
                                          f"{out / hit}; choose another {self.option} or move the input")
            if earlier and not self.force:
                shown = ", ".join(earlier[:4]) + (", ..." if len(earlier) > 4 else "")
                raise OutputPathError(f"{out} already holds an earlier run ({shown}); pass --force to replace "
                                      f"it, or choose another {self.option}")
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
        path, and retry if not.
        """
        import fcntl

        path = self.out / LOCK
        for _ in range(100):
            try:
                fh = open(path, "a")
            except OSError as exc:
                raise OutputPathError(f"cannot write in the output folder {self.out}: {exc.strerror or exc}") \
                    from None
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                fh.close()
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise OutputLockedError(f"another mccb run is writing into {self.out} (it holds {LOCK}); "
                                            f"wait for it to finish or choose another {self.option}") from None
                raise
            try:
                same = os.path.samestat(os.fstat(fh.fileno()), os.stat(path))
            except FileNotFoundError:
                same = False
            if same:
                self._lock_fh = fh
                return
            fh.close()
        raise OutputLockedError(f"could not take the lock {path}; another mccb run keeps replacing it")

    def _earlier_files(self) -> list[str]:
        manifest = read_manifest(self.out)
        names = set(manifest["files"]) if manifest else set()
        names.update(n for n in self.planned if (self.out / n).exists() and _inside(self.out, self.out / n))
        for pat in self.patterns:  # "*_boxplots.png", "cells/*/*/*": files, none hidden
            for p in self.out.glob(pat):
                rel = p.relative_to(self.out)
                if p.is_file() and not any(part.startswith(".") for part in rel.parts):
                    names.add(rel.as_posix())
        return sorted(n for n in names if (self.out / n).exists())

    # -- writing ----------------------------------------------------------------------------
    def path(self, name: str) -> Path:
        """The final path of ``name`` in the folder (not yet recorded as written)."""
        if not _run_name(name):
            raise ValueError(f"not a file name or a relative a/b path inside the folder: {name!r}")
        path = self.out / name
        if "/" in name and not _inside(self.out, path):
            raise ValueError(f"{name!r} leads out of the folder {self.out}")
        return path

    def _target(self, name: str) -> Path:
        """:meth:`path`, its sub-folders created."""
        path = self.path(name)
        if "/" in name:
            path.parent.mkdir(parents=True, exist_ok=True)
            if not _inside(self.out, path):  # a link made in the meantime
                raise ValueError(f"{name!r} leads out of the folder {self.out}")
        return path

    def _remove(self, name: str) -> None:
        """Remove ``name`` and the sub-folders its removal leaves empty (never ``out`` itself)."""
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
    def file(self, name: str) -> Iterator[Path]:
        """Yield a temporary path for ``name``; on success it is renamed into place and recorded."""
        final = self._target(name)
        with atomic_path(final) as tmp:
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
        recorded, under the same relative path (sub-folders included); the scratch folder
        is removed in any case.
        """
        tmpdir = Path(tempfile.mkdtemp(prefix=".mccb-staging-", dir=self.out))
        try:
            yield tmpdir
            for p in sorted(tmpdir.rglob("*")):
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
