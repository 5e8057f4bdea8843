"""Figures of a run for its HTML report: small PNGs drawn with matplotlib's Agg backend.

Each function draws one figure into ``path`` and returns it:

* :func:`paths_figure` - demonstrations (grey) and reproductions (blue passed, red failed)
  in 3-D and in the three projections, with the via points and goals (skill frame);
* :func:`tracking_figure` - one scene's planned (yellow) and achieved (blue) tool path,
  3-D and projections (skill frame);
* :func:`timeseries_figure` - one scene's tracking error and contact forces (props, table)
  over time, with their limits drawn where the report has them;
* :func:`via_figure` - every scene's closest approach to each via point against the
  hit tolerance;
* :func:`weights_figure` - the cost balancing: ``alpha`` (eqs. 19-21), ``beta`` (eq. 18)
  and ``w = alpha / beta`` (eq. 17) per coordinate;
* :func:`stress_figure` - a stress sweep's axis: success against level per method, with the
  Wilson intervals and the margin's threshold.

Nothing here touches MuJoCo; the inputs are report dicts and trace arrays
(:mod:`sim.report.traces`).
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any, BinaryIO, Callable, Sequence

import numpy as np

__all__ = ["paths_figure", "tracking_figure", "timeseries_figure", "via_figure", "weights_figure",
           "stress_figure", "limit_of", "png_bytes", "preload", "DPI"]

#: Resolution of the PNGs (dots per inch); figure sizes are in inches.
DPI = 90
PLANNED = "#e6b800"
ACHIEVED = "#1a73e8"
FAILED = "#d93025"
#: Demonstrations: dark grey, dashed and drawn over the reproductions, so they show where both overlap.
DEMO = "#3c4043"
COORDS = ("cartesian", "tangent", "laplacian")
#: Title height in axes coordinates, given so matplotlib does not place each title by
#: measuring the tick labels under it (no figure here has ticks above its axes, so the
#: title sits where it would anyway); that measuring was a fifth of a figure's drawing.
TITLE_Y = 1.0
_PROJ = ((0, 1, "x (m)", "y (m)", "top (x-y)"), (0, 2, "x (m)", "z (m)", "front (x-z)"),
         (1, 2, "y (m)", "z (m)", "side (y-z)"))


def _plt():
    import matplotlib  # deferred: matplotlib loads with the first figure

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt  # deferred: matplotlib loads with the first figure

    return plt


def _mpl_ticker():
    import matplotlib.ticker  # deferred: matplotlib loads with the first figure

    return matplotlib.ticker


def preload() -> None:
    """Import matplotlib (Agg backend) now, e.g. before forking workers that will draw figures."""
    _plt()


def _save(fig, path: "str | Path | BinaryIO") -> "Path | BinaryIO":
    """Write ``fig`` as PNG to a path or a binary file object (a worker returns the bytes)."""
    if hasattr(path, "write"):
        fig.savefig(path, format="png", dpi=DPI)
        _plt().close(fig)
        return path
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    _plt().close(fig)
    return path


def png_bytes(draw: Callable[..., Any], *args: Any, **kwargs: Any) -> bytes:
    """The PNG that ``draw(path, *args, **kwargs)`` (a figure function here) writes, as bytes."""
    buf = io.BytesIO()
    draw(buf, *args, **kwargs)
    return buf.getvalue()


def limit_of(report: dict[str, Any], *words: str) -> float | None:
    """The numeric ``limit`` of the first check whose name contains every word in ``words``."""
    for c in report.get("checks") or []:
        name = str(c.get("name", "")).lower()
        lim = c.get("limit")
        if all(w in name for w in words) and isinstance(lim, (int, float)) and not isinstance(lim, bool):
            return float(lim)
    return None


def _four_views(fig, draw) -> None:
    """A 3-D axis and the three projections; ``draw(ax, i, j)`` plots in each (``i, j`` = None in 3-D).

    Fixed margins (the legend goes in the bottom one): matplotlib's constrained layout
    took half of these figures' drawing time.
    """
    fig.subplots_adjust(left=0.03, right=0.99, bottom=0.24, top=0.9, wspace=0.4)
    ax3 = fig.add_subplot(1, 4, 1, projection="3d")
    draw(ax3, None, None)
    ax3.set_xlabel("x")
    ax3.set_ylabel("y")
    ax3.set_zlabel("z")
    ax3.set_title("3-D", fontsize=9)  # (a 3-D axis places its title its own way)
    ax3.tick_params(labelsize=6, pad=0)
    for axis in (ax3.xaxis, ax3.yaxis, ax3.zaxis):  # three ticks each: their labels no longer run into the next plot
        axis.set_major_locator(_mpl_ticker().MaxNLocator(3))
        axis.labelpad = -4
    for k, (i, j, xl, yl, title) in enumerate(_PROJ):
        ax = fig.add_subplot(1, 4, k + 2)
        draw(ax, i, j)
        ax.set_xlabel(xl, fontsize=8)
        ax.set_ylabel(yl, fontsize=8)
        ax.set_title(title, fontsize=9, y=TITLE_Y)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)


def _line(ax, P, i, j, **kw):
    P = np.asarray(P, float).reshape(-1, 3)
    if i is None:
        ax.plot(P[:, 0], P[:, 1], P[:, 2], **kw)
    else:
        ax.plot(P[:, i], P[:, j], **kw)


def _lines(ax, paths, i, j, **kw):
    """Many paths as one collection, one artist (a 40-scene run's paths figure, 6 demonstrations
    and 40 reproductions, draws in 0.22 s against 0.29 s with one line per path)."""
    segs = [np.asarray(P, float).reshape(-1, 3) for P in paths]
    if not segs:
        return
    if i is None:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection  # deferred: matplotlib loads with the first figure

        ax.add_collection3d(Line3DCollection(segs, **kw), autolim=True)
    else:
        from matplotlib.collections import LineCollection  # deferred: matplotlib loads with the first figure

        ax.add_collection(LineCollection([S[:, [i, j]] for S in segs], **kw), autolim=True)
        ax.autoscale_view()


def _points(ax, P, i, j, **kw):
    P = np.asarray(P, float).reshape(-1, 3)
    if len(P) == 0:
        return
    if i is None:
        ax.scatter(P[:, 0], P[:, 1], P[:, 2], **kw)
    else:
        ax.scatter(P[:, i], P[:, j], **kw)


def paths_figure(path: str | Path, demos: np.ndarray | None, reproductions: Sequence[np.ndarray],
                 passed: Sequence[bool], via: Sequence[np.ndarray] = (), goals: Sequence[np.ndarray] = ()) -> Path:
    """Demonstrations (grey) and reproductions (blue passed, red failed), skill frame (m)."""
    plt = _plt()
    fig = plt.figure(figsize=(13, 3.6))
    demos = np.zeros((0, 1, 3)) if demos is None else np.asarray(demos, float)
    via_pts = np.concatenate([np.asarray(v, float).reshape(-1, 3) for v in via]) if len(via) else np.zeros((0, 3))
    goal_pts = np.asarray(goals, float).reshape(-1, 3)

    ok_paths = [X for X, ok in zip(reproductions, passed) if ok]
    failed_paths = [X for X, ok in zip(reproductions, passed) if not ok]

    def draw(ax, i, j):
        _lines(ax, ok_paths, i, j, color=ACHIEVED, lw=1.6, alpha=0.55)
        _lines(ax, failed_paths, i, j, color=FAILED, lw=1.6, alpha=0.8)  # failed ones over the passed
        _lines(ax, demos, i, j, color=DEMO, lw=0.9, linestyles=(0, (4, 2)), alpha=0.9)  # the demonstrations on top
        _points(ax, via_pts, i, j, marker="o", s=14, facecolors="none", edgecolors="k", linewidths=0.8)
        _points(ax, goal_pts, i, j, marker="x", s=14, color="k", linewidths=0.8)

    _four_views(fig, draw)
    from matplotlib.lines import Line2D  # deferred: matplotlib loads with the first figure

    handles = [Line2D([], [], color=DEMO, ls=(0, (4, 2)), label=f"demonstrations ({len(demos)})")] if len(demos) else []
    handles += [Line2D([], [], color=ACHIEVED, label="reproduction, passed"),
               Line2D([], [], color=FAILED, label="reproduction, failed"),
               Line2D([], [], marker="o", ls="", mfc="none", color="k", label="via points"),
               Line2D([], [], marker="x", ls="", color="k", label="goals")]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=8, frameon=False)
    return _save(fig, path)


def tracking_figure(path: str | Path, trace: dict[str, np.ndarray], via: np.ndarray | None = None) -> Path:
    """One scene's planned (yellow) and achieved (blue) tool path, skill frame (m)."""
    plt = _plt()
    fig = plt.figure(figsize=(13, 3.4))
    P, A = trace["planned_skill"], trace["achieved_skill"]
    V = np.zeros((0, 3)) if via is None else np.asarray(via, float).reshape(-1, 3)

    def draw(ax, i, j):
        _line(ax, P, i, j, color=PLANNED, lw=4.5, alpha=0.75, solid_capstyle="round")  # a halo around ...
        _line(ax, A, i, j, color=ACHIEVED, lw=1.0)  # ... the achieved path where it follows the plan
        _points(ax, V, i, j, marker="o", s=18, facecolors="none", edgecolors="k", linewidths=0.9)

    _four_views(fig, draw)
    from matplotlib.lines import Line2D  # deferred: matplotlib loads with the first figure

    fig.legend(handles=[Line2D([], [], color=PLANNED, lw=4.5, alpha=0.75, label="planned"),
                        Line2D([], [], color=ACHIEVED, label="achieved"),
                        Line2D([], [], marker="o", ls="", mfc="none", color="k", label="via points")],
               loc="lower center", ncol=3, fontsize=8, frameon=False)
    return _save(fig, path)


