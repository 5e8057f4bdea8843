#!/usr/bin/env python3
"""Regenerate the committed results: ``docs/evaluation/`` and the tables of the README's Results section.

Runs ``mccb evaluate all --protocol loo`` and ``mccb evaluate all`` (training
protocol) into a temporary folder, copies the small files they wrote
(``summary.md``, ``summary.csv``, ``weights.csv`` and the box plots) to
``docs/evaluation/<protocol>/``, and replaces the tables in README.md between the
markers ``<!-- results:<protocol>:begin -->`` and ``<!-- results:<protocol>:end -->``
with the tables of that ``summary.md``. Nothing is typed by hand.

Usage (from the project root, about 6 minutes on two cores: the default MCCB chooses its GMM size
by leave-one-out inside every fold)::

    python scripts/make_results.py [--rail-dir DIR] [--workers N]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from mccb.cli import main as mccb_main
from mccb.evaluation.report import TABLES_BEGIN, TABLES_END
from readme_splice import update

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "evaluation"
README = ROOT / "README.md"
PROTOCOLS = ("loo", "train")
COPIED = ("summary.md", "summary.csv", "weights.csv", "*_boxplots.png")
MAX_PNG_BYTES = 200_000


def tables_of(summary_md: str) -> str:
    """The tables (headings demoted to ####) and the wall-time line of a summary.md."""
    start = summary_md.index(TABLES_BEGIN) + len(TABLES_BEGIN)
    block = summary_md[start:summary_md.index(TABLES_END)].strip("\n")
    block = "\n".join("#### " + line[3:] if line.startswith("## ") else line for line in block.splitlines())
    wall = next(line for line in summary_md.splitlines() if line.startswith("Wall time:"))
    return f"{block}\n\n{wall}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail-dir", default=None, help="folder of the RAIL .mat files")
    parser.add_argument("--workers", default=None, help="worker processes")
    args = parser.parse_args(argv)
    extra = (["--rail-dir", args.rail_dir] if args.rail_dir else []) + (
        ["--workers", args.workers] if args.workers else [])
    blocks = {}
    with tempfile.TemporaryDirectory() as tmp:
        for protocol in PROTOCOLS:
            out = Path(tmp) / protocol
            rc = mccb_main(["evaluate", "all", "--protocol", protocol, "--out", str(out), "--quiet", *extra])
            if rc != 0:
                return rc
            target = DOCS / protocol
            if target.exists():
                shutil.rmtree(target)
            target.mkdir(parents=True)
            for pattern in COPIED:
                for path in sorted(out.glob(pattern)):
                    shutil.copy2(path, target / path.name)
                    if path.suffix == ".png" and path.stat().st_size > MAX_PNG_BYTES:
                        print(f"make_results: warning: {path.name} is {path.stat().st_size} bytes", file=sys.stderr)
            blocks[f"results:{protocol}"] = tables_of((out / "summary.md").read_text(encoding="utf-8"))
            print(f"make_results: wrote {target.relative_to(ROOT)}/")
    update(README, blocks)
    print("make_results: updated the tables in README.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
