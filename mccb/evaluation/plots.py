"""Figures of an evaluation (matplotlib, Agg canvas; no display needed).

* :func:`boxplot_figure`: one figure per dataset, a panel per metric and a box
  per method, median line and mean star, as the paper's Figs. 4, 7, 8, 9;
* :func:`lasa_figure`: the 25 LASA shapes in a grid, :func:`rail_figure`: one
  RAIL skill in 3-D; demonstrations grey, MCCB reproductions blue, GMR mean
  dashed red, starts as black squares, goals as black stars and via points
  as circles (Figs. 3, 6).

Figures are built on :class:`matplotlib.figure.Figure` with an Agg canvas,
so importing this module neither changes the global backend nor needs a display.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from mccb.evaluation.protocol import METHODS, Score, SkillResult, metric_names, via_nodes_of
from mccb.evaluation.report import method_label, metric_label
from mccb.parallel import run_ordered
from mccb.scoring import METRICS

__all__ = ["boxplot_figure", "lasa_figure", "rail_figure", "write_figures", "BOX_METRICS_EXCLUDED"]

#: Not drawn as boxes: the constraint metrics (kind "constraint"), which the MCCB
#: presets meet to round-off (see the tables).
BOX_METRICS_EXCLUDED = tuple(m for m in METRICS if METRICS[m].kind == "constraint")

_DEMO = dict(color="0.6", lw=0.8)
_REPRO = dict(color="tab:blue", lw=1.0)
_MEAN = dict(color="tab:red", lw=1.2, ls="--")
_PROTOCOL_NOTE = {"train": "training protocol", "loo": "leave-one-out, held-out demonstrations"}


def _save(fig: Figure, path: Path, dpi: int) -> None:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)


def boxplot_figure(dataset: str, scores: Sequence[Score], protocol: str, path: Path, dpi: int = 80) -> None:
    """Box plots of one dataset's scores: a panel per metric, a box per method (log scale)."""
    metrics_ = [m for m in metric_names(dataset) if METRICS[m].kind != "constraint"]
    values: dict[tuple[str, str], list[float]] = {}
    for s in scores:
        if s.dataset == dataset:
            values.setdefault((s.method, s.metric), []).append(s.value)
    methods = [m for m in METHODS if any((m, k) in values for k in metrics_)]
    fig = Figure(figsize=(3.1 * len(metrics_), 3.3), layout="constrained")
    axes = fig.subplots(1, len(metrics_), squeeze=False)[0]
    for ax, metric in zip(axes, metrics_):
        data = [np.asarray(values.get((m, metric), [np.nan])) for m in methods]
        ax.boxplot(data, showmeans=True, whis=1.5,
                   medianprops=dict(color="tab:red"),
                   meanprops=dict(marker="*", markerfacecolor="saddlebrown", markeredgecolor="saddlebrown",
                                  markersize=7),
                   flierprops=dict(marker=".", markersize=3, markerfacecolor="0.4", markeredgecolor="0.4"))
        ax.set_xticks(range(1, len(methods) + 1), [method_label(m) for m in methods], rotation=45, ha="right",
                      fontsize=8)
        ax.set_yscale("log")
        finite = np.concatenate([d[np.isfinite(d) & (d > 0)] for d in data] + [np.ones(0)])
        decades = np.log10(finite.max() / finite.min()) if finite.size else 0.0
        subs = (1.0, 2.0, 5.0) if decades < 3 else (1.0,)
        ax.yaxis.set_major_locator(LogLocator(base=10, subs=subs, numticks=12))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_title(metric_label(metric), fontsize=10)
        ax.tick_params(axis="y", labelsize=8)
        ax.grid(axis="y", alpha=0.3, which="major")
    fig.suptitle(f"{dataset} ({_PROTOCOL_NOTE[protocol]}): median red, mean star", fontsize=10)
    _save(fig, path, dpi)


