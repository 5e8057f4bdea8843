"""report.html: written by `mccb run` and `mccb benchmark sim`, self-contained, verdict first, every link present."""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path

import pytest

from mccb.cli import main
from sim.report.files import scene_files
from sim.report.html import write_run_report
from sim.verdict.checks import checks_of, first_failed, format_value, verdict_line

LINK = re.compile(r'(?:href|src)="([^"]+)"')


@pytest.fixture(scope="module")
def picking_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "picking"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(io.StringIO()):
        code = main(["run", "picking", "--scenes", "2", "--out", str(out)])
    return out, code, stdout.getvalue()


def _links(html: str) -> list[str]:
    return [u for u in LINK.findall(html) if not u.startswith("data:")]


def test_run_ends_by_printing_the_report_path(picking_run):
    out, code, stdout = picking_run
    assert code == 0
    last = stdout.strip().splitlines()[-1]
    assert last == f"report: {out / 'report.html'}"
    assert (out / "report.html").is_file()


def test_page_is_self_contained_and_every_link_exists(picking_run):
    out, _, _ = picking_run
    html = (out / "report.html").read_text()
    links = _links(html)
    assert "scene_00.mp4" in links and "scene_00.json" in links and "report.json" in links
    assert {"fig_paths.png", "fig_via.png", "fig_weights.png", "scene_00_paths.png", "scene_00_time.png"} <= set(links)
    for u in links:
        assert "://" not in u and not u.startswith("/"), f"non-relative link {u}"
        assert (out / u).is_file(), f"{u} is linked but missing"
    assert "<script" not in html.lower() and "http" not in html.lower()  # no CDN, no network
    for png in out.glob("*.png"):
        assert png.stat().st_size < 250_000


def test_verdict_comes_first_and_each_scene_has_a_row_with_its_checks(picking_run):
    out, _, _ = picking_run
    html = (out / "report.html").read_text()
    report = json.loads((out / "report.json").read_text())
    body = html[html.index("<body>"):]
    assert body.index('id="verdict"') < body.index('id="scenes"')
    n_pass = sum(s["report"]["success"] for s in report["scenes"])
    if n_pass == len(report["scenes"]):
        assert "PASSED: all 2 scenes" in html
    else:
        assert f"FAILED: {n_pass} of 2 scenes" in html
    import re

    table = html[html.index('id="scenes"'):html.index("</table>", html.index('id="scenes"'))]
    heads = [re.sub(r"<wbr>", "", h) for h in re.findall(r"<th[^>]*>(.*?)</th>", table)]
    names = [re.sub(r"<span.*", "", h) for h in heads]  # the name, then the limit every scene shares
    for s in report["scenes"]:
        assert f'id="scene-{s["scene"]}"' in html
        for c in checks_of(s["report"]):
            assert c["name"] in names
            if c["name"] != "task_success":  # each check's limit shown once, under its name
                assert f"&le; {format_value(c['limit'], c['name'])}" in heads[names.index(c["name"])]
        # the per-scene JSON and the trace hold what the page shows
        saved = json.loads((out / scene_files(s["scene"])["json"]).read_text())
        assert saved["report"]["success"] == s["report"]["success"]
        assert (out / scene_files(s["scene"])["trace"]).is_file()


def test_trace_forces_agree_with_the_report(picking_run):
    import numpy as np

    from sim.report.traces import load_trace

    out, _, _ = picking_run
    report = json.loads((out / "report.json").read_text())
    for s in report["scenes"]:
        tr = load_trace(out / scene_files(s["scene"])["trace"])
        c = s["report"]["contacts"]
        assert np.isclose(tr["force_props"].max(), max(c["hand_props"]["max_normal_force_n"],
                                                       c["arm_props"]["max_normal_force_n"]), atol=2e-3)
        assert np.isclose(tr["force_table"].max(), max(c["hand_table"]["max_normal_force_n"],
                                                       c["arm_table"]["max_normal_force_n"]), atol=2e-3)
        err = np.linalg.norm(tr["achieved"] - tr["planned"], axis=1)
        active = tr["times"] <= tr["duration"] + 1e-9
        assert np.isclose(err[active].max(), s["report"]["max_tracking_error_m"], atol=1e-6)