def timeseries_figure(path: str | Path, trace: dict[str, np.ndarray], report: dict[str, Any]) -> Path:
    """Tracking error (mm) and contact forces (N) over time, limits dashed where known."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 4.4), sharex=True)
    fig.subplots_adjust(left=0.1, right=0.985, bottom=0.1, top=0.93, hspace=0.1)  # fixed: see _four_views
    t = trace["times"]
    ax1.plot(t, 1e3 * trace["tracking_error"], color=ACHIEVED, lw=1.2, label="|achieved - planned|")
    lim = limit_of(report, "tracking")
    if lim is not None:
        ax1.axhline(1e3 * lim, color=FAILED, ls="--", lw=1, label=f"limit {1e3 * lim:.0f} mm")
    ax1.set_ylabel("tracking error (mm)", fontsize=8)
    ax2.plot(t, trace["force_props"], color="#188038", lw=1.2, label="robot-props")
    ax2.plot(t, trace["force_table"], color="#8e24aa", lw=1.2, label="robot-table")
    lims = {w: limit_of(report, w, "force") or limit_of(report, w, "contact") for w in ("prop", "table")}
    shared = limit_of(report, "contact_force") or limit_of(report, "contact", "force")  # one limit for both
    if shared is not None and not any(lims.values()):
        ax2.axhline(shared, color=FAILED, ls="--", lw=1, label=f"limit {shared:.0f} N")
    for w, color in (("prop", "#188038"), ("table", "#8e24aa")):
        if lims[w] is not None:
            ax2.axhline(lims[w], color=color, ls="--", lw=1, label=f"limit {w} {lims[w]:.0f} N")
    ax2.set_ylabel("largest contact\nnormal force (N)", fontsize=8)
    ax2.set_ylim(bottom=0.0, top=max(1.0, 1.15 * ax2.get_ylim()[1]))
    ax2.set_xlabel("time (s)", fontsize=8)
    dur = float(trace.get("duration", t[-1]))
    for v in report.get("via_points", []):
        if v.get("time_s") is not None:
            for ax in (ax1, ax2):
                ax.axvline(v["time_s"], color="k", lw=0.6, ls=":")
    for ax in (ax1, ax2):
        ax.axvspan(dur, t[-1], color="0.9", lw=0)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7, loc="upper left", frameon=False)
    ax1.set_title("dotted: closest approach to each via point; grey: holding the goal", fontsize=8, y=TITLE_Y)
    return _save(fig, path)


def via_figure(path: str | Path, scenes: Sequence[dict[str, Any]]) -> Path:
    """Closest approach (mm) of every scene to each via point, against the tolerance."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 2.8))
    fig.subplots_adjust(left=0.08, right=0.99, bottom=0.17, top=0.96)  # fixed: see _four_views
    nodes = sorted({v["node"] for s in scenes for v in s["report"]["via_points"]})
    width = 0.8 / max(1, len(nodes))
    tol = None
    for n_i, node in enumerate(nodes):
        xs, ds, colors = [], [], []
        for s in scenes:
            for v in s["report"]["via_points"]:
                if v["node"] == node:
                    xs.append(s["scene"] + (n_i - (len(nodes) - 1) / 2) * width)
                    d = v["min_distance_m"]
                    ds.append(np.nan if d is None else 1e3 * d)
                    colors.append(ACHIEVED if v["hit"] else FAILED)
            tol = tol or s["report"].get("via_tolerance_m")
        ax.bar(xs, ds, width=width * 0.9, color=colors, edgecolor="k", linewidth=0.3 + 0.7 * n_i, label=f"node {node}")
    if tol:
        ax.axhline(1e3 * tol, color=FAILED, ls="--", lw=1, label=f"tolerance {1e3 * tol:.0f} mm")
    ax.set_xlabel("scene", fontsize=8)
    ax.set_ylabel("closest approach (mm)", fontsize=8)
    if len(scenes) <= 20:
        ax.set_xticks([s["scene"] for s in scenes])
    else:  # a tick per scene would crowd the axis (and each tick is an artist to draw)
        from matplotlib.ticker import MaxNLocator  # deferred: matplotlib loads with the first figure

        ax.xaxis.set_major_locator(MaxNLocator(nbins=20, integer=True))
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, frameon=False, loc="upper right")
    if not nodes:
        ax.text(0.5, 0.5, "this skill has no via points", ha="center", va="center", transform=ax.transAxes)
    return _save(fig, path)


