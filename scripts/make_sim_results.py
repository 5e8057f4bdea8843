#!/usr/bin/env python3
"""Regenerate the README's sim results: a frame of the main job's video and the success-rate tables.

1. Runs ``mccb run picking`` (the Quick start's main job) into a temporary folder and saves a
   frame of its video (the moment of the second pick) as ``docs/sim/picking_frame.png``.
2. Runs ``mccb benchmark sim`` on the embedded demonstrations and on the RAIL recordings
   (``--source rail``), 10 new scenes per skill, and copies ``benchmark.md``/``.csv`` to
   ``docs/sim/<source>/``.
3. Replaces the README's text between ``<!-- sim:<source>:begin -->`` and
   ``<!-- sim:<source>:end -->`` with that table. Nothing is typed by hand.

Usage (from the project root, about 3 minutes on two cores)::

    python scripts/make_sim_results.py [--rail-dir DIR] [--scenes 10]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import tempfile
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from mccb.cli import main as mccb_main

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "sim"
README = ROOT / "README.md"


def splice(text: str, key: str, block: str) -> str:
    begin, end = f"<!-- sim:{key}:begin -->", f"<!-- sim:{key}:end -->"
    pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise SystemExit(f"README.md has no {begin} ... {end} markers")
    return pattern.sub(lambda _m: f"{begin}\n{block.strip()}\n{end}", text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail-dir", default=None)
    parser.add_argument("--scenes", type=int, default=10)
    args = parser.parse_args()
    DOCS.mkdir(parents=True, exist_ok=True)
    readme = README.read_text()
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        assert mccb_main(["run", "picking", "--out", str(run_dir)]) == 0
        report = json.loads((run_dir / "report.json").read_text())
        frames = iio.imread(run_dir / "scene_00.mp4")
        t_pick = report["scenes"][0]["report"]["via_points"][1]["time_s"]
        k = min(len(frames) - 1, int(round(t_pick * 30)) + 8)
        iio.imwrite(DOCS / "picking_frame.png", np.ascontiguousarray(frames[k]), optimize=True)
        readme = splice(readme, "run", f"`mccb run picking`: success rate {report['success_rate']:.0%} over "
                                       f"{report['n_scenes']} new scenes, {report['timings_s']['total']:.1f} s.")
        for source in ("embedded", "rail"):
            out = Path(tmp) / source
            argv = ["benchmark", "sim", "--scenes", str(args.scenes), "--source", source, "--out", str(out)]
            if args.rail_dir and source == "rail":
                argv += ["--rail-dir", args.rail_dir]
            assert mccb_main(argv) == 0
            dest = DOCS / source
            dest.mkdir(exist_ok=True)
            for name in ("benchmark.md", "benchmark.csv"):
                shutil.copy(out / name, dest / name)
            readme = splice(readme, source, (out / "benchmark.md").read_text())
    README.write_text(readme)
    print(f"wrote {DOCS} and the README's sim tables")


if __name__ == "__main__":
    main()
