"""``report.html``: a run (``mccb run``) or a benchmark (``mccb benchmark sim``) at a glance.

The page is one self-contained HTML file in the output folder: inline CSS, no script, no
network; it links its videos, JSON files and figure PNGs by relative paths, so the folder
can be moved, zipped or served as it is.

A run's page (:func:`write_run_report`), from the folder that ``mccb run`` wrote:

1. the verdict: how many scenes passed, and the check that failed most;
2. a table, one row per scene: verdict, first failed check, every check (value, limit,
   pass/fail; see :mod:`sim.verdict.checks`), links to the scene's video, JSON and figures;
3. the videos; demonstrations and reproductions in 3-D and the three projections; via-point
   distances; ``alpha``, ``beta`` and ``w``; per scene, planned vs achieved path and
   tracking error and contact forces over time with the limits drawn (:mod:`sim.report.figures`).

Files it reads in the run folder (those absent are left out of the page):
``report.json``; per scene ``scene_XX.json``, ``scene_XX.mp4``, ``scene_XX_trace.npz``
(:mod:`sim.report.traces`); ``demonstrations.npy`` (the preprocessed demonstrations, skill frame).
Figures are written beside them, plain file names (``fig_*.png``, ``scene_XX_paths.png``,
``scene_XX_time.png``), so a run folder stays one flat list of files (:mod:`sim.report.files`
names them and writes them, atomically or through the run's :class:`mccb.output.RunFolder`).

A benchmark's page (:func:`write_benchmark_report`): the matrix method x skill of success
rate and most frequent failed check, each cell linking to its own run-style page
(``cells/<skill>/<method>/report.html``) and to the video of its first failing scene.
"""

from __future__ import annotations

import json
from html import escape
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from mccb.output import write_text
from sim.report import figures
from sim.report.files import DEMOS_NAME, REPORT_NAME, OutputFolder, output_folder, scene_files
from sim.report.traces import load_trace
from sim.robot.assets import robot_label
from sim.verdict.checks import CHECKS, checks_of, failure_counts, format_check, format_value, verdict_line

__all__ = ["write_run_report", "write_benchmark_report", "run_page", "run_figures", "draw_run_figure", "page", "h",
           "scene_figures", "MAX_SCENE_FIGURES"]

#: Per-scene figures are drawn for at most this many scenes of a run, failed scenes first, then
#: the first passed ones: each scene's two figures cost about 0.5 s of matplotlib (most of a
#: 10-scene run's wall time when all were drawn), while every scene's checks are in the table and
#: its JSON and trace are linked.
MAX_SCENE_FIGURES = 4

