"""``stress.html``: a stress sweep (``mccb stress``) at a glance, in report.html's style.

One self-contained page in the sweep's folder (inline CSS, no script, no network; relative links):

1. the margins: per axis and method, the farthest level from nominal at which every level up to it
   succeeded in at least 95 % of the scenes (red when even the nominal level did not);
2. per axis, the success-against-level figure with each level's 95 % Wilson interval
   (:func:`sim.report.figures.stress_figure`), a table of the scenes passed per level and method with
   the check that failed most and links to the level's scene folders, and the video of the axis's
   first failure, with what it shows.

It reads nothing but the summary (``stress.json``'s dict) and the files the sweep wrote.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sim.report import figures
from sim.report.files import output_folder
from sim.report.html import h, page

__all__ = ["write_stress_page", "stress_page", "margin_text", "PAGE_NAME", "AXES_DIR"]

#: The sweep's page.
PAGE_NAME = "stress.html"
#: The folder of the per-level run folders (``axes/<axis>/<level>/<method>/``), under a sweep's folder.
AXES_DIR = "axes"


def margin_text(value: Any, levels: list, unit: str) -> str:
    """A margin as read: ``none``, ``0.05 m``, or ``>= 0.2 m`` when no level swept failed (the margin lies
    beyond the sweep)."""
    if value is None:
        return "none"
    return f"{'>= ' if levels and value == levels[-1] and len(levels) > 1 else ''}{value:g} {unit}"


def _margin_cell(value: Any, levels: list, unit: str) -> str:
    if value is None:
        return "<td class=\"fail\">none</td>"
    return f"<td class=\"pass num\">{h(margin_text(value, levels, unit))}</td>"


def _margins(summary: dict[str, Any]) -> str:
    methods = summary["methods"]
    head = "".join(f"<th>{h(m)}</th>" for m in methods)
    rows = []
    for name, axis in summary["axes"].items():
        cells = "".join(_margin_cell(axis["methods"][m]["margin"], axis["levels"], axis["unit"]) for m in methods)
        rows.append(f"<tr><td><a href=\"#axis-{h(name)}\">{h(name)}</a></td><td class=\"meta\">{h(axis['meaning'])}</td>"
                    f"{cells}</tr>")
    return (f"<div class=\"scroll\"><table id=\"margins\"><tr><th>axis</th><th>what varies</th>{head}</tr>\n"
            + "\n".join(rows) + "</table></div>")


def _level_table(folder: Path, name: str, axis: dict[str, Any], n: int) -> str:
    methods = list(axis["methods"])
    head = "".join(f"<th>{h(m)}</th>" for m in methods)
    rows = []
    for i, level in enumerate(axis["levels"]):
        cells = []
        for m in methods:
            r = axis["methods"][m]
            passed, (lo, hi), worst = r["passed"][i], r["ci95"][i], r["most_failed"][i]
            cls = "pass" if passed / n >= 0.95 else "fail"
            rel = f"{AXES_DIR}/{name}/{level:g}/{m}"
            link = f" <a href=\"{h(rel)}/scene_00.json\">scenes</a>" if (folder / rel / "scene_00.json").exists() else ""
            why = "" if worst is None else f"<br><span class=\"meta\">{h(worst)}</span>"
            cells.append(f"<td class=\"{cls}\">{passed}/{n} <span class=\"meta\">[{lo:.2f}, {hi:.2f}]</span>{link}{why}</td>")
        rows.append(f"<tr><td class=\"num\">{h(f'{level:g}')} {h(axis['unit'])}</td>{''.join(cells)}</tr>")
    return (f"<div class=\"scroll\"><table id=\"levels-{h(name)}\"><tr><th>level</th>{head}</tr>\n"
            + "\n".join(rows) + "</table></div>")


def _failure(name: str, axis: dict[str, Any]) -> str:
    first = axis.get("first_failure")
    if first is None:
        return "<p class=\"meta\">No scene failed on this axis.</p>"
    level = f"{first['level']:g}"
    what = (f"First failure: {h(first['method'])} at {h(level)} {h(axis['unit'])}, scene "
            f"{first['scene']}, check {h(first['check'] or '-')}")
    if first.get("video"):
        return (f"<figure><video controls preload=\"metadata\" src=\"{h(first['video'])}\"></video>"
                f"<figcaption class=\"meta\">{what}</figcaption></figure>")
    return f"<p class=\"meta\">{what} (not filmed: --video none).</p>"


def stress_page(folder: "str | Path | Any", summary: dict[str, Any], drawn: dict[str, str]) -> str:
    """The page's HTML; ``drawn`` maps each axis to its figure's file name."""
    out = output_folder(folder).path
    n = summary["n_scenes"]
    run = summary.get("run", {})
    versions = ", ".join(f"{k} {v}" for k, v in summary["versions"].items() if v)
    body = [f"<h1>mccb stress: {h(summary['skill'])}</h1>",
            f"<p class=\"meta\"><b>{n}</b> scenes per level (seed {summary['seed']}), methods "
            f"<b>{h(', '.join(summary['methods']))}</b>, robot {h(summary['settings']['robot'])}; "
            f"{run.get('rollouts', '?')} rollouts in {run.get('wall_s', 0):.0f} s. {h(versions)}</p>",
            "<div class=\"verdict info\" id=\"verdict\">How far the skill is from failing<small>each axis varied "
            "on its own from the nominal conditions (props and start within 5 cm, exact perception, props that "
            "stand still, nominal physics, 100 Hz); a scene passes when every check of its verdict does</small></div>",
            "<h2>Margins</h2>", _margins(summary),
            f"<p class=\"meta\">The farthest level from nominal up to which every level succeeded in at least "
            f"{summary['margin_success']:.0%} of the scenes (&ge;: no level swept failed, the margin lies beyond); "
            "none: not even the nominal level.</p>"]
    replan = summary.get("replan_ms") or {}
    if replan.get("n"):
        body.append(f"<p class=\"meta\">Re-planning ({h(replan['method'])}): {replan['n']} re-plans, median "
                    f"{replan['median']:.3g} ms, p99 {replan['p99']:.3g} ms, max {replan['max']:.3g} ms.</p>")
    for name, axis in summary["axes"].items():
        body += [f"<h2 id=\"axis-{h(name)}\">{h(name)} <span class=\"meta\">({h(axis['unit'])})</span></h2>",
                 f"<img src=\"{h(drawn[name])}\" alt=\"success against {h(name)}\">",
                 _level_table(out, name, axis, n), _failure(name, axis)]
    return page(f"mccb stress {summary['skill']}", body)


def write_stress_page(folder: "str | Path | Any", summary: dict[str, Any]) -> Path:
    """Draw each axis's figure (``fig_<axis>.png``) and write ``stress.html`` into ``folder`` (a path or
    the run's :class:`mccb.output.RunFolder`); returns the page's path."""
    out = output_folder(folder)
    drawn = {}
    for name, axis in summary["axes"].items():
        drawn[name] = f"fig_{name}.png"
        with out.file(drawn[name]) as tmp:
            figures.stress_figure(tmp, name, axis, summary["margin_success"])
    return out.write_text(PAGE_NAME, stress_page(folder, summary, drawn))
