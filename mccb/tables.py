"""Writing result tables: one CSV and Markdown writer for every command (files go through
:func:`mccb.output.write_text` / :func:`mccb.output.atomic_path`, which write atomically).

Floats in CSV files are written with :func:`repr` (the shortest form that reads
back to the same float) unless the caller gives another format, so equal files
mean bit-identical numbers.

>>> import io
>>> buf = io.StringIO()
>>> write_csv(buf, ("method", "value"), [("mccb", 0.1), ("dmp", 2)])
>>> buf.getvalue()
'method,value\\nmccb,0.1\\ndmp,2\\n'
>>> print(markdown_table(("method", "SSE"), [("MCCB", "1.2")], align=("", "---:")))
| method | SSE |
|---|---:|
| MCCB | 1.2 |
"""

from __future__ import annotations

import csv
import os
from typing import IO, Callable, Iterable, Sequence

__all__ = ["write_csv", "markdown_table"]


def write_csv(
    target: str | os.PathLike | IO[str],
    header: Sequence[str],
    rows: Iterable[Sequence[object]],
    float_format: Callable[[float], str] = repr,
    lineterminator: str = "\n",
) -> None:
    """Write a header and rows as CSV to a path or an open text file.

    Args:
        float_format: How floats are written (default :func:`repr`, exact).
        lineterminator: Line end (``"\\n"``; the sim benchmark keeps the csv module's ``"\\r\\n"``).
    """
    def emit(fh: IO[str]) -> None:
        writer = csv.writer(fh, lineterminator=lineterminator)
        writer.writerow(header)
        for row in rows:
            writer.writerow([float_format(x) if isinstance(x, float) else x for x in row])

    if hasattr(target, "write"):
        emit(target)  # type: ignore[arg-type]
        return
    with open(target, "w", newline="", encoding="utf-8") as fh:  # type: ignore[arg-type]
        emit(fh)


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[object]], align: Sequence[str] | None = None) -> str:
    """A Markdown table; ``align`` gives each column's rule (``"---"`` by default, e.g. ``"---:"``)."""
    rules = [a or "---" for a in (align or [""] * len(header))]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(rules) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
