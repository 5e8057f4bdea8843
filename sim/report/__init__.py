"""What a person looks at: report.html, its figures, the per-tick traces behind them, and videos.

==========================  ===========================================================
module                      what it holds
==========================  ===========================================================
:mod:`~sim.report.files`    a run folder's files: their names, and how each is written
:mod:`~sim.report.traces`   per-tick paths and contact forces of a rollout (``.npz``)
:mod:`~sim.report.figures`  the figures (matplotlib, Agg): paths, via points, weights, time
:mod:`~sim.report.html`     ``report.html`` of a run and of a benchmark
:mod:`~sim.report.video`    :class:`VideoRenderer`: offscreen MuJoCo rendering to MP4
:mod:`~sim.report.junit`    scene verdicts as JUnit XML, for CI dashboards
:mod:`~sim.report.compare`  two results read back and compared: ``mccb compare``
==========================  ===========================================================
"""

from __future__ import annotations

from sim.report.html import write_benchmark_report, write_run_report
from sim.report.video import VideoRenderer

__all__ = ["write_run_report", "write_benchmark_report", "VideoRenderer"]
