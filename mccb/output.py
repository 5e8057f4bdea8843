"""Output folders of the commands: a new run is never mixed into an earlier one.

Example
-------
>>> import tempfile, pathlib
>>> out = pathlib.Path(tempfile.mkdtemp()) / "results"
>>> prepare_output_dir(out, force=False, found=[]) == out
True
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

from mccb.exceptions import InvalidInputError

__all__ = ["prepare_output_dir"]


def prepare_output_dir(out: str | os.PathLike, force: bool, found: Sequence[str]) -> Path:
    """Create the folder ``out`` for a run and return it.

    Args:
        out: The folder (``--out``).
        force: Replace an earlier run (``--force``).
        found: Files of an earlier run already in ``out`` (the caller knows its own).

    Raises:
        InvalidInputError: ``out`` is a file, holds an earlier run and ``force`` is
            off, or cannot be created or written.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"--out {out} is a file, not a folder")
    if found and not force:
        shown = ", ".join(found[:4]) + (", ..." if len(found) > 4 else "")
        raise InvalidInputError(
            f"{out} already holds an earlier run ({shown}); pass --force to replace it, or choose another --out"
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidInputError(f"cannot create the output folder {out}: {exc.strerror or exc}") from exc
    if not os.access(out, os.W_OK):
        raise InvalidInputError(f"the output folder {out} is not writable")
    return out