def _draw_skill(ax, result: SkillResult) -> None:  # type: ignore[no-untyped-def]
    """Demonstrations, MCCB reproductions, GMR mean, starts, goals and via points on one axes."""
    D = result.demos
    X = result.reproductions.get("mccb")
    for demo in D:
        ax.plot(*demo.T, **_DEMO)
    if X is not None:
        for rep in X:
            ax.plot(*rep.T, **_REPRO)
    ax.plot(*result.gmr_mean.T, **_MEAN)
    starts, goals = D[:, 0], D[:, -1]
    ax.scatter(*starts.T, marker="s", s=12, color="k", zorder=3)
    ax.scatter(*goals.T, marker="*", s=30, color="k", zorder=3)
    nodes = list(via_nodes_of(result.task.dataset))
    if nodes:
        ax.scatter(*D[:, nodes].reshape(-1, D.shape[2]).T, marker="o", s=12, facecolors="none",
                   edgecolors="k", zorder=3)


def lasa_figure(results: Sequence[SkillResult], protocol: str, path: Path, dpi: int = 55) -> None:
    """All LASA shapes in a grid (5 columns)."""
    n = len(results)
    cols = min(5, n)
    rows = int(np.ceil(n / cols))
    fig = Figure(figsize=(2.0 * cols, 2.0 * rows + 0.4), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, result in zip(axes, results):
        _draw_skill(ax, result)
        ax.set_title(result.task.skill, fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_aspect("equal", adjustable="datalim")
    for ax in axes[n:]:
        ax.set_axis_off()
    fig.suptitle(f"LASA, MCCB ({_PROTOCOL_NOTE[protocol]}): demonstrations grey, reproductions blue, "
                 "GMR mean dashed red", fontsize=9)
    _save(fig, path, dpi)


def rail_figure(result: SkillResult, protocol: str, path: Path, dpi: int = 80) -> None:
    """One RAIL skill in 3-D."""
    fig = Figure(figsize=(5.6, 4.8), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    _draw_skill(ax, result)
    ax.set_xlabel("x [m]", fontsize=8)
    ax.set_ylabel("y [m]", fontsize=8)
    ax.set_zlabel("z [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    via = ", via points o" if via_nodes_of(result.task.dataset) else ""
    ax.set_title(f"{result.task.skill}, MCCB ({_PROTOCOL_NOTE[protocol]})\n"
                 f"demonstrations grey, reproductions blue, GMR mean dashed red{via}", fontsize=8)
    _save(fig, path, dpi)


def _draw(job: tuple) -> str:
    """One figure of :func:`write_figures` (a module-level function: a pool task)."""
    kind, dataset, payload, protocol, path = job
    if kind == "boxplots":
        boxplot_figure(dataset, payload, protocol, Path(path))
    elif dataset == "lasa":
        lasa_figure(payload, protocol, Path(path))
    else:
        rail_figure(payload[0], protocol, Path(path))
    return path


def write_figures(results: Sequence[SkillResult], scores: Sequence[Score], protocol: str, out: Path,
                  workers: int = 1) -> list[Path]:
    """Write ``<dataset>_boxplots.png`` and ``<dataset>_qualitative.png`` per dataset; returns the paths.

    The figures are drawn on ``workers`` processes side by side (:func:`mccb.parallel.run_ordered`):
    the same files as drawn one after the other here, in a fraction of the wall time.
    """
    jobs = []
    for dataset in dict.fromkeys(r.task.dataset for r in results):
        mine = [sc for sc in scores if sc.dataset == dataset]
        subset = [r for r in results if r.task.dataset == dataset]
        jobs.append(("boxplots", dataset, mine, protocol, str(out / f"{dataset}_boxplots.png")))
        jobs.append(("qualitative", dataset, subset, protocol, str(out / f"{dataset}_qualitative.png")))
    return [Path(p) for p in run_ordered(_draw, jobs, workers)]