def test_page_with_named_checks_shows_the_failed_check_value_and_limit(picking_run, tmp_path):
    """A report with ``checks`` (schema mccb.sim.report/2): the verdict is their conjunction."""
    import shutil

    out, _, _ = picking_run
    run = tmp_path / "run"
    shutil.copytree(out, run)
    report = json.loads((run / "report.json").read_text())
    rep = report["scenes"][1]["report"]
    rep["checks"] = [  # the names and units of mccb.sim.report/2 (sim.verdict.checks)
        {"name": "task_success", "value": 1, "limit": 1, "passed": True},
        {"name": "via_points", "value": rep["via_points"][0]["min_distance_m"], "limit": 0.01, "passed": True},
        {"name": "tracking_error", "value": 0.0512, "limit": 0.02, "passed": False},
        {"name": "contact_force", "value": 103.0, "limit": 20.0, "passed": False},
        {"name": "joint_velocity", "value": 0.4, "limit": 1.0, "passed": True},
    ]
    rep["success"] = False
    rep["schema"] = "mccb.sim.report/2"
    assert first_failed(rep)["name"] == "tracking_error"
    assert verdict_line(rep) == "FAILED - tracking_error: 51.2 mm (limit 20.0 mm)"
    html = write_run_report(run, report).read_text()
    assert "FAILED: 1 of 2 scenes passed" in html
    assert "tracking_error in 1" in html and "contact_force in 1" in html
    row = html[html.index('id="scene-1"'):].split("</tr>")[0]
    assert "tracking_error: 51.2 mm (limit 20.0 mm)" in row
    assert row.count('class="fail"') == 3  # the verdict and the two failed checks
    assert "103.0 N" in row and "20.0 N" in row and "0.40x" in row
    # the time figure of scene 1 was drawn (with the limits of its checks)
    assert (run / "scene_01_time.png").stat().st_size > 5000


def test_figures_draw_the_limits_a_report_names():
    from sim.report.figures import limit_of

    rep = {"checks": [{"name": "tracking_error", "value": 0.01, "limit": 0.02, "passed": True},
                      {"name": "contact_force", "value": 5.0, "limit": 20, "passed": True},
                      {"name": "max_force_table_n", "value": 1.0, "limit": 80.0, "passed": True},
                      {"name": "task_success", "value": True, "limit": True, "passed": True}]}
    assert limit_of(rep, "tracking") == 0.02
    assert limit_of(rep, "contact_force") == 20.0
    assert limit_of(rep, "table", "force") == 80.0
    assert limit_of(rep, "prop", "force") is None
    assert limit_of(rep, "task") is None  # a yes/no limit is no line to draw
    assert limit_of({"success": True}, "tracking") is None  # an older report has none


def test_report_without_checks_falls_back_to_its_own_keys():
    rep = {"success": True, "unstable": False, "via_tolerance_m": 0.01,
           "via_points": [{"node": 31, "min_distance_m": 0.02, "hit": False}],
           "goal_error_m": 0.003, "max_tracking_error_m": 0.004, "unreachable_nodes": [],
           "contacts": {"hand_props": {"max_normal_force_n": 2.5}}}
    rows = {c["name"]: c for c in checks_of(rep)}
    assert rows["task_success"]["passed"] and rows["task_success"]["counts"]
    assert rows["via_point_31"]["passed"] is False and not rows["via_point_31"]["counts"]
    assert first_failed(rep) is None and verdict_line(rep) == "PASSED"
    rep["unstable"], rep["success"] = True, False
    assert first_failed(rep)["name"] == "physics_stable"


@pytest.mark.slow
def test_benchmark_writes_the_matrix_per_scene_reports_and_films_the_first_failure(tmp_path):
    out = tmp_path / "bench"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(io.StringIO()):
        code = main(["benchmark", "sim", "--skills", "picking", "--methods", "mccb,dmp", "--scenes", "2",
                     "--workers", "1", "--out", str(out)])
    assert code == 0
    assert stdout.getvalue().strip().splitlines()[-1] == f"report: {out / 'report.html'}"
    html = (out / "report.html").read_text()
    assert 'id="matrix"' in html
    for u in _links(html):
        assert (out / u).is_file(), f"{u} is linked but missing"
    csv_rows = (out / "benchmark.csv").read_text().splitlines()[1:]
    for line in csv_rows:
        _, skill, method, scenes, rate = line.split(",")[:5]
        cell = out / "cells" / skill / method
        reports = [json.loads((cell / scene_files(k)["json"]).read_text())["report"] for k in range(int(scenes))]
        assert abs(sum(r["success"] for r in reports) / len(reports) - float(rate)) < 1e-9
        failing = [k for k, r in enumerate(reports) if not r["success"]]
        videos = sorted(p.name for p in cell.glob("*.mp4"))
        assert videos == ([scene_files(failing[0])["video"]] if failing else [])
        assert f"cells/{skill}/{method}/report.html" in html
        page = (cell / "report.html").read_text()
        for u in _links(page):
            assert (cell / u).is_file(), f"{cell.name}: {u} is linked but missing"
        if failing:
            assert f"cells/{skill}/{method}/{scene_files(failing[0])['video']}" in html
    # the embedded picking DMP misses via points (it cannot be conditioned on them), so a cell fails
    assert any(not json.loads(p.read_text())["report"]["success"] for p in out.glob("cells/*/dmp/scene_*.json"))
