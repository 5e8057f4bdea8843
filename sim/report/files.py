"""The files of a run folder (``mccb run``, a benchmark's cells): their names, and how they are written.

A run folder is one flat list of files: ``report.json``, ``skill.npz``, per scene
``scene_XX.json`` (``{"scene", "seed", "table_bound_used", "reproduction", "report"}``),
``scene_XX_trace.npz`` (:mod:`sim.report.traces`) and ``scene_XX.mp4``, the preprocessed
demonstrations ``demonstrations.npy`` (skill frame) and the page ``report.html`` with its
figures (:mod:`sim.report.html`). Every file is written atomically; given a
:class:`mccb.output.RunFolder` instead of a path, through it (so it is in the run's
manifest, replaced by ``--force`` and removed if the run fails). :func:`page_files` names
every file a run's page may write, for the run's ``planned`` names.

>>> scene_files(3)["json"]
'scene_03.json'
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from mccb.output import atomic_path, write_text
from sim.report.traces import encode_trace

__all__ = ["OutputFolder", "output_folder", "scene_files", "page_files", "scene_record", "save_demonstrations",
           "save_scene", "REPORT_NAME", "DEMOS_NAME", "FIGURE_NAMES", "CELLS_DIR", "RUN_JSON", "RUN_SCHEMA",
           "BENCHMARK_JSON", "BENCHMARK_CSV", "BENCHMARK_SCHEMA"]

#: The run's page.
REPORT_NAME = "report.html"
#: The preprocessed demonstrations (skill frame) the paths figure draws.
DEMOS_NAME = "demonstrations.npy"
#: The run-wide figures.
FIGURE_NAMES = ("fig_paths.png", "fig_via.png", "fig_weights.png")
#: Folder of a benchmark's per-(skill, method) results, under its output folder.
CELLS_DIR = "cells"
#: A run's report (``mccb run``; :mod:`sim.jobs.run`) and its schema.
RUN_JSON = "report.json"
RUN_SCHEMA = "mccb.sim.run/1"
#: A benchmark's tables (``mccb benchmark sim``; :mod:`sim.jobs.benchmark`): the rows and the
#: job's provenance as JSON (and its schema), the rows as CSV.
BENCHMARK_JSON = "benchmark.json"
BENCHMARK_CSV = "benchmark.csv"
BENCHMARK_SCHEMA = "mccb.sim.benchmark/1"


class OutputFolder:
    """Where a page reads (``path``) and writes (``file``, ``write_text``) its files.

    A plain folder gets atomic writes (:func:`mccb.output.atomic_path`); a
    :class:`mccb.output.RunFolder` records each file in the run's manifest.
    """

    def __init__(self, folder: "str | os.PathLike | Any"):
        self.run = None if isinstance(folder, (str, os.PathLike)) else folder
        self.path = Path(folder) if self.run is None else Path(self.run.out)

    @contextlib.contextmanager
    def file(self, name: str) -> Iterator[Path]:
        cm = atomic_path(self.path / name) if self.run is None else self.run.file(name)
        with cm as tmp:
            yield tmp

    def write_text(self, name: str, text: str) -> Path:
        if self.run is None:
            return write_text(self.path / name, text)
        return self.run.write_text(name, text)


def output_folder(folder: "str | os.PathLike | OutputFolder | Any") -> OutputFolder:
    return folder if isinstance(folder, OutputFolder) else OutputFolder(folder)


def scene_files(k: int) -> dict[str, str]:
    """File names of scene ``k``'s JSON, video, trace and figures (relative to the run folder)."""
    return {"json": f"scene_{k:02d}.json", "video": f"scene_{k:02d}.mp4", "trace": f"scene_{k:02d}_trace.npz",
            "paths_png": f"scene_{k:02d}_paths.png", "time_png": f"scene_{k:02d}_time.png"}


def page_files(n_scenes: int) -> list[str]:
    """Every name a run's page and its per-scene files may take (besides the videos), for ``planned``."""
    names = [DEMOS_NAME, REPORT_NAME, *FIGURE_NAMES]
    for k in range(n_scenes):
        f = scene_files(k)
        names += [f["json"], f["trace"], f["paths_png"], f["time_png"]]
    return names


def save_demonstrations(folder: "str | Path | Any", D: np.ndarray) -> None:
    """Write the preprocessed demonstrations (``DEMOS_NAME``) the paths figure draws."""
    with output_folder(folder).file(DEMOS_NAME) as tmp:
        np.save(tmp, np.asarray(D, float))


def save_scene(folder: "str | Path | Any", scene: dict[str, Any], trace: dict[str, np.ndarray] | None = None,
               trace_npz: bytes | None = None) -> None:
    """Write one scene's JSON (``{"scene", "seed", ..., "report"}``) and its trace into ``folder``.

    ``trace_npz``: the trace already encoded (:func:`sim.report.traces.encode_trace`, e.g. by the
    worker that tracked the scene), written as it is instead of compressing ``trace`` here.
    """
    folder = output_folder(folder)
    names = scene_files(int(scene["scene"]))
    folder.write_text(names["json"], json.dumps(scene, indent=1) + "\n")
    if trace_npz is None and trace is not None:
        trace_npz = encode_trace(trace)
    if trace_npz is not None:
        with folder.file(names["trace"]) as tmp:
            tmp.write_bytes(trace_npz)


def scene_record(k: int, seed: int, X: Any, table_bound_used: bool, report: dict[str, Any] | None) -> dict[str, Any]:
    """What ``scene_XX.json`` holds: scene ``k`` of ``seed``, its reproduction ``X`` and its sim report."""
    return {"scene": k, "seed": [seed, k], "table_bound_used": table_bound_used,
            "reproduction": np.asarray(X).tolist(), "report": report}
