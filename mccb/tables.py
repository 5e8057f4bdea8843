"""Writing result tables: one CSV, Markdown and JSON writer for every command.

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
import json
import os
from pathlib import Path
from typing import IO, Any, Callable, Iterable, Sequence

__all__ = ["write_csv", "write_text", "write_json", "markdown_table"]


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


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path``; returns the path."""
    path = Path(path)
    path.write_text(text, encoding="utf-8")
    return path


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as indented JSON with a final newline; returns the path."""
    return write_text(path, json.dumps(data, indent=2) + "\n")


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[object]], align: Sequence[str] | None = None) -> str:
    """A Markdown table; ``align`` gives each column's rule (``"---"`` by default, e.g. ``"---:"``)."""
    rules = [a or "---" for a in (align or [""] * len(header))]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(rules) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
