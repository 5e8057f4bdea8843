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
import shutil
import sys
import tempfile
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from mccb.cli import main as mccb_main
from readme_splice import update

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "sim"
README = ROOT / "README.md"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail-dir", default=None)
    parser.add_argument("--scenes", type=int, default=10)
    args = parser.parse_args()
    DOCS.mkdir(parents=True, exist_ok=True)
    blocks = {}
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        rc = mccb_main(["run", "picking", "--out", str(run_dir)])
        if rc != 0:
            return rc
        report = json.loads((run_dir / "report.json").read_text())
        frames = iio.imread(run_dir / "scene_00.mp4")
        t_pick = report["scenes"][0]["report"]["via_points"][1]["time_s"]
        k = min(len(frames) - 1, int(round(t_pick * 30)) + 8)
        iio.imwrite(DOCS / "picking_frame.png", np.ascontiguousarray(frames[k]), optimize=True)
        blocks["sim:run"] = (f"`mccb run picking`: success rate {report['success_rate']:.0%} over "
                             f"{report['n_scenes']} new scenes, {report['timings_s']['total']:.1f} s.")
        for source in ("embedded", "rail"):
            out = Path(tmp) / source
            argv = ["benchmark", "sim", "--scenes", str(args.scenes), "--source", source, "--out", str(out)]
            if args.rail_dir and source == "rail":
                argv += ["--rail-dir", args.rail_dir]
            rc = mccb_main(argv)
            if rc != 0:
                return rc
            dest = DOCS / source
            dest.mkdir(exist_ok=True)
            for name in ("benchmark.md", "benchmark.csv"):
                shutil.copy(out / name, dest / name)
            blocks[f"sim:{source}"] = (out / "benchmark.md").read_text()
    update(README, blocks)
    print(f"wrote {DOCS} and the README's sim tables")
    return 0


if __name__ == "__main__":
    sys.exit(main())