def weights_figure(path: str | Path, weights: dict[str, Sequence[float]]) -> Path:
    """``alpha``, ``beta`` and ``w`` of the learned skill, one bar per coordinate."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(8, 2.4))
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.11, top=0.88, wspace=0.3)  # fixed: see _four_views
    titles = {"alpha": "alpha (preference, eqs. 19-21)", "beta": "beta (cost scale, eq. 18)",
              "w": "w = alpha / beta (eq. 17)"}
    colors = ["#1a73e8", "#e37400", "#188038"]
    for ax, key in zip(axes, ("alpha", "beta", "w")):
        vals = np.asarray(weights.get(key, []), float)
        names = list(COORDS[:len(vals)]) if len(vals) <= 3 else [str(i) for i in range(len(vals))]
        ax.bar(names, vals, color=colors[:len(vals)])
        for x, v in enumerate(vals):
            ax.text(x, v, f"{v:.3g}", ha="center", va="bottom", fontsize=7)
        ax.set_title(titles[key], fontsize=8, y=TITLE_Y)
        ax.tick_params(labelsize=7)
        ax.margins(y=0.2)
    return _save(fig, path)


#: Colours of a stress figure's methods, in the order the sweep lists them.
METHOD_COLORS = ("#1a73e8", "#d93025", "#188038", "#e37400", "#9334e6", "#5f6368", "#00838f", "#c2185b")


def stress_figure(path: str | Path, name: str, axis: dict[str, Any], threshold: float) -> Path:
    """Success against level of one axis of ``stress.json`` (``axis``), one line per method, each
    level's 95 % Wilson interval as an error bar, and the margin's ``threshold`` dashed. Levels are
    spaced evenly in the sweep's order (nominal on the left), labelled with their values."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 2.9))
    fig.subplots_adjust(left=0.1, right=0.7, bottom=0.17, top=0.9)  # fixed: see _four_views
    levels = axis["levels"]
    x = np.arange(len(levels))
    methods = list(axis["methods"])
    for j, method in enumerate(methods):
        m = axis["methods"][method]
        y = np.asarray(m["success"], float)
        ci = np.asarray(m["ci95"], float).reshape(-1, 2)
        offset = (j - (len(methods) - 1) / 2) * 0.06  # side by side, so the intervals do not hide each other
        ax.errorbar(x + offset, y, yerr=[y - ci[:, 0], ci[:, 1] - y], color=METHOD_COLORS[j % len(METHOD_COLORS)],
                    marker="o", ms=4, lw=1.4, capsize=3, label=method)
    ax.axhline(threshold, color="#5f6368", ls="--", lw=0.8, label=f"margin: {threshold:.0%}")
    ax.set_xticks(x)
    ax.set_xticklabels([f"{v:g}" for v in levels], fontsize=7)
    ax.set_xlabel(f"{name} ({axis['unit']})", fontsize=8)
    ax.set_ylabel("success", fontsize=8)
    ax.set_ylim(-0.05, 1.05)
    ax.set_title(axis["meaning"], fontsize=8, y=TITLE_Y)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, frameon=False, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return _save(fig, path)
