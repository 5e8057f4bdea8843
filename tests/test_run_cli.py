"""`mccb run`, `mccb sim demonstrate` and `mccb benchmark sim` as a user calls them."""

from __future__ import annotations

import csv
import json

import imageio.v3 as iio
import numpy as np

from mccb.cli import main


def test_run_writes_report_skill_and_a_video_of_the_first_scene(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "pushing", "--scenes", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "success rate 100% over 2 new scenes" in printed
    report = json.loads((out / "report.json").read_text())
    assert report["schema"] == "mccb.sim.run/1" and report["success_rate"] == 1.0
    assert report["videos"] == ["scene_00.mp4"]
    frames = iio.imread(out / "scene_00.mp4")
    assert frames.shape[1:] == (480, 640, 3)
    assert len(frames) == report["scenes"][0]["report"]["video_frames"]
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 1.0  # the arm moved
    from mccb import MCCB

    np.testing.assert_allclose(MCCB.load(out / "skill.npz").alpha_, report["weights"]["alpha"])


def test_run_refuses_bad_input_with_exit_code_2(tmp_path, capsys):
    assert main(["run", "juggling"]) == 2
    assert "choose from picking, pressing, pushing" in capsys.readouterr().err
    assert main(["run", "picking", "--scenes", "0", "--out", str(tmp_path / "r")]) == 2
    assert "at least 1" in capsys.readouterr().err
    assert main(["run", "picking", "--demos", str(tmp_path / "missing.mat"), "--out", str(tmp_path / "r")]) == 2
    assert "missing.mat" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()  # nothing written for a refused run


def test_demonstrate_then_learn_from_the_file(tmp_path, capsys):
    demos = tmp_path / "demos.mat"
    assert main(["sim", "demonstrate", "pressing", "--out", str(demos), "--n-demos", "3"]) == 0
    assert main(["sim", "demonstrate", "pressing", "--out", str(demos), "--n-demos", "3"]) == 2  # no overwrite
    assert "--force" in capsys.readouterr().err
    out = tmp_path / "run"
    assert main(["run", "pressing", "--demos", str(demos), "--scenes", "1", "--video", "none",
                 "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["demonstrations"]["count"] == 3 and report["demonstrations"]["via_nodes"] == [45]


def test_benchmark_tables_are_the_same_with_one_or_two_workers(tmp_path):
    tables = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        args = ["benchmark", "sim", "--skills", "pushing", "--methods", "mccb,dmp", "--scenes", "1",
                "--workers", workers, "--out", str(out)]
        assert main(args) == 0
        with open(out / "benchmark.csv") as fh:
            tables.append(list(csv.DictReader(fh)))
    assert tables[0] == tables[1]
    assert [r["method"] for r in tables[0]] == ["mccb", "dmp"]
    assert set(tables[0][0]) == {"source", "skill", "method", "scenes", "success_rate", "via_hit_rate",
                                 "mean_goal_error_m", "mean_tracking_rmse_m",
                                 "most_failed_check", "most_failed_count"}  # the verdict's (sim.verdict.checks)
    assert main(["benchmark", "sim", "--methods", "magic", "--out", str(tmp_path / "x")]) == 2
