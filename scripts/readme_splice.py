"""The one README splicer of the results scripts (make_results.py, make_sim_results.py).

Generated blocks live between two HTML comments, ``<!-- KEY:begin -->`` and
``<!-- KEY:end -->``; :func:`splice` replaces what lies between them.

>>> splice("a\\n<!-- x:begin -->\\nold\\n<!-- x:end -->\\nb", "x", "new\\n")
'a\\n<!-- x:begin -->\\nnew\\n<!-- x:end -->\\nb'
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["splice", "markers", "update"]


def markers(key: str) -> tuple[str, str]:
    """The begin and end markers of ``key`` (e.g. ``results:loo`` or ``sim:rail``)."""
    return f"<!-- {key}:begin -->", f"<!-- {key}:end -->"


def splice(text: str, key: str, block: str) -> str:
    """Replace the text between the markers of ``key`` with ``block`` (stripped), once.

    Raises:
        SystemExit: the markers are missing, out of order or repeated (names them).
    """
    begin, end = markers(key)
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise SystemExit(f"README.md needs exactly one {begin} followed by one {end}")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{block.strip()}\n{end}{tail}"


def update(readme: Path, blocks: dict[str, str]) -> None:
    """Splice every ``key -> block`` into ``readme`` and write it atomically."""
    from mccb.output import write_text

    text = readme.read_text(encoding="utf-8")
    for key, block in blocks.items():
        text = splice(text, key, block)
    write_text(readme, text)
