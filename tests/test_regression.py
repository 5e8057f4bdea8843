"""Regression tests on task success, as a lab's CI uses them: provenance, --baseline, mccb compare, JUnit, check_skill.

The regression is a real one: the same six embedded pressing demonstrations, once at their
recorded speed and once played four times faster (a lab re-recording its demonstrations in
a hurry). The same positions lay the same nominal scene out, so scene k of seed 0 is the same
scene in both runs; the fast skill drives the arm past Franka's joint speeds in it.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
from junitparser import Failure, JUnitXml  # an independent reader of JUnit XML (the test extra)

import mccb
from mccb.cli import main
from sim.jobs.demonstrations import embedded_path
from sim.jobs.testing import check_skill
from sim.robot.adapters import DM_ROBOTICS_PANDA
from sim.robot.fingerprint import fingerprint, model_files
from sim.verdict.checks import CHECKS, Check, register
from sim.verdict.limits import Limits

ROOT = Path(__file__).resolve().parents[1]
RUN = ["run", "pressing", "--scenes", "2", "--video", "none", "--workers", "1"]


def _cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """``A``: the baseline run, ``B``: the same scenes with the fast demonstrations, gated on ``A``."""
    tmp = tmp_path_factory.mktemp("regression")
    positions, times = mccb.datasets.load_rail(embedded_path("pressing"), return_time=True)
    for name, factor in (("normal", 1.0), ("fast", 1 / 4)):
        np.savez(tmp / f"{name}.npz", positions=np.stack(positions), times=np.stack(times) * factor)
    a = _cli([*RUN, "--demos", str(tmp / "normal.npz"), "--out", str(tmp / "A"), "--junit", str(tmp / "A" / "a.xml")])
    b = _cli([*RUN, "--demos", str(tmp / "fast.npz"), "--out", str(tmp / "B"), "--junit", str(tmp / "b.xml"),
              "--baseline", str(tmp / "A")])
    return tmp, a, b


def test_a_run_gated_on_its_baseline_exits_1_naming_the_scenes_and_checks_that_now_fail(runs):
    tmp, (code_a, *_), (code_b, out_b, _) = runs
    assert code_a == 0 and code_b == 1
    # the same scenes (the same seed and nominal scene): scene by scene, each named with its failed checks
    assert "pressing/mccb: success rate 100% -> 0%; scenes that passed in OLD and fail in NEW:" in out_b
    for k in (0, 1):
        line = next(l for l in out_b.splitlines() if l.strip().startswith(f"scene_0{k}:"))
        report = json.loads((tmp / "B" / f"scene_0{k}.json").read_text())["report"]
        failed = [c["name"] for c in report["checks"] if not c["passed"]]
        assert "joint_velocity" in failed and all(f"{name}: " in line for name in failed)
        assert "(limit 1.00x)" in line
    assert out_b.rstrip().endswith("REGRESSION: task success dropped in 1 of 1 (skill, method): pressing/mccb")


def test_every_output_records_its_provenance(runs):
    tmp, *_ = runs
    prov = json.loads((tmp / "A" / "report.json").read_text())["provenance"]
    assert (prov["seed"], prov["n_scenes"], prov["limits"]) == (0, 2, Limits().to_dict())
    assert prov["placement"] == {"prop_range": 0.05, "start_range": 0.05, "max_tries": 50}
    assert prov["robot"]["adapter"] == "embedded" and prov["robot"]["files"] == ["panda.xml"]
    # the versions, as the libraries themselves report them; the commit, as git does
    packages = prov["environment"]["packages"]
    assert packages["mujoco"] == mujoco.__version__ and packages["numpy"] == np.__version__
    assert packages["mink"] and packages["dm_control"]
    assert prov["environment"]["mccb"] == mccb.__version__
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    assert prov["environment"]["git"]["commit"] == head.stdout.strip()
    with open(tmp / "normal.npz", "rb") as fh:
        assert prov["data"]["demonstrations"]["pressing"] == {"name": "normal.npz",
                                                              "sha256": hashlib.file_digest(fh, "sha256").hexdigest()}


def test_compare_names_regressions_improvements_and_refuses_what_is_not_comparable(runs, tmp_path):
    tmp, *_ = runs
    a, b = str(tmp / "A"), str(tmp / "B")
    code, out, _ = _cli(["compare", a, b])
    assert code == 1 and "scene_00: " in out and "scene_01: " in out
    table = out.split("pressing / mccb: 2 scenes, REGRESSED", 1)[1]
    assert "| success rate | 100% | 0% |" in table and "| via-hit rate | 100% | 100% |" in table
    report = json.loads((tmp / "B" / "scene_00.json").read_text())["report"]
    for c in report["checks"]:  # every check of the reports has its row, none named in mccb compare
        assert f"| {c['name']} |" in table
    assert "the data differs: demonstrations pressing name normal.npz vs fast.npz" in out
    code, out, _ = _cli(["compare", b, a])
    assert code == 0 and "scenes that failed in OLD pass in NEW in pressing/mccb" in out
    # not comparable: another seed and scene count, and other limits, each named, before anything runs
    limits = tmp_path / "lim.json"
    limits.write_text('{"max_contact_force_n": 40}')
    code, _, err = _cli([*RUN[:2], "--scenes", "3", "--seed", "4", "--limits", str(limits), "--video", "none",
                         "--baseline", a, "--out", str(tmp_path / "C")])
    assert code == 2 and not (tmp_path / "C").exists()
    assert "seed 0 vs 4; scene count 2 vs 3; limits max_contact_force_n 20.0 vs 40" in err
    code, _, err = _cli([*RUN, "--robot", "dm-robotics-panda", "--baseline", a, "--out", str(tmp_path / "C")])
    assert code == 2 and "robot embedded vs dm-robotics-panda" in err and len(err.strip().splitlines()) == 1
    code, _, err = _cli([*RUN, "--baseline", a, "--out", a, "--force"])
    assert code == 2 and "is the output folder of this run" in err
    code, _, err = _cli([*RUN, "--junit", str(tmp_path / "ci.txt"), "--out", str(tmp_path / "C")])
    assert code == 2 and "--junit" in err and "must end in .xml" in err and not (tmp_path / "C").exists()


def test_compare_refuses_what_is_no_result_with_one_line_naming_it(runs, tmp_path):
    tmp, *_ = runs
    empty = tmp_path / "empty"
    empty.mkdir()
    broken = tmp_path / "broken"
    shutil.copytree(tmp / "A", broken, ignore=shutil.ignore_patterns("*.png", "*.npz", "*.npy", "*.html"))
    cases = [(empty, "is neither a run folder (no report.json"), (tmp_path / "nowhere", "does not exist")]
    for folder, message in cases:
        code, _, err = _cli(["compare", str(tmp / "A"), str(folder)])
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    scene = json.loads((broken / "scene_01.json").read_text())
    scene["report"]["checks"] = "all passed"
    (broken / "scene_01.json").write_text(json.dumps(scene))
    code, _, err = _cli(["compare", str(tmp / "A"), str(broken)])
    assert code == 2 and "scene_01.json: report: field 'checks' must be a list" in err
    (broken / "scene_01.json").unlink()
    code, _, err = _cli(["compare", str(tmp / "A"), str(broken)])
    assert err.strip() == f"mccb compare: error: NEW {broken}: scene_01.json is missing" and code == 2


def test_junit_reports_read_as_pytests_own_do(runs, tmp_path):
    tmp, *_ = runs
    # pytest's own --junitxml of one passing and one failing test: the shape CI dashboards read
    (tmp_path / "test_ref.py").write_text("def test_a():\n    pass\n\ndef test_b():\n    assert False, 'no'\n")
    subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--junitxml", "ref.xml",
                    "test_ref.py"], cwd=tmp_path, capture_output=True, check=False)
    ref = ET.parse(tmp_path / "ref.xml").getroot()
    for path, failures in ((tmp / "A" / "a.xml", 0), (tmp / "b.xml", 2)):
        root = ET.parse(path).getroot()
        assert root.tag == ref.tag == "testsuites"
        (suite,), (ref_suite,) = root.findall("testsuite"), ref.findall("testsuite")
        assert set(suite.attrib) == set(ref_suite.attrib)
        assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("2", str(failures), "0")
        cases = suite.findall("testcase")
        assert all(set(c.attrib) == set(ref_suite.find("testcase").attrib) for c in cases)
        assert [(c.get("classname"), c.get("name")) for c in cases] == [
            ("pressing.mccb[embedded]", "scene_00"), ("pressing.mccb[embedded]", "scene_01")]
        props = {p.get("name"): p.get("value") for p in suite.find("properties")}
        assert props["seed"] == "0" and props["environment.packages.mujoco"] == mujoco.__version__
        assert props["robot.sha256"] == fingerprint("embedded").sha256
        parsed = JUnitXml.fromfile(str(path))
        (jsuite,) = list(parsed)
        assert (jsuite.tests, jsuite.failures) == (2, failures)
        for case in jsuite:
            results = [r for r in case.result if isinstance(r, Failure)]
            if failures:
                report = json.loads((tmp / "B" / f"{case.name}.json").read_text())["report"]
                expected = [c for c in report["checks"] if not c["passed"]]
                assert len(results) == 1 and all(c["name"] + ": " in results[0].message for c in expected)
                assert "joint_velocity: " in results[0].message and "(limit 1.00x)" in results[0].message
            else:
                assert results == []


def test_check_skill_runs_the_baselines_scenes_and_names_what_failed(runs):
    tmp, *_ = runs
    # the learned skill of A, checked on A's scenes: the very verdicts mccb run wrote
    same = check_skill("pressing", demos=tmp / "normal.npz", model=tmp / "A" / "skill.npz", baseline=tmp / "A",
                       workers=1)
    assert same.passed and (same.seed, same.n_scenes) == (0, 2)
    assert list(same.reports) == [json.loads((tmp / "A" / f"scene_0{k}.json").read_text())["report"] for k in (0, 1)]
    # a check registered after mccb compare was written is compared like the others
    register(Check("velocity_margin", "x", "max_velocity_ratio", lambda r: 2 * r["max_joint_velocity_ratio"],
                   "the arm kept half its joint speed in reserve"))
    try:
        fast = check_skill("pressing", demos=tmp / "fast.npz", model=tmp / "B" / "skill.npz", baseline=tmp / "A",
                           workers=1)
    finally:
        CHECKS.pop("velocity_margin")
    assert not fast.passed and fast.failed_scenes == (0, 1)
    assert "regressed against the baseline" in fast.message and "--demos" in fast.message
    for k in (0, 1):
        line = next(l for l in fast.message.splitlines() if l.strip().startswith(f"scene_0{k}:"))
        assert "velocity_margin: " in line and "joint_velocity: " in line
    table = fast.comparison.text()
    assert "| velocity_margin | not checked |" in table  # A's reports had no such check


def test_benchmark_records_its_provenance_and_gates_on_a_baseline(runs, tmp_path):
    tmp, *_ = runs
    bench = ["benchmark", "sim", "--skills", "pressing", "--methods", "dmp", "--scenes", "2", "--workers", "1"]
    code, _, _ = _cli([*bench, "--out", str(tmp_path / "D"), "--junit", str(tmp_path / "d.xml")])
    assert code == 0
    data = json.loads((tmp_path / "D" / "benchmark.json").read_text())
    assert (data["skills"], data["methods"], data["n_scenes"], data["seed"]) == (["pressing"], ["dmp"], 2, 0)
    assert data["provenance"]["robot"]["sha256"] == fingerprint("embedded").sha256
    assert [c.get("classname") for c in ET.parse(tmp_path / "d.xml").getroot().iter("testcase")] == \
        ["pressing.dmp[embedded]"] * 2
    assert _cli(["compare", str(tmp_path / "D"), str(tmp_path / "D")])[0] == 0
    code, _, err = _cli(["compare", str(tmp / "A"), str(tmp_path / "D")])
    assert code == 2 and "methods mccb vs dmp" in err
    code, _, err = _cli([*bench[:3], "pushing", *bench[4:], "--baseline", str(tmp_path / "D"),
                         "--out", str(tmp_path / "E")])
    assert code == 2 and "skills pressing vs pushing" in err and not (tmp_path / "E").exists()


def test_the_robot_fingerprint_is_of_its_files_wherever_they_lie(tmp_path):
    original = fingerprint("dm-robotics-panda")
    xml, hand = DM_ROBOTICS_PANDA.locate()
    # every mesh and texture MuJoCo itself reads for the model is hashed
    for path in (xml, hand):
        spec = mujoco.MjSpec.from_file(str(path))
        for asset in [*spec.meshes, *spec.textures]:
            assert (Path(path).parent / spec.meshdir / asset.file).resolve() in model_files("dm-robotics-panda")
    copy = tmp_path / "panda"
    shutil.copytree(Path(xml).parent, copy)
    moved = DM_ROBOTICS_PANDA.with_xml(copy / "panda.xml")
    assert fingerprint(moved).sha256 == original.sha256  # moved: the same robot
    with open(copy / "link3.obj", "a") as fh:
        fh.write("# one more line\n")
    assert fingerprint(moved).sha256 != original.sha256  # one mesh changed: another robot
    (copy / "finger.obj").unlink()
    assert fingerprint(moved).missing == ("finger.obj",)