CSS = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif;margin:24px auto;
max-width:1280px;padding:0 16px;color:#202124;background:#fff}
h1{font-size:22px;margin:0 0 8px}h2{font-size:17px;margin:28px 0 8px;border-bottom:1px solid #dadce0}
.verdict{font-size:20px;font-weight:700;padding:12px 16px;border-radius:6px;color:#fff;margin:8px 0 12px}
.verdict.pass{background:#188038}.verdict.info{background:#3c4043}.verdict.fail{background:#c5221f}.verdict small{font-weight:400;font-size:14px;
display:block;margin-top:2px}
table{border-collapse:collapse;margin:6px 0;font-size:13px}th,td{border:1px solid #dadce0;padding:4px 7px;
text-align:left;vertical-align:top;white-space:nowrap}th{background:#f1f3f4;font-weight:600}
td.pass{background:#e6f4ea}td.fail{background:#fce8e6;font-weight:600}td.info{color:#5f6368}
td.num{text-align:right}.meta{color:#5f6368}.meta b{color:#202124}
.scroll{overflow-x:auto}img{max-width:100%;height:auto;border:1px solid #eee}
table#scenes{font-size:12px}table#scenes th{white-space:normal;max-width:96px;line-height:1.2}
table#scenes td{padding:3px 5px}table#scenes th .meta{font-weight:400;display:block}
table#scenes td.first{white-space:normal;min-width:110px;max-width:190px}
video{max-width:480px;width:100%;background:#000;display:block;margin:4px 0 12px}
details{margin:6px 0}summary{cursor:pointer;font-weight:600}code{font-size:12px}
.vids{display:flex;flex-wrap:wrap;gap:16px}.vids figure{margin:0}
"""


def _h(text: Any) -> str:
    return escape(str(text), quote=True)


def _page(title: str, body: Iterable[str]) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<link rel=\"icon\" href=\"data:,\"><title>{_h(title)}</title><style>{CSS}</style></head>"
            "<body>\n" + "\n".join(body) + "\n</body></html>\n")


#: The page frame and the escaping every page of the sim shares (:mod:`sim.report.stress` too).
page, h = _page, _h


# -- the run page ---------------------------------------------------------------------------

def _check_cell(c: dict[str, Any] | None, shared_limit: bool = False) -> str:
    """One check's cell: its value (and its limit, unless the column's head shows the one every scene has)."""
    if c is None:
        return "<td class=\"info\">-</td>"
    name = str(c["name"])
    value = format_value(c.get("value"), name)
    lim = c.get("limit")
    lim_text = "" if shared_limit or lim is None or isinstance(lim, bool) else \
        f" <span class=\"meta\">/ {_h(format_value(lim, name))}</span>"
    if c.get("passed") is None or not c.get("counts", True):
        cls, mark = "info", ""
        if c.get("passed") is False:
            mark = " (miss)"
    else:
        cls, mark = ("pass", "") if c["passed"] else ("fail", " &#10007;")
    return f"<td class=\"{cls}\" title=\"{_h(format_check(c))}\">{_h(value)}{lim_text}{mark}</td>"


def _check_head(name: str, limits: set[Any]) -> str:
    """A check's column head: its name (breakable at each ``_``) and the limit every scene shares."""
    label = "_<wbr>".join(_h(part) for part in name.split("_"))
    meaning = CHECKS[name].meaning if name in CHECKS else ""
    (lim,) = limits if len(limits) == 1 else (None,)
    shown = "" if lim is None or isinstance(lim, bool) or name == "task_success" else \
        f"<span class=\"meta\">&le; {_h(format_value(lim, name))}</span>"
    return f"<th title=\"{_h(meaning)}\">{label}{shown}</th>"


def _most_failed(scenes: Sequence[dict[str, Any]]) -> list[tuple[str, int]]:
    return failure_counts(s["report"] for s in scenes)


def _verdict_block(scenes: Sequence[dict[str, Any]], what: str = "scenes") -> str:
    n = len(scenes)
    ok = sum(bool(s["report"].get("success")) for s in scenes)
    if ok == n:
        return f"<div class=\"verdict pass\" id=\"verdict\">PASSED: all {n} {what} passed every check</div>"
    most = _most_failed(scenes)
    why = ", ".join(f"{_h(name)} in {c}" for name, c in most[:3]) or "see the table"
    return (f"<div class=\"verdict fail\" id=\"verdict\">FAILED: {ok} of {n} {what} passed"
            f"<small>failed checks: {why}</small></div>")


def _scene_table(folder: Path, scenes: Sequence[dict[str, Any]]) -> str:
    """One row per scene: verdict, first failed check, every check's value, the scene's files.

    A check's limit is the same in every scene of a run, so it is shown once, in the column's head
    (a cell shows it only where scenes differ, as an older report's derived rows may): the table fits
    a 1,400 px window with every check and the files' links in view.
    """
    names: list[str] = []
    limits: dict[str, set[Any]] = {}
    for s in scenes:
        for c in checks_of(s["report"]):
            if c["name"] not in names:
                names.append(c["name"])
            lim = c.get("limit")
            limits.setdefault(c["name"], set()).add(lim if not isinstance(lim, list) else tuple(lim))
    head = "".join(_check_head(n, limits[n]) for n in names)
    shared = {n for n in names if len(limits[n]) == 1}
    rows = []
    for s in scenes:
        k = int(s["scene"])
        rep = s["report"]
        by_name = {c["name"]: c for c in checks_of(rep)}
        verdict = ("<td class=\"pass\">passed</td>" if rep.get("success")
                   else "<td class=\"fail\">FAILED</td>")
        line = verdict_line(rep)
        first = _h(line.split(" - ", 1)[1]) if " - " in line else ("-" if rep.get("success") else "(no check names it)")
        f = scene_files(k)
        links = [f"<a href=\"{f[key]}\">{label}</a>" for key, label in
                 (("video", "video"), ("json", "JSON"), ("paths_png", "paths"), ("time_png", "time"))
                 if (folder / f[key]).exists()]
        cells = "".join(_check_cell(by_name.get(n), n in shared) for n in names)
        rows.append(f"<tr id=\"scene-{k}\"><td class=\"num\">{k:02d}</td>{verdict}<td class=\"first\">{first}</td>"
                    f"{cells}<td>{' &middot; '.join(links)}</td></tr>")
    return ("<div class=\"scroll\"><table id=\"scenes\"><tr><th>scene</th><th>verdict</th><th>first failed check</th>"
            f"{head}<th>files</th></tr>\n" + "\n".join(rows) + "</table></div>"
            "<p class=\"meta\">Cells: each check's value, its limit under its name; red = failed a check of the "
            "verdict; grey = a figure shown for information, not part of this report's verdict. "
            "<b>tracking_error</b> is the largest distance between the achieved and the commanded tool "
            "position in the rollout (the terminal's table also gives their root mean square, the "
            "tracking RMSE).</p>")


def _via_targets(rep: dict[str, Any]) -> np.ndarray:
    """The report's via targets (skill frame), shape (k, 3)."""
    return np.array([v["target"] for v in rep.get("via_points", [])], float).reshape(-1, 3)


def scene_figures(trace: dict[str, Any], scene_report: dict[str, Any]) -> dict[str, bytes]:
    """One scene's two figures as PNG bytes, by :func:`scene_files` key (``paths_png``: planned
    against achieved path; ``time_png``: tracking error and forces over time).

    Drawn from the trace in memory, by the worker that tracked the scene for the scenes a run
    knows it will show (:data:`MAX_SCENE_FIGURES`), and from the saved trace here for the others:
    the bytes are the same either way.
    """
    return {"paths_png": figures.png_bytes(figures.tracking_figure, trace, _via_targets(scene_report)),
            "time_png": figures.png_bytes(figures.timeseries_figure, trace, scene_report)}


def _run_figure_jobs(report: dict[str, Any], demos: np.ndarray | None) -> list[tuple[str, str, tuple, dict]]:
    """(file name, :mod:`sim.report.figures` function, args, kwargs) of the run-wide figures this run has."""
    scenes = report["scenes"]
    jobs: list[tuple[str, str, tuple, dict]] = []
    repros = [np.asarray(s["reproduction"], float) for s in scenes if s.get("reproduction") is not None]
    if repros or demos is not None:
        jobs.append(("fig_paths.png", "paths_figure", (demos, repros, [bool(s["report"].get("success")) for s in scenes]),
                     {"via": [_via_targets(s["report"]) for s in scenes], "goals": [X[-1] for X in repros]}))
    if any(s["report"].get("via_points") for s in scenes):
        jobs.append(("fig_via.png", "via_figure", (scenes,), {}))
    if report.get("weights"):
        jobs.append(("fig_weights.png", "weights_figure", (report["weights"],), {}))
    return jobs


def draw_run_figure(job: tuple[str, str, tuple, dict]) -> bytes:
    """One job of :func:`run_figures` drawn, as PNG bytes (a module-level function: a pool task)."""
    _name, function, args, kwargs = job
    return figures.png_bytes(getattr(figures, function), *args, **kwargs)


def run_figures(report: dict[str, Any], demos: np.ndarray | None, executor: Any = None) -> dict[str, bytes]:
    """The run-wide figures (paths, via points, weights) as PNG bytes by file name.

    Drawn on ``executor`` (an :class:`mccb.parallel.Executor`, one task each; None: here), so
    that a run's pool draws them side by side instead of this process one after the other;
    the bytes are the same either way. :func:`write_run_report` writes them (``drawn_run``).
    """
    jobs = _run_figure_jobs(report, demos)
    pngs = [draw_run_figure(j) for j in jobs] if executor is None else executor.map(draw_run_figure, jobs)
    return {job[0]: png for job, png in zip(jobs, pngs)}


def _figures(out: OutputFolder, report: dict[str, Any], scenes: Sequence[dict[str, Any]],
             drawn_figures: dict[int, dict[str, bytes]] | None = None,
             drawn_run: dict[str, bytes] | None = None) -> list[str]:
    folder = out.path
    body: list[str] = []
    demos = np.load(folder / DEMOS_NAME) if (folder / DEMOS_NAME).exists() else None
    jobs = {job[0]: job for job in _run_figure_jobs(report, demos)}
    for name, job in jobs.items():
        png = (drawn_run or {}).get(name)
        with out.file(name) as tmp:
            tmp.write_bytes(png if png is not None else draw_run_figure(job))
    if "fig_paths.png" in jobs:
        body += ["<h2>Demonstrations and reproductions</h2>",
                 "<p class=\"meta\">Skill frame (m). Dashed grey: the demonstrations learned from; blue: "
                 "reproductions in the new scenes that passed; red: those that failed.</p>",
                 "<img src=\"fig_paths.png\" alt=\"demonstrations and reproductions\">"]
    if "fig_via.png" in jobs:
        body += ["<h2>Via points</h2>", "<p class=\"meta\">Closest approach of the tool to each via point in its "
                 "time window, per scene (red: missed), against the hit tolerance.</p>",
                 "<img src=\"fig_via.png\" alt=\"via-point distances\">"]
    w = report.get("weights")
    if w:
        rows = "".join(f"<tr><th>{k}</th>" + "".join(f"<td class=\"num\">{v:.4g}</td>" for v in w[k]) + "</tr>"
                       for k in ("alpha", "beta", "w") if k in w)
        search = w.get("component_search")
        sizes = (f" Gaussian components per coordinate: <b>{_h(w.get('n_components'))}</b>, the size of least "
                 "held-out error among " + ", ".join(f"{k} ({e:.3g})" for k, e in zip(search["candidates"],
                                                                                    search["held_out_sse"]))
                 + " (mccb.components).") if search else ""
        ens = (f"<p class=\"meta\">Balance <b>{_h(w.get('balance'))}</b>: each reproduction is the mean of "
               f"{_h(w['members'])} models of the paper's balance, each fitted without one demonstration "
               f"(mccb.ensemble); below, the paper's balance on all of them.{sizes}</p>") if w.get("members") else ""
        body += ["<h2>Cost balancing: alpha, beta, w</h2>", ens,
                 "<table><tr><th></th><th>cartesian</th><th>tangent</th><th>laplacian</th></tr>" + rows + "</table>",
                 "<img src=\"fig_weights.png\" alt=\"alpha, beta and w\">"]
    per_scene = []
    # failed scenes first, at most MAX_SCENE_FIGURES of them drawn (a long run stays quick to write)
    drawn = sorted(scenes, key=lambda s: (bool(s["report"].get("success")), int(s["scene"])))[:MAX_SCENE_FIGURES]
    for s in sorted(drawn, key=lambda s: int(s["scene"])):
        k = int(s["scene"])
        f = scene_files(k)
        if not (folder / f["trace"]).exists():
            continue
        pngs = (drawn_figures or {}).get(k) or scene_figures(load_trace(folder / f["trace"]), s["report"])
        for key in ("paths_png", "time_png"):
            with out.file(f[key]) as tmp:
                tmp.write_bytes(pngs[key])
        status = "passed" if s["report"].get("success") else "FAILED"
        per_scene.append(f"<details{' open' if not per_scene else ''}><summary>scene_{k:02d}: {status}</summary>"
                         f"<img loading=\"lazy\" src=\"{f['paths_png']}\" alt=\"scene_{k:02d} planned vs achieved\">"
                         f"<img loading=\"lazy\" src=\"{f['time_png']}\" alt=\"scene_{k:02d} over time\"></details>")
    if per_scene:
        which = (f" Drawn for {len(per_scene)} of the {len(scenes)} scenes (at most {MAX_SCENE_FIGURES}: the failed "
                 "ones first, then the first that passed), as each scene's two figures take about half a second; "
                 "every scene's trace is in its <code>scene_XX_trace.npz</code>, and "
                 "<code>sim.report.html.scene_figures(sim.report.traces.load_trace(path), scene_report)</code> "
                 "draws any other.") if len(per_scene) < len(scenes) else ""
        body += ["<h2>Per scene: planned vs achieved, tracking error and contact forces over time</h2>",
                 "<p class=\"meta\">Skill frame (m); forces are the largest single contact normal force per "
                 f"control tick; dashed lines are the report's limits where it has them.{which}</p>", *per_scene]
    return body


def run_page(folder: "str | Path | Any", report: dict[str, Any], title: str | None = None,
             drawn_figures: dict[int, dict[str, bytes]] | None = None,
             drawn_run: dict[str, bytes] | None = None) -> str:
    """The HTML of a run's page (see module doc); writes the figures into ``folder``.

    ``drawn_figures``: per-scene figures already drawn (scene -> :func:`scene_figures`),
    e.g. by the workers; the others are drawn here from the saved traces. ``drawn_run``: the
    run-wide figures already drawn (:func:`run_figures`); those missing are drawn here.
    """
    out = output_folder(folder)
    folder = out.path
    scenes = report["scenes"]
    skill = report.get("skill", "?")
    title = title or f"mccb run {skill}"
    body = [f"<h1>{_h(title)}</h1>", _verdict_block(scenes)]
    meta = []
    d = report.get("demonstrations") or {}
    if d:
        meta.append(f"<b>{_h(d.get('count', '?'))}</b> demonstrations from <code>{_h(d.get('source', '?'))}</code>, "
                    f"{_h(d.get('duration_s', '?'))} s, via nodes {_h(d.get('via_nodes', []))}")
    for key, label in (("method", "method"), ("source", "source"), ("seed", "seed")):
        if key in report:
            meta.append(f"{label} <b>{_h(report[key])}</b>")
    meta.append(f"<b>{len(scenes)}</b> new scenes")
    robots = sorted({(str(s["report"].get("robot") or ""), str(s["report"].get("robot_model") or ""))
                     for s in scenes} - {("", "")})
    if robots:  # report/2 names the robot adapter ("robot"); /1 only its MJCF ("robot_model")
        meta.append("robot " + ", ".join(f"<b title=\"{_h(path)}\">{_h(name or robot_label(path))}</b>"
                                         for name, path in robots))
    if report.get("timings_s"):
        meta.append(f"total {report['timings_s'].get('total', '?')} s")
    files = [f"<a href=\"{f}\">{f}</a>" for f in ("report.json", "skill.npz") if (folder / f).exists()]
    body.append("<p class=\"meta\">" + "; ".join(meta) + "." + (f" Files: {', '.join(files)}." if files else "")
                + "</p>")
    figures_body = _figures(out, report, scenes, drawn_figures, drawn_run)  # first: the table links the files
    body += ["<h2>Scenes</h2>", _scene_table(folder, scenes)]
    vids = [s for s in scenes if (folder / scene_files(int(s["scene"]))["video"]).exists()]
    if vids:
        body.append("<h2>Videos</h2><div class=\"vids\">")
        for s in vids:
            k = int(s["scene"])
            status = "passed" if s["report"].get("success") else "FAILED"
            body.append(f"<figure><video controls preload=\"metadata\" src=\"{scene_files(k)['video']}\"></video>"
                        f"<figcaption>scene_{k:02d}: {status}</figcaption></figure>")
        body.append("</div>")
    body += figures_body
    return _page(title, body)


def write_run_report(folder: "str | Path | Any", report: dict[str, Any] | None = None,
                     title: str | None = None, drawn_figures: dict[int, dict[str, bytes]] | None = None,
                     drawn_run: dict[str, bytes] | None = None) -> Path:
    """Write ``folder/report.html`` for the run in ``folder`` (its ``report.json`` when ``report`` is None).

    ``folder`` is a path or a :class:`mccb.output.RunFolder` (the page and figures then go
    through it).
    """
    out = output_folder(folder)
    if report is None:
        report = json.loads((out.path / "report.json").read_text())
    return out.write_text(REPORT_NAME, run_page(out, report, title, drawn_figures, drawn_run))


# -- the benchmark page ---------------------------------------------------------------------

def write_benchmark_report(out: str | Path, cells: Sequence[dict[str, Any]], wall_time_s: float | None = None) -> Path:
    """Write ``out/report.html``: the matrix method x skill, and each cell's own page.

    Args:
        out: the benchmark's output folder.
        cells: one per (skill, method): ``{"skill", "method", "source", "folder"}``, ``folder``
            holding that cell's ``scene_XX.json`` files (and the video and trace of its first
            failing scene), relative to ``out`` or absolute.
    """
    out = Path(out)
    skills = list(dict.fromkeys(c["skill"] for c in cells))
    methods = list(dict.fromkeys(c["method"] for c in cells))
    grid: dict[tuple[str, str], str] = {}
    all_scenes = []
    for c in cells:
        folder = out / c["folder"]
        scenes = [json.loads(p.read_text()) for p in sorted(folder.glob("scene_*.json"))]
        all_scenes += scenes
        report = {"skill": c["skill"], "method": c["method"], "source": c.get("source"), "scenes": scenes}
        write_run_report(folder, report, title=f"mccb benchmark: {c['method']} on {c['skill']}")
        rel = Path(c["folder"]).as_posix()
        ok = sum(bool(s["report"].get("success")) for s in scenes)
        n = len(scenes)
        most = _most_failed(scenes)
        first_fail = next((s for s in scenes if not s["report"].get("success")), None)
        parts = [f"<a href=\"{rel}/{REPORT_NAME}\"><b>{ok / n:.0%}</b></a> <span class=\"meta\">({ok}/{n})</span>"]
        if most:
            parts.append(f"<br>{_h(most[0][0])} &times;{most[0][1]}")
        if first_fail is not None:
            vid = scene_files(int(first_fail["scene"]))["video"]
            if (folder / vid).exists():
                parts.append(f"<br><a href=\"{rel}/{vid}\">video of scene {int(first_fail['scene'])}</a>")
        cls = "pass" if ok == n else "fail"
        grid[(c["skill"], c["method"])] = f"<td class=\"{cls}\">{''.join(parts)}</td>"
    head = "".join(f"<th>{_h(s)}</th>" for s in skills)
    rows = "".join(f"<tr><th>{_h(m)}</th>" + "".join(grid.get((s, m), "<td>-</td>") for s in skills) + "</tr>"
                   for m in methods)
    sources = sorted({str(c.get("source")) for c in cells})
    n_ok = sum(bool(s["report"].get("success")) for s in all_scenes)
    most = _most_failed(all_scenes)
    summary = (f"<div class=\"verdict info\" id=\"verdict\">{n_ok} of {len(all_scenes)} scenes passed every check, "
               f"over {len(methods)} methods and {len(skills)} skills"
               + (f"<small>failed checks: {', '.join(f'{_h(n)} in {c}' for n, c in most[:3])}</small>" if most else "")
               + "</div>")
    body = ["<h1>mccb benchmark sim</h1>", summary,
            f"<p class=\"meta\">demonstrations: <b>{_h(', '.join(sources))}</b>; "
            f"{len(methods)} methods x {len(skills)} skills"
            + (f"; wall time {wall_time_s:.1f} s" if wall_time_s else "")
            + ". Tables: <a href=\"benchmark.csv\">benchmark.csv</a>, <a href=\"benchmark.md\">benchmark.md</a>.</p>",
            "<h2>Success per method and skill</h2>",
            "<table id=\"matrix\"><tr><th>method</th>" + head + "</tr>" + rows + "</table>",
            "<p class=\"meta\">Each cell: share of scenes that passed every check (links to the cell's "
            "per-scene report), the check that failed most often, and the video of the first failing scene.</p>"]
    return write_text(out / REPORT_NAME, _page("mccb benchmark sim", body))
